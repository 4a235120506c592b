"""Helpers of the robustness tests: small camera/rig, a ray-cast V scan, the hypothesis profile (simulated
data built here; no shared files). A module of its own name, not conftest.py, so that it cannot be confused
with another folder's conftest when imported."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from hypothesis import settings

from lasertherm.calibration.target import Target, default_target
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan

#: Hypothesis profile of this folder: few examples, no deadline, derandomised (the suite is deterministic).
PROPERTY = settings(max_examples=40, deadline=None, derandomize=True, database=None)

T0 = 1_700_000_000_000_000_000
R_NOMINAL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def camera() -> CameraModel:
    """A 382x288 thermal-like camera with 62° horizontal field of view and barrel distortion."""
    f = 300.0
    K = np.array([[f, 0.0, 190.7], [0.0, f, 144.2], [0.0, 0.0, 1.0]])
    return CameraModel(382, 288, K, "plumb_bob", np.array([-0.25, 0.1, 0.0008, -0.0006, 0.0]), "thermal")


def T_camera_laser() -> RigidTransform:
    """Camera 16 cm above the laser, looking along the laser's +x."""
    c = np.array([0.012, -0.007, 0.16])
    return RigidTransform(R_NOMINAL, -R_NOMINAL @ c)


def target_segments(target: Target, T_laser_target: RigidTransform) -> list[tuple[Any, Any]]:
    """The 2-D segments where the target's triangles cut the scan plane z = 0 (laser frame)."""
    segs = []
    for tri in target.triangles:
        p = T_laser_target.apply(tri)
        pts = []
        for a, b in ((0, 1), (1, 2), (2, 0)):
            za, zb = p[a, 2], p[b, 2]
            if (za <= 0 < zb) or (zb <= 0 < za):
                s = za / (za - zb)
                pts.append(p[a, :2] + s * (p[b, :2] - p[a, :2]))
        if len(pts) == 2:
            segs.append((pts[0], pts[1]))
    return segs


def raycast_segments(
    angles: npt.NDArray[np.float64], segs: list[tuple[Any, Any]], background: float = math.inf
) -> npt.NDArray[np.float64]:
    """Range of each ray ``(cos a, sin a)`` to the nearest segment (``background`` if none)."""
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    best = np.full(angles.size, background)
    for a, b in segs:
        e = b - a
        den = d[:, 0] * (-e[1]) - d[:, 1] * (-e[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (a[0] * (-e[1]) - a[1] * (-e[0])) / den
            s = (d[:, 0] * a[1] - d[:, 1] * a[0]) / den
        hit = (np.abs(den) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
        best = np.where(hit & (t < best), t, best)
    return best


def v_scan(
    distance: float = 2.0,
    yaw_deg: float = 0.0,
    n_beams: int = 3600,
    fov: float = 2 * math.pi,
    sigma: float = 0.0,
    seed: int = 0,
    stamp_ns: int = T0,
    background: float = 6.0,
) -> LaserScan:
    """A scan of the default V target standing ``distance`` in front of the laser (its concave side facing
    the laser, hinge centred on the scan plane), on a wall at ``background`` metres."""
    target = default_target()
    yaw = math.pi + math.radians(yaw_deg)
    R = np.array([[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    T = RigidTransform(R, np.array([distance, 0.0, -0.4]))
    inc = fov / n_beams
    angle_min = -fov / 2 if fov < 2 * math.pi else -math.pi
    angles = angle_min + inc * np.arange(n_beams)
    r = raycast_segments(angles, target_segments(target, T), background)
    if sigma:
        r = r + np.random.default_rng(seed).normal(0.0, sigma, r.size)
    return LaserScan(stamp_ns, angle_min, inc, r, range_min=0.05, range_max=30.0)


def all_finite(*values: Any) -> bool:
    """True if every number in the (nested) arrays/floats is finite."""
    for v in values:
        a = np.asarray(v, dtype=np.float64)
        if not np.all(np.isfinite(a)):
            return False
    return True


def assert_one_line(err: BaseException) -> None:
    """The CLI prints a LaserthermError as one line: its message must not span lines."""
    assert "\n" not in str(err), f"multi-line error message: {err!r}"
