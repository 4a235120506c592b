"""Fine scanners (the paper's Pepperl+Fuchs R2000: 0.014-0.071°, 10-50 Hz): rules stated in beams must not
change their meaning when a person is covered by ten times more beams. Simulated data made here."""

from __future__ import annotations

import numpy as np
import pytest

from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.pipeline import _grown
from lasertherm.fusion.surface import Surface
from lasertherm.sensors import LaserScan

N_BEAMS = 5040  # 0.071°, the R2000 at 50 Hz
INC = 2 * np.pi / N_BEAMS


def _body_scan(seed: int, visibility: float | None) -> tuple[LaserScan, np.ndarray, np.ndarray]:
    """A cylinder of 0.2 m radius whose nearest point is 1.05 m away at 8.5° (a wall at 8 m elsewhere), 1 cm
    range noise; in smoke (``visibility``, metres) each beam's first smoke echo is exponential with that
    mean and reported with probability 0.8 when it is in front of the body (else nothing), as
    benchmarks/smoke_family.py draws them. Returns the scan, the noiseless ranges and the beam angles."""
    rng = np.random.default_rng(seed)
    a = -np.pi + INC * np.arange(N_BEAMS)
    c, rad = 1.25, 0.2
    disc = rad**2 - (c * np.sin(a - np.radians(8.5))) ** 2
    body = np.where(
        (disc >= 0) & (np.abs(a) < 1.0), c * np.cos(a - np.radians(8.5)) - np.sqrt(np.maximum(disc, 0.0)), 8.0
    )
    r = body + rng.normal(0.0, 0.01, N_BEAMS)
    if visibility is not None:
        d = rng.exponential(visibility, N_BEAMS)
        r = np.where(d < r - 0.03, np.where(rng.random(N_BEAMS) < 0.8, d, np.inf), r)
    r = np.where(r < 0.05, np.inf, r)
    return LaserScan(0, -np.pi, INC, r, range_min=0.05, range_max=30.0), body, a


def _judged(scan: LaserScan, body: np.ndarray, a: np.ndarray, main: np.ndarray, win: np.ndarray) -> Surface:
    """The surface the rule judged over the frame's scans: the body's echoes (its inliers) at the body's
    nearest point; ``main``: the paired scan's echoes that were linked into it."""
    on = win[np.abs(scan.ranges[win] - body[win]) < 0.03]
    return Surface(float(body.min()), np.radians(8.5), win, 0.86, 0.01, 0.4, a[on], scan.ranges[on], main, 1)


@pytest.mark.parametrize("seed", range(20))
def test_a_run_of_chained_smoke_echoes_does_not_replace_the_judged_range(seed: int) -> None:
    """Dense smoke (visibility 1.55 m) at 0.071° over a frame's five scans: 70 echoes per degree, the smoke
    echoes in front of the body link to each other and to the body, and the paired scan's part of the
    window's one surface holds every echo it has there, 55 % of them the body's. The range stays the judged
    surface's (the body's); the paired scan's run is not grown into a nearest point among the smoke echoes
    (before: 0.62 m for a body at 1.05 m in benchmarks/smoke_family.py's 0.071° member; here up to 11 cm
    short, 3 of these 20 draws more than 10 cm)."""
    scan, body, a = _body_scan(seed, 1.55)
    win = np.flatnonzero((a >= 0.0) & (a <= np.radians(17.0)))
    main = win[np.isfinite(scan.ranges[win])]
    surf = _judged(scan, body, a, main, win)
    on_body = np.abs(scan.ranges[main] - body[main]) < 0.03
    assert 0.4 < np.mean(on_body) < 0.7  # the paired scan's run: the body's echoes and the smoke's
    grown = _grown(scan, surf, win.size // 2, SurfaceConfig())
    assert grown.range_m == pytest.approx(float(body.min()), abs=0.005)


def test_a_clean_run_at_a_fine_scanner_is_still_grown_over_the_whole_body() -> None:
    """Clear air at 0.071°: the paired scan's run is the surface; it is grown outward beyond the (shrunk)
    window over the whole body and gives the nearest point (within 1 cm)."""
    scan, body, a = _body_scan(3, None)
    win = np.flatnonzero((a >= np.radians(2.0)) & (a <= np.radians(15.0)))
    surf = _judged(scan, body, a, win, win)
    grown = _grown(scan, surf, win.size // 2, SurfaceConfig())
    assert grown.main_index.size > win.size + 20  # grown beyond the window at both edges
    assert grown.main_index.min() < win.min() and grown.main_index.max() > win.max()
    assert grown.range_m == pytest.approx(float(body.min()), abs=0.01)
