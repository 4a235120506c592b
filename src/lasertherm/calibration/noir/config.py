"""Settings of the NoIR method (:class:`NoirConfig`): pixels of the named image, degrees where ``_deg``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from lasertherm.calibration.laser_features import (
    NOMINAL_T_CAMERA_LASER,
    LaserFeatureConfig,
)
from lasertherm.calibration.pnp import PnPConfig
from lasertherm.calibration.still_poses import StillPoseConfig
from lasertherm.calibration.thermal_target import (
    ThermalTargetConfig,
)
from lasertherm.geometry.transforms import RigidTransform

Mapping = Literal["affine", "homography"]


@dataclass(frozen=True)
class NoirConfig:
    """Settings of the NoIR method (pixels of the named image, degrees where ``_deg``).

    Attributes:
        clahe_clip, clahe_tile: CLAHE clip limit and tile grid.
        ridge_scales: Gaussian scales (px) of the Hessian ridge filter.
        ridge_rel: a ridge point needs at least this fraction of the stripe's typical strength.
        ridge_symmetry: the intensity drop on the ridge's weaker side must be at least this fraction of the
            drop on its stronger side (a line falls off on both sides, a plate's edge on one).
        ridge_min_run: ridge points must form chains spanning at least this many columns.
        mask_sigmas, mask_extra_px: inpainting mask half-width ``mask_sigmas · σ_best + mask_extra_px``
            (a Gaussian stripe of σ_s peaks at ``σ_best = √2 σ_s``: 2.2 σ_best ≈ 3 σ_s).
        edge_clearance_px: outline edge points closer than this to the inpainted line are not used.
        profile_half_px: half-length of the edge profiles of the NoIR outline (first pass; half of it next).
        inpaint_radius: ``cv2.inpaint`` neighbourhood (px).
        outline_margin_px: ridge points closer than this to the outline are not used for the line fits.
        line_ransac_px, line_ransac_iterations: RANSAC of the per-half line fits.
        min_line_points: fewest ridge points per half.
        min_crossing_angle_deg: a crossing of the scan line with an edge at a smaller angle is dropped.
        mapping: ``affine`` (the paper) or ``homography`` (plane-induced, undistorted).
        pnp: settings of the final PnP.
        seed: RANSAC seed (deterministic).
    """

    clahe_clip: float = 2.0
    clahe_tile: int = 8
    ridge_scales: tuple[float, ...] = (1.5, 2.5, 4.0, 6.0)
    ridge_rel: float = 0.25
    ridge_symmetry: float = 0.4
    ridge_min_run: int = 8
    mask_sigmas: float = 2.2
    mask_extra_px: float = 2.0
    edge_clearance_px: float = 4.0
    profile_half_px: float = 16.0
    inpaint_radius: int = 5
    outline_margin_px: float = 4.0
    line_ransac_px: float = 1.5
    line_ransac_iterations: int = 200
    min_line_points: int = 8
    min_crossing_angle_deg: float = 12.0
    mapping: Mapping = "homography"
    pnp: PnPConfig = field(default_factory=PnPConfig)
    laser: LaserFeatureConfig = field(default_factory=LaserFeatureConfig)
    thermal: ThermalTargetConfig = field(default_factory=ThermalTargetConfig)
    noir_target: ThermalTargetConfig = field(
        default_factory=lambda: ThermalTargetConfig(min_contrast_k=4.0, min_area_px=200.0)
    )
    still: StillPoseConfig = field(default_factory=StillPoseConfig)
    T_camera_laser_guess: RigidTransform = NOMINAL_T_CAMERA_LASER
    seed: int = 0
