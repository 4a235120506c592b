"""The fusion's settings: :class:`FusionConfig`, every threshold with its default (the one source of them).

``lasertherm fuse`` (its argparse defaults), the ROS 1 node (its ``~parameters``) and the library read the
defaults from here. Pure data: no IO, no ROS.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lasertherm.errors import InputError

__all__ = ["FusionConfig"]


@dataclass(frozen=True)
class FusionConfig:
    """Every threshold of the fusion (defaults tuned on the simulator; see docs/fusion.md).

    Attributes:
        band_c: human surface-temperature band (low, high), °C.
        hottest_window_c: the paper's window below ``t_max`` for the hottest target, °C.
        tolerance_ms: maximum |stamp difference| when pairing a thermal frame with a scan, milliseconds.
        jump_abs_m, jump_rel: cluster break where consecutive ranges differ by more than
            ``max(jump_abs_m, jump_rel * r)``.
        max_gap_beams: invalid beams tolerated inside a cluster.
        halo_px: beams this close (image pixels) to a cluster end bordering a nearer cluster are halo.
        rim_px: beams this close (image pixels) to a beam hotter than the band are a hot object's rim.
        max_hot_fraction: a cluster with more of its in-view beams hotter than the band is a hot object.
        warm_fraction: fraction of a person's core beams that must lie in the band.
        min_core_beams: fewest core (non-halo, non-rim) in-view beams a person needs.
        min_width_m, max_width_m: plausible chord width of a person's cluster, metres.
        front_depth_m: depth of the window fitted for the nearest point, metres.
        run_gap_beams, min_bump_m: warm runs inside a non-person cluster (persons merged with the background):
            largest gap in a run, and how far (m) the run must stand in front of the beams beside it.
        track_gate_m, track_max_speed_mps, track_max_age_s: tracker gating (:mod:`.tracking`).
        coast_blind_zone: follow a tracked person into the blind zone with the laser alone (reported with
            ``in_blind_zone`` and the temperature last measured).
    """

    band_c: tuple[float, float] = (28.0, 38.0)
    hottest_window_c: float = 3.0
    tolerance_ms: float = 15.0
    jump_abs_m: float = 0.15
    jump_rel: float = 0.03
    max_gap_beams: int = 3
    halo_px: float = 6.0
    rim_px: float = 8.0
    max_hot_fraction: float = 0.2
    warm_fraction: float = 0.6
    min_core_beams: int = 3
    min_width_m: float = 0.08
    max_width_m: float = 1.2
    front_depth_m: float = 0.04
    run_gap_beams: int = 3
    min_bump_m: float = 0.08
    track_gate_m: float = 0.5
    track_max_speed_mps: float = 2.5
    track_max_age_s: float = 1.0
    coast_blind_zone: bool = True

    def __post_init__(self) -> None:
        lo, hi = self.band_c
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(f"temperature band must be LOW,HIGH with LOW < HIGH, got {self.band_c}")
        if self.hottest_window_c < 0 or self.tolerance_ms < 0:
            raise InputError("hottest window and pairing tolerance must not be negative")
        if not (0 < self.min_width_m < self.max_width_m):
            raise InputError("person widths must satisfy 0 < min_width_m < max_width_m")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["band_c"] = list(self.band_c)
        return d
