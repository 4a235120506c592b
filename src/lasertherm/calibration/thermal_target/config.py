"""Settings of the thermal side of the target method (:class:`ThermalTargetConfig`; kelvin, pixels)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ThermalTargetConfig:
    """Thresholds of the thermal target detection (pixels, kelvin)."""

    min_contrast_k: float = 2.0
    min_area_px: float = 60.0
    close_px: int = 5
    profile_half_px: float = 6.0
    plateau_px: float = 1.5
    profile_step_px: float = 0.25
    corner_exclusion: float = 0.12
    corner_exclusion_px: float = 3.0
    border_px: float = 2.0
    min_edge_points: int = 6
    min_edge_sigma_px: float = 0.002
    clean_px: float = 2.5
    clean_fraction: float = 0.3
    join_min_area: float = 0.3
    join_max_gap: float = 0.3
