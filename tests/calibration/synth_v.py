"""Minimal geometric generator for the extrinsic-calibration tests (simulated data, not the simulator).

Scans: rays of the scan plane intersected with the target triangles (and an optional wall behind). Thermal
images: per-pixel ray casting of the triangles through the camera model (supersampled), Gaussian blur, noise.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from lasertherm.calibration.target import Target
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

R_NOMINAL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def true_extrinsic() -> RigidTransform:
    R = Rotation.from_euler("xyz", [1.3, -0.9, 1.6], degrees=True).as_matrix() @ R_NOMINAL
    c = np.array([0.012, -0.007, 0.16])
    return RigidTransform(R, -R @ c)


def small_camera() -> CameraModel:
    f = 160.0
    K = np.array([[f, 0, 95.3], [0, f, 72.1], [0, 0, 1]])
    return CameraModel(192, 144, K, "plumb_bob", np.array([-0.2, 0.08, 0.0005, -0.0004, 0.0]), "thermal")


def ray_triangles(o: np.ndarray, d: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """(N,) nearest hit distance of rays ``o + t d`` (d unit) with triangles (T, 3, 3); inf if none."""
    best = np.full(d.shape[0], np.inf)
    for tri in tris:
        v0, v1, v2 = tri
        e1, e2 = v1 - v0, v2 - v0
        p = np.cross(d, e2)
        det = p @ e1
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            inv = 1.0 / det
            s = o - v0
            u = np.einsum("ij,ij->i", s, p) * inv if s.ndim == 2 else (p @ s) * inv
            q = np.cross(s, e1)
            v = (d @ q if q.ndim == 1 else np.einsum("ij,ij->i", d, q)) * inv
            t = (q @ e2 if q.ndim == 1 else np.einsum("ij,j->i", q, e2)) * inv
        with np.errstate(invalid="ignore"):
            hit = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        best = np.where(hit & (t < best), t, best)
    return best


def pose_laser_target(
    yaw_deg: float, tilt_deg: float, roll_deg: float, dist: float, lateral: float, height: float
) -> RigidTransform:
    """Target facing the laser (target +x towards the laser), hinge roughly vertical; ``height`` is the
    laser plane's height above the hinge bottom."""
    # base: target x -> laser -x, target z -> laser z
    R0 = np.array([[-1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0]])
    Rm = Rotation.from_euler("zyx", [yaw_deg, tilt_deg, roll_deg], degrees=True).as_matrix()
    R = R0 @ Rm
    t = np.array([dist, lateral, 0.0]) - R @ np.array([0.0, 0.0, height])
    return RigidTransform(R, t)


def make_scan(
    target: Target,
    T_laser_target: RigidTransform,
    *,
    n_beams: int = 3600,
    angle_min: float = -np.pi,
    sigma: float = 0.0,
    wall: float | None = 4.5,
    rng: np.random.Generator | None = None,
    sub_rays: int = 1,
    stamp_ns: int = 0,
    increment: float | None = None,
) -> LaserScan:
    inc = 2 * np.pi / n_beams if increment is None else increment
    a = angle_min + inc * np.arange(n_beams)
    tri_l = np.stack([T_laser_target.apply(t) for t in target.triangles])
    offs = (np.arange(sub_rays) - (sub_rays - 1) / 2) / max(sub_rays, 1) * inc
    acc = np.zeros(n_beams)
    for o in offs:
        d = np.stack([np.cos(a + o), np.sin(a + o), np.zeros(n_beams)], axis=1)
        r = ray_triangles(np.zeros(3), d, tri_l)
        if wall is not None:
            with np.errstate(divide="ignore"):
                rw = np.where(d[:, 0] > 1e-6, wall / np.where(d[:, 0] > 1e-6, d[:, 0], 1.0), np.inf)
            r = np.minimum(r, rw)
        acc += r
    r = acc / len(offs)
    if sigma > 0:
        assert rng is not None
        r = r + rng.normal(0.0, sigma, n_beams)
    return LaserScan(stamp_ns, angle_min, inc, r, range_min=0.05, range_max=30.0)


def make_thermal(
    target: Target,
    T_camera_target: RigidTransform,
    camera: CameraModel,
    *,
    hot: float = 45.0,
    cold: float = 21.0,
    blur: float = 0.8,
    netd: float = 0.0,
    rng: np.random.Generator | None = None,
    ss: int = 3,
    stamp_ns: int = 0,
) -> ThermalFrame:
    w, h = camera.width, camera.height
    g = (np.arange(ss) + 0.5) / ss - 0.5
    us, vs = np.meshgrid(np.arange(w * ss) / ss + g[0] + 0.0, np.arange(h * ss) / ss + g[0])
    uv = np.stack([us.ravel(), vs.ravel()], axis=1)
    rays = camera.unproject(uv)
    tri_c = np.stack([T_camera_target.apply(t) for t in target.triangles])
    hit = np.isfinite(ray_triangles(np.zeros(3), rays, tri_c))
    img = np.where(hit, hot, cold).reshape(h * ss, w * ss)
    img = img.reshape(h, ss, w, ss).mean(axis=(1, 3))
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    if netd > 0:
        assert rng is not None
        img = img + rng.normal(0, netd, img.shape)
    return ThermalFrame(stamp_ns, img.astype(np.float32))


def standard_poses(n: int, seed: int = 0) -> list[RigidTransform]:
    """Varied poses: distance 1.6-3 m, yaw ±25°, tilt ±20°, roll ±10°, scan height 0.2-0.6 m."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        tilt = [-18.0, 0.0, 18.0][i % 3] + rng.uniform(-3, 3)
        out.append(
            pose_laser_target(
                rng.uniform(-25, 25),
                tilt,
                rng.uniform(-10, 10),
                rng.uniform(1.6, 3.0),
                rng.uniform(-0.4, 0.4),
                rng.uniform(0.22, 0.58),
            )
        )
    return out
