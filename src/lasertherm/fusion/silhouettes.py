"""Two bodies in one image region, told apart by their outlines (:mod:`lasertherm.fusion.thermal_persons`,
step 5).

A far body beside (partly behind) a near one, or a body lying on the floor beside a standing one, touch in
the thermal image and form one warm region; in smoke the laser may not reach them to split them by range.
The region's outline — per column the top and bottom row of its pixels — is cut where the two parts' vertical
extents, as elevations in the laser frame, are those of two bodies (:func:`silhouette_cuts`). Pure numpy.
"""

from __future__ import annotations

import itertools

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def columns_between(hx: npt.NDArray[np.intp], cuts: list[int]) -> list[npt.NDArray[np.bool_]]:
    """Masks of the pixels (columns ``hx``) between consecutive cut columns (a cut starts a new part)."""
    if not cuts:
        return [np.ones(hx.size, dtype=bool)]
    edges = [int(hx.min()), *cuts, int(hx.max()) + 1]
    return [(hx >= a) & (hx < b) for a, b in itertools.pairwise(edges)]


def silhouette_cuts(
    hy: npt.NDArray[np.intp],
    hx: npt.NDArray[np.intp],
    el_row: FloatArray,
    height: int,
    min_px: int,
    depth: int = 2,
) -> list[int]:
    """Columns at which one image region is cut into the silhouettes of two persons (module docstring;
    :mod:`lasertherm.fusion.thermal_persons`, step 5): a standing body farther away beside (partly behind) a
    nearer one, or a body lying on the floor beside a standing one. ``hy, hx``: the region's (half-level)
    pixels; ``el_row``: elevation of each row (rad, laser frame); ``height``: image rows; ``min_px``:
    narrowest part. At most ``depth`` levels."""
    u0, u1 = int(hx.min()), int(hx.max())
    n = u1 - u0 + 1
    if n < 2 * max(min_px, 3) or depth <= 0:
        return []
    col = hx - u0
    top = np.full(n, height, dtype=np.intp)
    bot = np.full(n, -1, dtype=np.intp)
    np.minimum.at(top, col, hy)
    np.maximum.at(bot, col, hy)
    filled = bot >= 0
    top = np.where(filled, top, height)  # an empty column (a gap) joins neither extent
    # each part's extent: rows of the topmost and bottommost pixel left of and from each cut column
    tl, bl = np.minimum.accumulate(top), np.maximum.accumulate(bot)
    tr, br = np.minimum.accumulate(top[::-1])[::-1], np.maximum.accumulate(bot[::-1])[::-1]
    w = max(min_px, 3)
    # where the profile steps most (the parts' outlines meet), among the cuts that give two silhouettes; the
    # outline's top must step there or inside the smaller part (its own head above its shoulders): a body's
    # own arm beside its torso continues the shoulders' line and has a flat top
    top_step = np.abs(np.diff(top))
    step = top_step + np.abs(np.diff(bot))
    inner_l = np.concatenate([[0], np.maximum.accumulate(top_step)])  # [c]: largest step inside [0, c)
    inner_r = np.concatenate([np.maximum.accumulate(top_step[::-1])[::-1], [0]])  # [c]: inside [c, n)
    best: tuple[int, int, int] | None = None  # (step, width of the smaller part, cut)
    for c in range(w, n - w + 1):
        a = (int(tl[c - 1]), int(bl[c - 1]))
        b = (int(tr[c]), int(br[c]))
        small, big, width = (a, b, c) if a[1] - a[0] < b[1] - b[0] else (b, a, n - c)
        inner = inner_l[c - 1] if width == c else inner_r[c]
        if max(top_step[c - 1], inner) < max(3, 0.03 * (big[1] - big[0])):
            continue
        key = (int(step[c - 1]), width, c)
        if (best is None or key > best) and _two_silhouettes(small, big, el_row, height, width):
            best = key
    if best is None:
        return []
    c = best[2]
    # the bigger part may hold another body on its other side; the smaller one is taken as one body
    big_side = col >= c if best[1] == c else col < c
    more = silhouette_cuts(hy[big_side], hx[big_side], el_row, height, min_px, depth - 1)
    return sorted([u0 + c, *more])


def _two_silhouettes(
    small: tuple[int, int], big: tuple[int, int], el_row: FloatArray, height: int, width_px: int
) -> bool:
    """Are the vertical extents ``(top row, bottom row)`` of two side-by-side parts of a region those of two
    bodies? ``small`` is the part with the shorter extent, ``width_px`` its width.

    - *Standing, farther away*: a standing body spans the elevations ``atan((H - h) / r)`` down to
      ``atan(-h / r)`` (``h`` the scan plane's height, ``H`` the body's): a body at ``r / k`` spans both
      scaled by ``k``. The small part must straddle the scan plane as the big one does, with its top and its
      bottom elevations both at most 0.8 of the big one's and within 25 % of one common ratio (an arm beside
      the torso has its top near the shoulders' but its bottom far above the feet: not a body). Where the
      big part is cut by the image's edge its ratio on that side is seen too large: it must not be smaller
      than 0.8 of the other side's, nor above 1.4 times it or 0.9 (the small part's own edge is in view).
    - *Lying on the floor*: the small part lies wholly below the scan plane while the big one reaches above
      it, and it is at least twice as wide as high (a leg spread beside the torso is narrow and tall).
    """
    e_st, e_sb = float(el_row[small[0]]), float(el_row[small[1]])
    e_bt, e_bb = float(el_row[big[0]]), float(el_row[big[1]])
    if e_bt <= 0.0 or e_bb >= 0.0:
        return False  # the big part does not straddle the scan plane: not a standing body
    if e_st < 0.0:
        return width_px >= 2 * (small[1] - small[0] + 1) and e_st < e_bb + 0.5 * (e_bt - e_bb)
    if e_sb >= 0.0:
        return False
    k_top, k_bot = e_st / e_bt, e_sb / e_bb
    top_cut, bot_cut = big[0] <= 1, big[1] >= height - 2
    # an extent cut by the image's edge is seen smaller than it is: the ratio on that side is seen larger
    if top_cut != bot_cut:
        seen, other = (k_top, k_bot) if top_cut else (k_bot, k_top)
        return other <= 0.8 and 0.8 * other <= seen <= min(0.9, 1.4 * other)
    return not top_cut and max(k_top, k_bot) <= 0.8 and abs(k_top - k_bot) <= 0.25 * max(k_top, k_bot)
