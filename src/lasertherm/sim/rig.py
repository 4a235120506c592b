"""The simulated sensor rig: laser scanner, thermal camera, NoIR camera, their true mounting.

Frames (docs/conventions.md): laser REP-103 (x forward, y left, z up), camera optical frames (x right,
y down, z forward), world REP-103 with z up (a room corner on the floor). The nominal mounting maps laser x
to camera z, laser y to camera -x and laser z to camera -y; the true transforms add a small misalignment so
that an identity-like guess is not the answer.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]

#: Rotation of the nominal mounting: columns are the laser axes expressed in the camera optical frame.
R_CAMERA_LASER_NOMINAL: Array = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def proper_rotation(R: npt.ArrayLike) -> Array:
    """Return ``R`` as a float (3, 3) array after asserting it is a proper rotation (``det = +1``)."""
    M = np.asarray(R, dtype=np.float64)
    assert M.shape == (3, 3), M.shape
    assert np.allclose(M.T @ M, np.eye(3), atol=1e-9), "rotation is not orthonormal"
    det = float(np.linalg.det(M))
    assert abs(det - 1.0) < 1e-9, f"rotation has det {det}: a left-handed frame"
    return M


def rot(axis_angles: str, angles: npt.ArrayLike) -> Array:
    """Rotation from intrinsic-free fixed-axis Euler angles (scipy lower-case sequence), radians; checked."""
    return proper_rotation(Rotation.from_euler(axis_angles, np.asarray(angles, dtype=np.float64)).as_matrix())


def make_transform(R: npt.ArrayLike, t: npt.ArrayLike) -> RigidTransform:
    """A :class:`RigidTransform` from a rotation that is asserted proper."""
    return RigidTransform(proper_rotation(R), np.asarray(t, dtype=np.float64))


@dataclass(frozen=True)
class LaserSpec:
    """The scanner (Pepperl+Fuchs R2000-like).

    Attributes:
        n_beams: beams per revolution (3600 -> 0.1°).
        angle_min: angle of beam 0 (radians); beams at ``angle_min + i * 2π / n_beams``.
        rate_hz: scans per second.
        range_min, range_max: metres; beyond ``range_max`` the scan reports ``+inf`` (REP-117 no return).
        range_sigma: Gaussian range noise, metres.
        sub_rays: rays cast per beam across its footprint (mixed pixels appear where they disagree).
        footprint: angular width of the beam footprint, radians (default one beam increment).
        intensity_noise: relative noise of the intensity.
    """

    n_beams: int = 3600
    angle_min: float = -np.pi
    rate_hz: float = 50.0
    range_min: float = 0.05
    range_max: float = 30.0
    range_sigma: float = 0.008
    sub_rays: int = 5
    footprint: float = 2 * np.pi / 3600
    intensity_noise: float = 0.02

    @property
    def angle_increment(self) -> float:
        return 2 * np.pi / self.n_beams

    def angles(self) -> Array:
        return self.angle_min + self.angle_increment * np.arange(self.n_beams, dtype=np.float64)


@dataclass(frozen=True)
class ThermalSpec:
    """Thermal camera rendering: frame rate, blur (Gaussian σ, pixels), NETD (K), edge supersampling."""

    rate_hz: float = 10.0
    blur_sigma_px: float = 1.0
    netd_k: float = 0.08
    supersample: int = 8


@dataclass(frozen=True)
class NoirSpec:
    """NoIR camera rendering: frame rate, laser stripe Gaussian σ (px), noise (DN), ambient light (DN for
    albedo 1; dark room), optical blur σ (px), stripe gain."""

    rate_hz: float = 5.0
    stripe_sigma_px: float = 2.5
    noise_dn: float = 2.0
    ambient_dn: float = 60.0
    blur_sigma_px: float = 0.7
    stripe_gain: float = 900.0
    supersample: int = 4


@dataclass(frozen=True)
class SimRig:
    """The sensor rig of the simulator.

    Attributes:
        thermal: thermal camera model (382×288, plumb_bob).
        noir: NoIR camera model (640×480, plumb_bob).
        T_camera_laser: true extrinsic, laser -> thermal camera.
        T_noir_laser: true extrinsic, laser -> NoIR camera.
        T_world_laser: pose of the laser in the room (level: rotation about z only).
        laser, thermal_spec, noir_spec: sensor behaviour.
        stamp0_ns: time of the first message of a session.
    """

    thermal: CameraModel
    noir: CameraModel
    T_camera_laser: RigidTransform
    T_noir_laser: RigidTransform
    T_world_laser: RigidTransform
    laser: LaserSpec = field(default_factory=LaserSpec)
    thermal_spec: ThermalSpec = field(default_factory=ThermalSpec)
    noir_spec: NoirSpec = field(default_factory=NoirSpec)
    stamp0_ns: int = 1_700_000_000_000_000_000

    @property
    def laser_height(self) -> float:
        return float(self.T_world_laser.t[2])

    def with_range_sigma(self, sigma: float) -> SimRig:
        return replace(self, laser=replace(self.laser, range_sigma=float(sigma)))

    @property
    def T_world_camera(self) -> RigidTransform:
        return self.T_world_laser @ self.T_camera_laser.inverse()

    @property
    def T_world_noir(self) -> RigidTransform:
        return self.T_world_laser @ self.T_noir_laser.inverse()


def _focal_for_fov(width: int, hfov_rad: float, D: Array) -> float:
    """fx such that the distorted image edge (half-width) sits at ``tan(hfov / 2)`` on the principal row."""
    x = np.tan(hfov_rad / 2.0)
    r2 = x * x
    k1, k2, _p1, _p2, k3 = D
    xd = x * (1 + k1 * r2 + k2 * r2 * r2 + k3 * r2**3)
    return float((width / 2.0) / xd)


def thermal_camera(
    D: npt.ArrayLike = (-0.25, 0.1, 0.0008, -0.0006, 0.0),
    hfov_deg: float = 62.0,
    width: int = 382,
    height: int = 288,
) -> CameraModel:
    """An Optris PI 400-like camera: 382×288, 62° horizontal field of view (distortion included), square
    pixels (vertical field of view ≈ 49°), principal point slightly off centre (``width / 2 - 0.3``,
    ``height / 2 + 0.2``). Other sizes and lenses (a PI 160's 160×120, a PI 640's 640×480) keep the
    distortion in normalised coordinates and the principal point's offset."""
    Dv = np.asarray(D, dtype=np.float64)
    f = _focal_for_fov(width, np.deg2rad(hfov_deg), Dv)
    K = np.array([[f, 0.0, width / 2 - 0.3], [0.0, f, height / 2 + 0.2], [0.0, 0.0, 1.0]])
    return CameraModel(width, height, K, "plumb_bob", Dv, "thermal")


def noir_camera(D: npt.ArrayLike = (-0.12, 0.05, 0.0004, 0.0003, 0.0), hfov_deg: float = 62.2) -> CameraModel:
    """A Raspberry Pi NoIR-like camera: 640×480, 62° horizontal field of view, mild barrel distortion."""
    Dv = np.asarray(D, dtype=np.float64)
    f = _focal_for_fov(640, np.deg2rad(hfov_deg), Dv)
    K = np.array([[f, 0.0, 321.3], [0.0, f, 238.6], [0.0, 0.0, 1.0]])
    return CameraModel(640, 480, K, "plumb_bob", Dv, "noir")


def mounting(offset_laser: npt.ArrayLike, misalignment_rpy_deg: npt.ArrayLike) -> RigidTransform:
    """``T_camera_laser`` of a camera whose centre sits at ``offset_laser`` (metres, laser frame) and whose
    orientation is the nominal one rotated by ``misalignment_rpy_deg`` (roll, pitch, yaw about the camera's
    own x, y, z axes, degrees)."""
    R_mis = rot("xyz", np.deg2rad(np.asarray(misalignment_rpy_deg, dtype=np.float64)))
    R = proper_rotation(R_mis @ R_CAMERA_LASER_NOMINAL)
    c = np.asarray(offset_laser, dtype=np.float64)
    return make_transform(R, -R @ c)


def default_rig(
    *,
    range_sigma: float = 0.008,
    thermal_rate_hz: float = 10.0,
    noir_rate_hz: float = 5.0,
    camera_offset: npt.ArrayLike = (0.012, -0.007, 0.160),
    camera_misalignment_deg: npt.ArrayLike = (1.3, -0.9, 1.6),
    noir_offset: npt.ArrayLike = (0.015, -0.004, 0.212),
    noir_misalignment_deg: npt.ArrayLike = (-0.8, 1.1, -0.6),
    laser_height: float = 1.0,
    netd_k: float = 0.08,
    blur_sigma_px: float = 1.0,
) -> SimRig:
    """The default rig: thermal camera ≈ 16 cm above the laser, NoIR ≈ 5 cm above the thermal camera, both
    looking forward with a misalignment of 1–2°, laser level at ``laser_height`` in a 12 m × 8 m room at
    ``(1.5, 4.0)`` looking along world +x."""
    T_world_laser = make_transform(np.eye(3), (1.5, 4.0, laser_height))
    return SimRig(
        thermal=thermal_camera(),
        noir=noir_camera(),
        T_camera_laser=mounting(camera_offset, camera_misalignment_deg),
        T_noir_laser=mounting(noir_offset, noir_misalignment_deg),
        T_world_laser=T_world_laser,
        laser=LaserSpec(range_sigma=range_sigma),
        thermal_spec=ThermalSpec(rate_hz=thermal_rate_hz, blur_sigma_px=blur_sigma_px, netd_k=netd_k),
        noir_spec=NoirSpec(rate_hz=noir_rate_hz),
    )
