"""A binary mask's square dilation where it has set pixels (the image detector's hot objects' rim).

Pure OpenCV and numpy; used by :mod:`lasertherm.fusion.thermal_persons`.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

__all__ = ["dilated"]


def dilated(mask: npt.NDArray[np.uint8], r: int) -> npt.NDArray[np.bool_]:
    """``cv2.dilate(mask, ones((2r + 1, 2r + 1))) > 0`` of an (H, W) uint8 mask, dilating only the box of
    its set pixels widened by ``r`` (no pixel farther than ``r`` from a set one is set, and inside the box
    are all the set pixels): the same mask for a small hot object at a fraction of the cost."""
    if r <= 0:
        return np.asarray(mask > 0, dtype=bool)
    x, y, bw, bh = cv2.boundingRect(mask)
    h, w = mask.shape
    v0, v1, u0, u1 = max(y - r, 0), min(y + bh + r, h), max(x - r, 0), min(x + bw + r, w)
    out = np.zeros(mask.shape, dtype=bool)
    out[v0:v1, u0:u1] = cv2.dilate(mask[v0:v1, u0:u1], np.ones((2 * r + 1, 2 * r + 1), np.uint8)) > 0
    return out
