"""The checks a surface gathered over frames must pass (:mod:`.frame_history`): its front moved to now.

A surface found in a person's scans of the last frames (moved to the present by the track's bearing and range
rates) is taken only where its echoes make one front that moves as a body does: :func:`front_now` fits the
front over the scans' times (least squares, without the echoes far off it), :func:`without_echoes_in_front`
leaves out a smoke echo in front that would pull the fit towards it, :func:`deleted_residual` measures how far
one echo is from the front of the others, :func:`echoes_needed` is the number of echoes a body of the
person's image extent must give, and the passing-beam counts (beams through where the surface is, beside legs
too) tell a smoke clump that beams pass from a body. Split out of :mod:`.frame_history` (pure moves);
:mod:`.frame_history` gives these names too.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.surface import Surface, window_indices
from lasertherm.sensors import LaserScan

__all__ = [
    "FRONT_RESIDUAL",
    "MAX_DEPTH_M",
    "MAX_PASSED",
    "MAX_RESIDUAL",
    "PASSED_M",
    "beams_now",
    "deleted_residual",
    "echoes_needed",
    "front_now",
    "without_echoes_in_front",
]


#: Largest residual of one echo about the moving front, in units of the profile RMS allowed: one smoke echo
#: in front of the body, linked to it by the tolerance that grows with time, would be its nearest point.
MAX_RESIDUAL = 2.5
#: Largest distance of one echo in front of the front fitted to the others, in units of the profile RMS
#: (:func:`without_echoes_in_front`).
FRONT_RESIDUAL = 2.5
#: Largest depth (m) of a body's front seen by the scan plane, nearest to farthest echo once moved to now.
MAX_DEPTH_M = 0.2
#: Largest share of the echoes reaching a surface found over frames that may pass it (beams behind it).
MAX_PASSED = 0.25
#: How far (m) behind a surface found over frames an echo passes it (:func:`_passed` ``strict``), for a
#: surface the paired scan gives no echo: more than a body's echoes scatter about its front once moved to now
#: (range noise, the moved scans' residual motion; the front's RMS is at most ``max_rms_m + max_rms_rel r``).
PASSED_M = 0.12


def _leg_spans(surf: Surface, scan: LaserScan) -> list[tuple[float, float]]:
    """A pair of legs' two bearing spans (radians): its echoes' bearings split at their widest gap."""
    a = np.unique(surf.angle_rad)
    if a.size < 2:
        return [(float(a[0]), float(a[0]))] if a.size else []
    k = int(np.argmax(a[1:] - a[:-1]))
    return [(float(a[0]), float(a[k])), (float(a[k + 1]), float(a[-1]))]


def _passed_legs(surf: Surface, scans: Sequence[LaserScan], sc: SurfaceConfig, strict: bool = False) -> int:
    """:func:`_passed` for a pair of legs: only the beams inside each leg's own bearing span count (the
    beams through the gap between the legs and beside them reach the wall), and of a scan only those
    between its own first and last echo of that leg: legs swing (a stride moves a leg by 0.1-0.3 m within
    the 0.3 s of the frame history, several beams of a 0.5° scanner at 4-6 m, more than the moved scans'
    turn by the body's image bearing follows), so a beam at the leg's place now passes beside where the
    leg was in an older scan — which says nothing about the leg; a beam inside the leg as one scan sees it
    that passes it does."""
    far = float(np.max(surf.points_range_m))
    limit = far + (PASSED_M if strict else max(sc.behind_m, 0.1 * far))
    same = [s for s in scans if s.n_beams == scans[0].n_beams]
    n = 0
    for lo, hi in _leg_spans(surf, scans[0]):
        idx = window_indices(scans[0], lo, hi)
        for s in same:
            r = s.ranges[idx]
            own = np.flatnonzero(s.valid[idx] & np.isin(r, surf.points_range_m))
            if own.size < 2:
                continue
            inside = slice(int(own[0]), int(own[-1]) + 1)
            with np.errstate(invalid="ignore"):
                n += int(np.count_nonzero(s.valid[idx][inside] & (r[inside] > limit)))
    return n


def _passed(
    surf: Surface,
    scans: Sequence[LaserScan],
    extent_rad: tuple[float, float],
    sc: SurfaceConfig,
    strict: bool = False,
) -> int:
    """Echoes (valid returns) of ``scans`` inside the person's image extent (``edge_margin`` left out at each
    edge, as the surface rule's window) lying more than ``max(behind_m, 10 % r)`` (``strict``: ``PASSED_M``)
    behind the surface's farthest echo. Of the beams that reach a body none passes it; a clump of smoke in
    front of it lets some through to the body or to smoke behind it, however much smoke in front hides that
    from the share of *all* echoes that the surface rule's opacity test counts (in dense smoke most echoes
    lie in front of both). ``strict`` for a surface only the frame's other scans see now: a thick pile-up a
    few decimetres in front of the body, whose echoes just behind it then pass it (the wider margin is for
    a body's own depth: the second leg at leg height, a coarse scanner's slanted sides)."""
    lo, hi = extent_rad
    m = sc.edge_margin * (hi - lo)
    idx = window_indices(scans[0], lo + m, hi - m)
    far = float(np.max(surf.points_range_m))
    limit = far + (PASSED_M if strict else max(sc.behind_m, 0.1 * far))
    same = [s for s in scans if s.n_beams == scans[0].n_beams]
    with np.errstate(invalid="ignore"):
        return sum(int(np.count_nonzero(s.valid[idx] & (s.ranges[idx] > limit))) for s in same)


def echoes_needed(scan: LaserScan, extent_rad: tuple[float, float], sc: SurfaceConfig) -> int:
    """The fewest echoes of a surface found over frames in the person's image extent ``extent_rad``:
    ``max(4, min(agreeing_echoes, n_win))``, ``n_win`` the window's beams (``edge_margin`` left out at each
    edge). A body 4–6.5 m from a 1° scanner holds 2–5 beams: 6 echoes are then 2–3 scans reaching the body
    with every beam, which through smoke they rarely do; at least 4 (one more than the fewest a surface of
    one scan may have)."""
    lo, hi = extent_rad
    m = sc.edge_margin * (hi - lo)
    n_win = int(window_indices(scan, lo + m, hi - m).size)
    return max(4, min(sc.agreeing_echoes, n_win))


def _front_fit(
    a: npt.NDArray[np.float64],
    r: npt.NDArray[np.float64],
    t: npt.NDArray[np.float64],
    keep: npt.NDArray[np.bool_],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64], float]:
    """Least squares ``r = c0 + c1 x + c2 x² + v (t - t0)`` over the ``keep`` echoes (``x`` the bearing less
    their mean, ``t0`` their mean time): the coefficients, ``x`` and the absolute residuals of every echo,
    and ``t0``."""
    a0, t0 = float(np.mean(a[keep])), float(np.mean(t[keep]))
    x = a - a0
    design = np.stack([np.ones_like(a), x, x * x, t - t0], axis=1)
    coef, *_ = np.linalg.lstsq(design[keep], r[keep], rcond=None)
    res = np.abs(r - design @ coef)
    return np.asarray(coef, dtype=np.float64), x, np.asarray(res, dtype=np.float64), t0


def front_now(
    surf: Surface, scans: Sequence[LaserScan], sc: SurfaceConfig, need: int | None = None
) -> float | None:
    """The range now of the surface's nearest point if its echoes in ``scans`` follow one body's front,
    ``r = c0 + c1 θ + c2 θ² + v t`` (smooth in bearing, moving steadily; ``t`` the scan's stamp less this
    frame's): least squares, once more without echoes off it by more than ``MAX_RESIDUAL`` times the
    surface rule's profile RMS (``max_rms_m + max_rms_rel r``), then without echoes in front of the front
    the others give (:func:`without_echoes_in_front`); then at least ``need`` (default
    ``agreeing_echoes``) echoes within that RMS, no deeper than ``MAX_DEPTH_M`` once moved to now. The link
    tolerance between scans grows with their time apart (the body walks): smoke echoes that chain within it
    scatter about any front, and one in front of the body would be the nearest echo. None if they follow no
    such front."""
    need = sc.agreeing_echoes if need is None else need
    a_l, r_l, t_l = [], [], []
    idx = surf.index
    now = scans[0].stamp_ns
    for s in scans:
        if s.n_beams != scans[0].n_beams:
            continue
        r = s.ranges[idx]
        on = np.isin(r, surf.points_range_m)
        a_l.append(s.angle_min + s.angle_increment * idx[on].astype(np.float64))
        r_l.append(r[on])
        t_l.append(np.full(int(np.count_nonzero(on)), (s.stamp_ns - now) * 1e-9))
    a, r, t = np.concatenate(a_l), np.concatenate(r_l), np.concatenate(t_l)
    tol = sc.max_rms_m + sc.max_rms_rel * float(np.median(r)) if r.size else 0.0
    keep = np.ones(r.size, dtype=bool)
    for _ in range(2):
        if np.count_nonzero(keep) < need:
            return None
        coef, x, res, t0 = _front_fit(a, r, t, keep)
        if np.all(res[keep] <= MAX_RESIDUAL * tol):
            break
        keep &= res <= MAX_RESIDUAL * tol
    else:
        return None
    keep = without_echoes_in_front(a, r, t, keep, FRONT_RESIDUAL * tol, need)
    coef, x, res, t0 = _front_fit(a, r, t, keep)
    if float(np.sqrt(np.mean(res[keep] ** 2))) > tol or np.any(res[keep] > MAX_RESIDUAL * tol):
        return None
    if float(np.ptp(r[keep] - coef[3] * (t[keep] - t0))) > MAX_DEPTH_M:
        return None  # deeper than a body's front: smoke echoes the curvature bent the fit to
    xs = np.linspace(float(np.min(x[keep])), float(np.max(x[keep])), 33)
    return float(np.min(coef[0] + coef[1] * xs + coef[2] * xs * xs - coef[3] * t0))


def deleted_residual(
    a: npt.NDArray[np.float64],
    r: npt.NDArray[np.float64],
    t: npt.NDArray[np.float64],
    keep: npt.NDArray[np.bool_],
    i: int,
) -> float | None:
    """Echo ``i``'s residual (m; negative: in front) about the front ``r = c0 + c1 θ + c2 θ² + v t`` fitted
    to the other ``keep`` echoes (bearings ``a``, ranges ``r``, times ``t``), or None where they do not fix
    the front at echo ``i``. The curvature is left out where they lie on fewer than 3 bearings, the slope on
    one bearing (then only echo ``i``'s bearing is predicted), the rate where they are of one time (then
    only echo ``i``'s time is); at least one echo more than the parameters."""
    rest = keep.copy()
    rest[i] = False
    a_r, t_r = a[rest], t[rest]
    n_a, n_t = np.unique(a_r).size, np.unique(t_r).size
    if (n_a < 2 and not np.any(a_r == a[i])) or (n_t < 2 and not np.any(t_r == t[i])):
        return None
    a0, t0 = float(np.mean(a_r)), float(np.mean(t_r))
    cols = [np.ones_like(a)]
    if n_a >= 2:
        cols.append(a - a0)
    if n_a >= 3:
        cols.append((a - a0) ** 2)
    if n_t >= 2:
        cols.append(t - t0)
    design = np.stack(cols, axis=1)
    if a_r.size < design.shape[1] + 1:
        return None
    coef, _, rank, _ = np.linalg.lstsq(design[rest], r[rest], rcond=None)
    if rank < design.shape[1]:
        return None
    return float(r[i] - design[i] @ coef)


def without_echoes_in_front(
    a: npt.NDArray[np.float64],
    r: npt.NDArray[np.float64],
    t: npt.NDArray[np.float64],
    keep: npt.NDArray[np.bool_],
    max_front_m: float,
    need: int,
) -> npt.NDArray[np.bool_]:
    """``keep`` without the echoes lying more than ``max_front_m`` in front of the front fitted to the others
    (:func:`deleted_residual`), the farthest in front first, one at a time, while more than ``need`` echoes
    remain (with no more the surface is judged with the echo, by the symmetric bound alone, as before: a
    refusal there cost right ranges, family "echoes nearer" medium 95.9 -> 95.5 %). A smoke echo is the
    first scattering along its beam: it lies in front of the body, and a fit of four free parameters to 5–7
    echoes bends towards it, so far that its residual about that fit stays inside ``MAX_RESIDUAL`` times the
    RMS (12 cm at 3.3 m): a smoke echo 17 cm in front of a body 3.3 m away made the range 3.20 m. Fitted
    without it, it lies as far in front as it is."""
    keep = keep.copy()
    while np.count_nonzero(keep) > need:
        worst, at = 0.0, -1
        for i in np.flatnonzero(keep):
            d = deleted_residual(a, r, t, keep, int(i))
            if d is not None and d < worst:
                worst, at = d, int(i)
        if at < 0 or worst >= -max_front_m:
            break
        keep[at] = False
    return keep


def beams_now(surf: Surface, scans_now: Sequence[LaserScan]) -> npt.NDArray[np.intp]:
    """Scan indices of the surface's beams whose echo in one of ``scans_now`` (this frame's scans: the paired
    one and its context, same beam geometry as the first) is one of the surface's echoes."""
    idx = surf.index
    on = np.zeros(idx.size, dtype=bool)
    for s in scans_now:
        if s.n_beams == scans_now[0].n_beams:
            on |= np.isin(s.ranges[idx], surf.points_range_m)
    return np.asarray(idx[on], dtype=np.intp)
