"""Hot objects in a thermal image: what the person detector excludes with its rim (:mod:`.thermal_persons`,
step 1). Pure numpy and OpenCV: no IO."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

__all__ = ["hot_objects"]


def hot_objects(t: npt.NDArray[np.float32], top_c: float, margin_c: float) -> npt.NDArray[np.uint8]:
    """(H, W) 1 on the hot objects of ``t`` (°C): the pixels above the band's top ``top_c``, and with them
    every pixel within ``margin_c`` below it connected (8-neighbours) to one of them. A radiator dimmed by
    dense smoke to just below the band's top shows only its noise above it, scattered over its face: without
    the face its rim would leave the blurred flank beside it, which passes through the band, as a warm strip
    of its own (a body is at least ``margin_c`` cooler than the top: :mod:`.thermal_persons`, step 4)."""
    hot = (t > top_c).astype(np.uint8)
    near = (t > top_c - margin_c).astype(np.uint8)
    n_hot = cv2.countNonZero(hot)
    if n_hot == 0 or cv2.countNonZero(near) == n_hot:
        return hot
    x, y, w, h = cv2.boundingRect(near)  # the labelling only where it can change something
    n_lab, lab = cv2.connectedComponents(near[y : y + h, x : x + w], connectivity=8)
    on = np.zeros(n_lab, dtype=np.uint8)
    on[lab[hot[y : y + h, x : x + w] > 0]] = 1
    on[0] = 0
    hot[y : y + h, x : x + w] = on[lab]
    return hot
