"""The paper's rule (§3.3.3 "Results"): the distance to the hottest thing on the scan line.

Of the beams in view with a temperature, take the maximum temperature ``t_max`` along the scan line, the
window ``[t_max - w, t_max]`` (``w = 3 °C`` in the paper) and report the **minimum range** of the beams whose
temperature lies in that window ("the closest person has to be found first"). The temperature reported is
``t_max``; range and bearing are those of the minimum-range beam in the window.

This finds a radiator as readily as a person (paper Fig. 8): it is the hottest object, not a person test.

**A range only from a solid surface** (as for persons, :mod:`lasertherm.fusion.surface`): in smoke the
minimum-range beam of the window is often a smoke echo that inherits the pixel of the hot thing behind it.
Given the scan, the window's beams are split into runs of neighbouring beams with nearly equal ranges
(:func:`lasertherm.fusion.surface.runs_on_surfaces`); the nearest run of at least ``min_beams`` beams gives
the range (its robust nearest point). No such run: ``range_m`` is ``None`` (``range_source: "none"``) and the
bearing is that of the hottest beam.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.persons import nearest_point
from lasertherm.fusion.projection import ProjectedBeams
from lasertherm.fusion.surface import runs_on_surfaces
from lasertherm.sensors import LaserScan


@dataclass(frozen=True)
class HottestTarget:
    """Result of the paper's rule.

    Attributes:
        range_m: minimum range of the beams in the window, metres (with a scan: of the nearest solid run;
            ``None`` if there is none).
        bearing_rad: angle of that beam (REP-103, counter-clockwise positive), radians.
        temperature_c: ``t_max``, °C.
        beam_index: index of the minimum-range beam in the scan.
        n_in_window: number of beams in ``[t_max - w, t_max]``.
    """

    range_m: float | None
    bearing_rad: float
    temperature_c: float
    beam_index: int
    n_in_window: int

    def to_json_dict(self) -> dict[str, float | str | None]:
        return {
            "range_m": None if self.range_m is None else round(self.range_m, 4),
            "range_source": "none" if self.range_m is None else "laser",
            "bearing_deg": round(float(np.degrees(self.bearing_rad)), 3),
            "temperature_c": round(self.temperature_c, 2),
        }


def hottest_target(
    beams: ProjectedBeams,
    window_c: float = 3.0,
    scan: LaserScan | None = None,
    surface: SurfaceConfig | None = None,
) -> HottestTarget | None:
    """Apply the paper's rule to the in-view beams; ``None`` if no beam has a temperature. With ``scan``
    the range comes only from a solid run of the window's beams (module docstring)."""
    t = beams.temperature_c
    good = np.isfinite(t)
    if not good.any():
        return None
    t_max = float(t[good].max())
    win = good & (t >= t_max - window_c)
    if scan is not None:
        pos = np.flatnonzero(win)
        runs = runs_on_surfaces(scan, beams.index[pos], surface)
        best: tuple[float, float, int] | None = None
        for run in runs:
            a = scan.angle_min + scan.angle_increment * run.astype(np.float64)
            rng, bearing = nearest_point(a, scan.ranges[run], 0.04)
            if best is None or rng < best[0]:
                best = (rng, bearing, int(run[np.argmin(scan.ranges[run])]))
        if best is None:
            k = int(np.argmax(np.where(good, t, -np.inf)))
            return HottestTarget(None, float(beams.angle_rad[k]), t_max, int(beams.index[k]), int(pos.size))
        return HottestTarget(best[0], best[1], t_max, best[2], int(pos.size))
    r = np.where(win, beams.range_m, np.inf)
    k = int(np.argmin(r))
    return HottestTarget(
        range_m=float(beams.range_m[k]),
        bearing_rad=float(beams.angle_rad[k]),
        temperature_c=t_max,
        beam_index=int(beams.index[k]),
        n_in_window=int(np.count_nonzero(win)),
    )
