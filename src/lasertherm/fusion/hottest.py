"""The paper's rule (§3.3.3 "Results"): the distance to the hottest thing on the scan line.

Of the beams in view with a temperature, take the maximum temperature ``t_max`` along the scan line, the
window ``[t_max - w, t_max]`` (``w = 3 °C`` in the paper) and report the **minimum range** of the beams whose
temperature lies in that window ("the closest person has to be found first"). The temperature reported is
``t_max``; range and bearing are those of the minimum-range beam in the window.

This finds a radiator as readily as a person (paper Fig. 8): it is the hottest object, not a person test.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lasertherm.fusion.projection import ProjectedBeams


@dataclass(frozen=True)
class HottestTarget:
    """Result of the paper's rule.

    Attributes:
        range_m: minimum range of the beams in the window, metres.
        bearing_rad: angle of that beam (REP-103, counter-clockwise positive), radians.
        temperature_c: ``t_max``, °C.
        beam_index: index of the minimum-range beam in the scan.
        n_in_window: number of beams in ``[t_max - w, t_max]``.
    """

    range_m: float
    bearing_rad: float
    temperature_c: float
    beam_index: int
    n_in_window: int

    def to_json_dict(self) -> dict[str, float]:
        return {
            "range_m": round(self.range_m, 4),
            "bearing_deg": round(float(np.degrees(self.bearing_rad)), 3),
            "temperature_c": round(self.temperature_c, 2),
        }


def hottest_target(beams: ProjectedBeams, window_c: float = 3.0) -> HottestTarget | None:
    """Apply the paper's rule to the in-view beams; ``None`` if no beam has a temperature."""
    t = beams.temperature_c
    good = np.isfinite(t)
    if not np.any(good):
        return None
    t_max = float(np.max(t[good]))
    win = good & (t >= t_max - window_c)
    r = np.where(win, beams.range_m, np.inf)
    k = int(np.argmin(r))
    return HottestTarget(
        range_m=float(beams.range_m[k]),
        bearing_rad=float(beams.angle_rad[k]),
        temperature_c=t_max,
        beam_index=int(beams.index[k]),
        n_in_window=int(np.count_nonzero(win)),
    )
