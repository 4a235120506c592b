"""The target method's settings and its inputs and output per recording (issue 6).

:class:`ExtrinsicsConfig` (settings of every step), :class:`PoseData` (the features of one still pose: the
scan's V in the laser frame, metres, and the image pose hypotheses of the target) and
:class:`ExtrinsicsResult` (``T_camera_laser`` with its (6, 6) covariance of ``(δω [rad], δt [m])``, left
perturbation about the camera's axes, σ in degrees and millimetres, residual statistics). The NoIR method
(:mod:`lasertherm.calibration.noir`) returns the same result type.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.laser_features import NOMINAL_T_CAMERA_LASER, LaserFeatureConfig, VObservation
from lasertherm.calibration.still_poses import StillPoseConfig
from lasertherm.calibration.thermal_target import PoseCandidate, ThermalObservation, ThermalTargetConfig
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ExtrinsicsConfig:
    """Settings of the target method."""

    laser: LaserFeatureConfig = field(default_factory=LaserFeatureConfig)
    thermal: ThermalTargetConfig = field(default_factory=ThermalTargetConfig)
    still: StillPoseConfig = field(default_factory=StillPoseConfig)
    T_camera_laser_guess: RigidTransform | None = NOMINAL_T_CAMERA_LASER
    min_poses: int = 3
    loss: str = "soft_l1"
    f_scale: float = 3.0
    outlier_factor: float = 3.0
    outlier_min_rms: float = 3.0
    consensus_rot_deg: float = 8.0
    consensus_trans: float = 0.15
    max_initial_rms: float = 8.0
    min_range_sigma: float = 0.0005
    min_end_sigma: float = 0.0005
    max_sigma_rot_deg: float = 0.15
    max_sigma_trans_mm: float = 5.0
    max_hypotheses: int = 4
    rival_fraction: float = 0.75
    ambiguity_ratio: float = 1.5
    end_trim_beams: int = 1
    assign_ratio: float = 3.0
    misfit_refuse: float = 5.0
    plate_margin: float = 0.004
    max_inflation: float = 8.0
    note_inflation: float = 2.0


@dataclass(frozen=True)
class PoseData:
    """The features of one still pose.

    ``label``: a name for messages (``pose 3``); ``v``: laser V; ``thermal``: image outline;
    ``candidates``: image pose hypotheses."""

    label: str
    stamp_ns: int
    v: VObservation
    thermal: ThermalObservation | None
    candidates: tuple[PoseCandidate, ...]


@dataclass(frozen=True)
class ExtrinsicsResult:
    """Outcome of the calibration.

    Attributes:
        T_camera_laser: the extrinsic, ``p_camera = T_camera_laser @ p_laser``.
        covariance: (6, 6) of ``(δω [rad], δt [m])`` (left perturbation, camera axes).
        sigma: (6,) ``[σ_rx, σ_ry, σ_rz]`` degrees and ``[σ_tx, σ_ty, σ_tz]`` millimetres.
        T_camera_target: per used pose.
        poses_used: labels; poses_rejected: ``(label, reason)``.
        residuals: statistics per residual kind (RMS in physical units and in σ).
        information_eigen: eigenvalues of the scaled marginal information (rad·1 m and m).
        method: ``target`` (or ``noir``).
    """

    T_camera_laser: RigidTransform
    covariance: Array
    sigma: Array
    T_camera_target: tuple[RigidTransform, ...]
    poses_used: tuple[str, ...]
    poses_rejected: tuple[tuple[str, str], ...]
    residuals: dict[str, float]
    information_eigen: Array
    method: str = "target"
    pose_data: tuple[PoseData, ...] = ()
    pose_residuals: tuple[dict[str, Array], ...] = ()
    notes: tuple[str, ...] = ()
    inflation: float = 1.0

    @property
    def sigma_rotation_deg(self) -> Array:
        return self.sigma[:3].copy()

    @property
    def sigma_translation_mm(self) -> Array:
        return self.sigma[3:].copy()
