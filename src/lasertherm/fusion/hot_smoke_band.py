"""The person band's lower edge relative to the frame's background in hot smoke (:mod:`.thermal_persons`,
step 3): walls, floor and ceiling lifted into the band are taken out, bodies kept. Pure numpy and OpenCV:
no IO."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

__all__ = ["above_background", "bounded_runs"]


def above_background(
    t: npt.NDArray[np.float32],
    background: npt.NDArray[np.float32],
    in_band: npt.NDArray[np.bool_],
    floor_contrast_c: float,
    edge_c: float,
) -> npt.NDArray[np.bool_]:
    """(H, W) the band's pixels (``in_band``) of ``t`` (°C) warmer by ``floor_contrast_c`` than the local
    ``background`` (°C) and than the image opened along its rows with a line half the image wide: walls,
    floor and ceiling seen through smoke whose radiance grows with their distance (each row of the image is
    at one depth, roughly), while every body narrower than the line is removed from the opened image. A body
    wider than the line (lying on the floor close by, across the view) is kept by :func:`bounded_runs` with
    edges of ``edge_c``."""
    k = np.ones((1, max(3, t.shape[1] // 2) | 1), np.uint8)
    rows = cv2.dilate(cv2.erode(t, k, borderType=cv2.BORDER_REPLICATE), k, borderType=cv2.BORDER_REPLICATE)
    warm = (t - background >= floor_contrast_c) & in_band
    above = warm & (t - rows >= floor_contrast_c)
    if np.count_nonzero(warm) > np.count_nonzero(above):
        above |= bounded_runs(t, warm, k.shape[1], edge_c)
    return np.asarray(above, dtype=bool)


def bounded_runs(
    t: npt.NDArray[np.float32], warm: npt.NDArray[np.bool_], min_len: int, step_c: float, gap_px: int = 2
) -> npt.NDArray[np.bool_]:
    """(H, W) the runs of ``warm`` pixels along the rows of ``t`` (°C) at least ``min_len`` long whose both
    ends lie inside the image on an edge: from ``gap_px`` inside the run to ``gap_px`` beyond its end (past
    the optics' blur) the temperature drops by at least ``step_c``.

    A row of a wall, the floor or the ceiling seen through hot smoke is warm from one image edge to the
    other, or ends at a corner where it meets the next surface at the same depth (the same smoke radiance:
    no edge); a body lying on the floor close by, wider than the row opening's line, is a warm run with the
    cooler floor at both ends."""
    h, w = warm.shape
    pad = np.zeros((h, w + 2), dtype=np.int8)
    pad[:, 1:-1] = warm
    d = np.diff(pad, axis=1)  # (H, W + 1): +1 where a run starts (its column), -1 where it ended (one past)
    r, c0 = np.nonzero(d == 1)
    _, c1 = np.nonzero(d == -1)  # the same order: row by row, left to right
    keep = (c1 - c0 >= min_len) & (c0 > 0) & (c1 < w)
    out = np.zeros((h, w), dtype=bool)
    if not np.any(keep):
        return out
    r, c0, c1 = r[keep], c0[keep], c1[keep]
    left = t[r, c0 + gap_px] - t[r, np.maximum(c0 - gap_px, 0)]
    right = t[r, c1 - 1 - gap_px] - t[r, np.minimum(c1 - 1 + gap_px, w - 1)]
    ok = (left >= step_c) & (right >= step_c)
    for row, a, b in zip(r[ok], c0[ok], c1[ok], strict=True):
        out[row, a:b] = True
    return out
