"""A body seen by a few beams through dense smoke: the echoes at the end of the beams' travel.

Through dense smoke only a few beams of a frame's scans reach a body a few metres away (most return a smoke
echo first), too few, too sparse in bearing and too few against the window's echoes for a solid surface
(:mod:`.surface`: linked neighbouring beams, ``min_support`` of the window, ``min_span``). They still have
what no smoke echo in front of the body has: **nothing lies behind them**. A body is opaque; a smoke echo is
the first scattering strong enough along a beam, so every smoke echo inside the body's image extent lies in
front of the body, and the body's own echoes are the farthest ones there, at one range (its front, a few
centimetres deep). So, inside a person's bearing window (``edge_margin`` left out at each edge, all the
frame's scans):

1. the *far shell*: the echoes within ``max(SHELL_M, SHELL_REL · r)`` of the farthest echo;
2. it is a body's front if it holds at least ``MIN_ECHOES`` echoes of at least ``MIN_BEAMS`` distinct beams,
   from at least two scans (independent smoke draws do not agree on one range), and *stands out* of the
   smoke in front of it: at least ``λ + excess_sigmas √λ + excess_min`` echoes, ``λ`` the count the echoes
   within ``background_m`` in front of the shell give for the shell's depth (as :func:`.surface._stands_out`:
   the tail of the smoke echoes seldom puts several echoes of different scans within a few centimetres).

A smoke clump or pile-up in front of a body the laser does not reach (Koschmieder attenuation in dense smoke
lets a body echo register only out to ≈ 2 V) is also at the end of the beams' travel: the pipeline treats
the shell as a weakly supported surface, so it needs the surface rule's other checks (echoes on the
person's pixels, the image extent at least ``min_body_width_m`` wide at its range) and the consistency over
frames of any weak surface (no jump from the track's last range; confirmed by the previous frame's
candidate). The range is the shell's nearest echo (the body's front; with 3–8 echoes a fitted vertex says
no more), the bearing their middle.

Used only in frames whose smoke indicator is on, when no solid surface was found. Pure numpy: no IO.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.surface import Surface, same_beams_scans, window_indices
from lasertherm.sensors import LaserScan

__all__ = ["MIN_BEAMS", "MIN_ECHOES", "SHELL_M", "SHELL_REL", "end_of_travel"]

#: Depth of the far shell, metres, and relative to its range: a body's front seen across its width (a torso
#: 0.3–0.45 m wide is 5–12 cm deeper at its sides than at its nearest point) plus the range noise.
SHELL_M = 0.12
SHELL_REL = 0.03
#: Fewest echoes in the far shell, and fewest distinct beams among them.
MIN_ECHOES = 3
MIN_BEAMS = 3


def end_of_travel(
    scan: LaserScan,
    lo_rad: float,
    hi_rad: float,
    config: SurfaceConfig | None = None,
    context: Sequence[LaserScan] = (),
) -> Surface | None:
    """The far shell of the echoes between bearings ``lo_rad`` and ``hi_rad`` (module docstring) as a weakly
    supported :class:`.surface.Surface` (``support`` its echoes over the window's beams times the scans), or
    None. ``context``: the frame's other scans (same beam geometry as ``scan``)."""
    cfg = config or SurfaceConfig()
    m = cfg.edge_margin * (hi_rad - lo_rad)
    win = window_indices(scan, lo_rad + m, hi_rad - m)
    if win.size < MIN_BEAMS:
        return None
    scans = same_beams_scans(scan, context)
    contiguous = int(win[-1]) - int(win[0]) + 1 == win.size  # no wrap: views, not copies
    sel = slice(int(win[0]), int(win[-1]) + 1) if contiguous else win
    with np.errstate(invalid="ignore"):
        r2 = np.where(
            np.stack([sc.valid[sel] for sc in scans]), np.stack([sc.ranges[sel] for sc in scans]), -np.inf
        )  # (scans, window beams), -inf where no valid echo
    far = float(r2.max())
    if not np.isfinite(far):
        return None
    depth = max(SHELL_M, SHELL_REL * far)
    shell2 = r2 >= far - depth
    n = int(np.count_nonzero(shell2))
    lam = float(np.count_nonzero((r2 < far - depth) & (r2 >= far - depth - cfg.background_m)))
    lam *= depth / cfg.background_m
    if n < max(MIN_ECHOES, lam + cfg.excess_sigmas * np.sqrt(lam) + cfg.excess_min):
        return None
    sid, pos = shell2.nonzero()
    beams = np.unique(pos)
    per_scan = np.bincount(sid, minlength=len(scans))
    if beams.size < MIN_BEAMS or np.count_nonzero(per_scan) < 2:
        return None
    shell = np.ones(sid.size, dtype=bool)
    r = r2[sid, pos]
    a = scan.angle_min + scan.angle_increment * win[pos[shell]].astype(np.float64)
    rr = r[shell]
    order = np.argsort(a, kind="stable")
    a, rr = a[order], rr[order]
    rng = float(np.min(rr))
    if (hi_rad - lo_rad) * rng < cfg.min_body_width_m:
        return None  # the image extent is too narrow for a body at that range (smoke near the rig)
    bearing = 0.5 * float(a[0] + a[-1])
    width = float(np.sqrt(max(rr[0] ** 2 + rr[-1] ** 2 - 2 * rr[0] * rr[-1] * np.cos(a[-1] - a[0]), 0.0)))
    rms = float(np.std(rr))
    main = np.unique(win[pos[shell][sid[shell] == 0]]).astype(np.intp)
    return Surface(
        rng,
        bearing,
        win[beams].astype(np.intp),
        n / (win.size * len(scans)),
        rms,
        width,
        a,
        rr,
        main,
        int(np.count_nonzero(per_scan >= 2)),
    )
