"""Hot objects in a thermal image: what the person detector excludes with its rim (:mod:`.thermal_persons`,
step 1). Pure numpy and OpenCV: no IO."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.fusion.stats import percentile

__all__ = ["flank_radius", "hot_objects"]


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


def flank_radius(
    t: npt.NDArray[np.float32], hot: npt.NDArray[np.uint8], floor_c: float, r_max: int, q: float = 25.0
) -> int:
    """How far (pixels, at most ``r_max``) the blurred flank of the hot objects ``hot`` (:func:`hot_objects`)
    of ``t`` (°C) stays above ``floor_c`` (the band's widened lower edge): the first ``d`` at which the
    ``q``-th percentile of the pixels at distance ``(d - 1, d]`` from them (Euclidean) is below ``floor_c``.

    The optics blur a hot object's edge over a few pixels (the camera's point-spread function, σ of 1–2 px
    on most LWIR cameras); where that edge passes through the band it must be excluded (the rim), but a
    fixed rim of many pixels also takes away a body standing in front of the radiator, all of it on a
    coarse camera (a PI 160's 160×120 at 90°: a body 6 m away is 6 px wide). The flank falls off alike all
    around the object, so the lower percentile of each ring is the flank's own temperature where part of
    the ring is free of other warm things (a body in front of the object is warmer than the flank). Where
    no ring leaves the band (hot smoke lifts the walls into it; a body hides the whole outline) this is
    ``r_max``."""
    x, y, w, h = cv2.boundingRect(hot)
    if w == 0 or r_max <= 0:
        return max(r_max, 0)
    H, W = t.shape
    v0, v1, u0, u1 = (
        max(y - r_max - 1, 0),
        min(y + h + r_max + 1, H),
        max(x - r_max - 1, 0),
        min(x + w + r_max + 1, W),
    )
    free = (hot[v0:v1, u0:u1] == 0).astype(np.uint8)
    dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    sub = t[v0:v1, u0:u1]
    for d in range(1, r_max + 1):
        ring = (dist > d - 1) & (dist <= d)
        vals = sub[ring]
        vals = vals[np.isfinite(vals)]
        if vals.size and percentile(vals, q, finite=True) < floor_c:
            return d
    return r_max
