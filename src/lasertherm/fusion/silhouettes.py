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
    w = max(min_px, 3)
    if n < 2 * w or depth <= 0:
        return []
    col = hx - u0
    v0, v_end = int(hy.min()), int(hy.max())
    # the narrowest part at either edge is the most nested one: if neither could be a body, none can
    e_t, e_b = float(el_row[v0]), float(el_row[v_end])
    if e_t <= 0.0 or e_b >= 0.0:
        return []  # no standing body in the region
    for edge in (col < w, col >= n - w):  # the top and bottom row of the pixels in the w edge columns
        rows = hy[edge]
        e_st, e_sb = float(el_row[int(rows.min())]), float(el_row[int(rows.max())])
        if e_st < 0.0 or (e_st <= 0.9 * e_t and e_sb >= 0.9 * e_b):
            break
    else:
        return []
    mask = np.zeros((v_end - v0 + 1, n), dtype=bool)
    mask[hy - v0, col] = True
    filled = mask.any(axis=0)
    # an empty column (a gap) joins neither extent
    top = np.where(filled, v0 + np.argmax(mask, axis=0), height)
    bot = np.where(filled, v0 + mask.shape[0] - 1 - np.argmax(mask[::-1], axis=0), -1)
    # a farther standing body's outline top must step at the cut or inside the smaller part (its own head
    # above its shoulders): a body's own arm beside its torso continues the shoulders' line, flat
    top_step = np.abs(np.diff(top))
    # ... but not in the outline's last w - 1 columns at either end: every outline's top falls there (the
    # blurred, rounded end of a torso; on a coarse camera by 4 px into the last column, family "camera
    # 160x120" walk seed 2 at 0.6 s: a near body's edge strip was taken for a farther body's head)
    inner_step = top_step.copy()
    inner_step[: w - 1] = 0
    inner_step[inner_step.size - (w - 1) :] = 0
    # each part's extent: rows of the topmost and bottommost pixel left of and from each cut column
    tl, bl = np.minimum.accumulate(top), np.maximum.accumulate(bot)
    tr, br = np.minimum.accumulate(top[::-1])[::-1], np.maximum.accumulate(bot[::-1])[::-1]
    inner_l = np.concatenate([[0], np.maximum.accumulate(inner_step)])  # [c]: largest step inside [0, c)
    inner_r = np.concatenate([np.maximum.accumulate(inner_step[::-1])[::-1], [0]])  # [c]: inside [c, n)
    cs = np.arange(w, n - w + 1)
    left_small = bl[cs - 1] - tl[cs - 1] < br[cs] - tr[cs]
    s_top, s_bot = np.where(left_small, tl[cs - 1], tr[cs]), np.where(left_small, bl[cs - 1], br[cs])
    b_top, b_bot = np.where(left_small, tr[cs], tl[cs - 1]), np.where(left_small, br[cs], bl[cs - 1])
    width = np.where(left_small, cs, n - cs)
    inner = np.where(left_small, inner_l[cs - 1], inner_r[cs])
    stepped = np.maximum(top_step[cs - 1], inner) >= np.maximum(3.0, 0.03 * (b_bot - b_top))
    lying, standing = _two_silhouettes(s_top, s_bot, b_top, b_bot, width, el_row=el_row, height=height)
    valid = lying | (standing & stepped)  # a lying body's shape alone tells it from an arm
    if not np.any(valid):
        return []
    # where the outline steps most (the parts' outlines meet), then the widest smaller part
    step = (top_step + np.abs(np.diff(bot)))[cs - 1]
    k = np.flatnonzero(valid)
    best = k[np.lexsort((cs[k], width[k], step[k]))[-1]]
    c = int(cs[best])
    # the bigger part may hold another body on its other side; the smaller one is taken as one body
    big_side = col >= c if bool(left_small[best]) else col < c
    more = silhouette_cuts(hy[big_side], hx[big_side], el_row, height, min_px, depth - 1)
    return sorted([u0 + c, *more])


def _two_silhouettes(
    s_top: npt.NDArray[np.intp],
    s_bot: npt.NDArray[np.intp],
    b_top: npt.NDArray[np.intp],
    b_bot: npt.NDArray[np.intp],
    width_px: npt.NDArray[np.intp],
    *,
    el_row: FloatArray,
    height: int,
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """Are the vertical extents (top row, bottom row) of two side-by-side parts of a region those of two
    bodies, the smaller one lying or standing? ``s_*`` the part with the shorter extent, ``width_px`` its
    width; ``b_*`` the other. Arrays: one element per candidate cut; returns (lying, standing).

    - *Standing, farther away*: a standing body spans the elevations ``atan((H - h) / r)`` down to
      ``atan(-h / r)`` (``h`` the scan plane's height, ``H`` the body's): a body at ``r / k`` spans both
      scaled by ``k``. The small part must straddle the scan plane as the big one does, with its top and its
      bottom elevations both at most 0.8 of the big one's and within 25 % of one common ratio (an arm beside
      the torso has its top near the shoulders' but its bottom far above the feet: not a body). Where the
      big part is cut by the image's edge its ratio on that side is seen too large: it must not be smaller
      than 0.8 of the other side's, nor above 1.4 times it or 0.9 (the small part's own edge is in view).
      Its head must be in view (the outline's step is inside it or at the cut): the part is at least a
      head's width, ``0.07`` of its own height (a head ≥ 0.14 m wide, a standing body ≤ 2 m tall) — a strip
      of the near body's own edge or arm is narrower (family ``walk`` seed 2 at 0.8 s: 6 columns by
      141 rows beside a body at 1.3 m, taken for a farther body before this test).
    - *Lying on the floor*: the small part lies wholly below the scan plane while the big one reaches above
      it, and it is at least twice as wide as high (a leg spread beside the torso is narrow and tall).
    """
    e_st, e_sb = el_row[s_top], el_row[s_bot]
    e_bt, e_bb = el_row[b_top], el_row[b_bot]
    straddle = (e_bt > 0.0) & (e_bb < 0.0)  # the big part: a standing body
    lying = (e_st < 0.0) & (width_px >= 2 * (s_bot - s_top + 1)) & (e_st < e_bb + 0.5 * (e_bt - e_bb))
    with np.errstate(divide="ignore", invalid="ignore"):
        k_top = np.where(straddle, e_st / e_bt, np.inf)
        k_bot = np.where(straddle, e_sb / e_bb, np.inf)
    top_cut, bot_cut = b_top <= 1, b_bot >= height - 2
    seen, other = np.where(top_cut, k_top, k_bot), np.where(top_cut, k_bot, k_top)
    one_cut = (
        (top_cut != bot_cut) & (other <= 0.8) & (0.8 * other <= seen) & (seen <= np.minimum(0.9, 1.4 * other))
    )
    k_max = np.maximum(k_top, k_bot)
    with np.errstate(invalid="ignore"):  # inf - inf (no straddle): NaN, compared False
        uncut = ~top_cut & ~bot_cut & (k_max <= 0.8) & (np.abs(k_top - k_bot) <= 0.25 * k_max)
    head_wide = width_px >= 0.07 * (s_bot - s_top + 1)
    standing = (e_st >= 0.0) & (e_sb < 0.0) & (one_cut | uncut) & head_wide
    return np.asarray(straddle & lying, dtype=bool), np.asarray(straddle & standing, dtype=bool)
