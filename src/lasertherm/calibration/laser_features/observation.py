"""Settings of the laser side and what it finds: the V target in one scan.

:data:`NOMINAL_T_CAMERA_LASER` (the rough mount guess: camera optical axis along the laser's +x),
:class:`LaserFeatureConfig`, :class:`Wing` (one straight wing: its points (n, 3) in the laser frame,
metres, ``z = 0``; line, end point and their σ) and :class:`VObservation` (two wings, the apex).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: The nominal mount: the camera's optical axis (z) along the laser's +x, camera x = laser -y,
#: camera y (down) = laser -z, no offset. ``p_camera = R p_laser``.
NOMINAL_T_CAMERA_LASER = RigidTransform(
    np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]), np.zeros(3)
)


@dataclass(frozen=True)
class LaserFeatureConfig:
    """Thresholds of the laser-side V detection (metres, degrees where named ``_deg``).

    ``beam_footprint``: the beam's angular footprint in beam increments. A beam lies on the target's line
    only when its whole footprint hits the plate, so the plate's edge lies uniformly between
    ``a_last + F/2`` and ``a_last + 1 + F/2`` increments: the end point is taken at ``a_last + (1 + F) / 2``
    (F = 0: point beams, half a beam outwards; R2000-like scanners: F ≈ 1).
    """

    fov_margin_deg: float = 3.0
    range_min: float = 0.3
    range_max: float = 12.0
    min_intensity: float | None = None
    mixed_pixel_threshold: float = 0.04
    jump_min: float = 0.08
    jump_beams: float = 8.0
    max_gap_beams: int = 12
    max_gap_distance: float = 0.12
    slit_margin: float = 1.5
    slit_extra: float = 0.02
    min_points_per_wing: int = 8
    angle_tol_low_deg: float = 9.0
    angle_tol_high_deg: float = 6.0
    max_line_rms: float = 0.015
    min_wing_fraction: float = 0.3
    wing_length_margin: float = 0.05
    max_wing_ratio: float = 5.0
    on_line_sigmas: float = 4.0
    beam_footprint: float = 1.0
    check_target_fit: bool = True


@dataclass(frozen=True)
class Wing:
    """One straight wing of the V in the scan.

    Attributes:
        points_laser: (N, 3) the wing's points (z = 0), ordered by beam, metres.
        beam_indices: (N,) their beam indices in the scan.
        line_point: (2,) a point of the fitted line (centroid), metres.
        direction: (2,) unit direction of the line, pointing from the apex outwards.
        end_laser: (3,) outer end point on the line (edge of the plate), sub-beam accuracy.
        end_sigma: standard deviation of ``end_laser`` along the line, metres.
        rms: RMS orthogonal residual of the points to the line, metres.
        end_beam: beam index of the last beam on the line at the outer end.
    """

    points_laser: Array
    beam_indices: IntArray
    line_point: Array
    direction: Array
    end_laser: Array
    end_sigma: float
    rms: float
    end_beam: int

    @property
    def n_points(self) -> int:
        return int(self.points_laser.shape[0])


@dataclass(frozen=True)
class VObservation:
    """The V target found in one scan.

    ``wings[0]`` holds the beams before the apex in beam order, ``wings[1]`` those after. Which triangle of
    the target each wing lies on is not decided here (the image is needed for that, see
    :mod:`lasertherm.calibration.extrinsics`).

    Attributes:
        stamp_ns: the scan's stamp.
        wings: the two wings in beam order.
        apex_laser: (3,) intersection of the two wing lines, metres.
        opening_angle: angle between the wings at the apex, radians.
        angle_increment: the scan's beam spacing, radians (signed).
        score: lower is better (angle misfit and line residuals, normalised by their tolerances).
    """

    stamp_ns: int
    wings: tuple[Wing, Wing]
    apex_laser: Array
    opening_angle: float
    angle_increment: float
    score: float = 0.0
    extra: dict[str, float] = field(default_factory=dict)

    @property
    def points_laser(self) -> Array:
        """(N0 + N1, 3) all wing points, wing 0 first."""
        return np.concatenate([self.wings[0].points_laser, self.wings[1].points_laser])

    @property
    def wing_labels(self) -> IntArray:
        """(N0 + N1,) 0 or 1: the wing of each row of :attr:`points_laser`."""
        return np.concatenate(
            [np.zeros(self.wings[0].n_points, np.int64), np.ones(self.wings[1].n_points, np.int64)]
        )

    @property
    def first_laser(self) -> Array:
        """(3,) outer end of wing 0 (first in beam order)."""
        return self.wings[0].end_laser

    @property
    def last_laser(self) -> Array:
        """(3,) outer end of wing 1 (last in beam order)."""
        return self.wings[1].end_laser

    @property
    def edge_points_laser(self) -> Array:
        """(3, 3) first end, apex, last end — the three edge points of the paper (§3.3.1)."""
        return np.stack([self.first_laser, self.apex_laser, self.last_laser])
