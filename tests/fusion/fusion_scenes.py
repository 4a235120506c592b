"""Synthetic scenes for the fusion tests (simulated data, made here; not the project simulator).

A rig like the paper's: thermal camera 382x288, 62°x49°, mild plumb_bob distortion, 16 cm above the laser,
looking along the laser's +x. The scene is a wall (20 °C) at x = wall_x, optional persons (vertical cylinders,
34 °C) and an optional radiator (a box against the wall, 55 °C, from z = -0.3 to 0.5 m). The scan is ray-cast
in the scan plane with Gaussian range noise; the thermal image is ray-cast from the camera centre, blurred
(Gaussian PSF) and given NETD noise.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import cv2
import numpy as np

from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

N_BEAMS = 3600


@functools.cache
def rig_camera() -> CameraModel:
    return CameraModel.from_fov(
        382, 288, np.radians(62.0), np.radians(49.0), D=[-0.05, 0.01, 0.0005, -0.0003, 0.0]
    )


def rig_extrinsics(height: float = 0.16, yaw: float = 0.0) -> RigidTransform:
    """``T_camera_laser`` for a camera ``height`` m above the laser, optical axis along laser +x (yawed)."""
    R_cam_from_laser = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    cy, sy = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])  # camera yawed by +yaw in the laser frame
    R = R_cam_from_laser @ Rz.T
    t = -R @ np.array([0.0, 0.0, height])
    return RigidTransform(R, t)


@dataclass
class Scene:
    wall_x: float = 6.0
    persons: list[tuple[float, float, float]] = field(default_factory=list)  # (x, y, radius)
    radiator: tuple[float, float, float] | None = None  # (y_min, y_max, depth) against the wall
    t_room: float = 20.0
    t_person: float = 34.0
    t_radiator: float = 55.0


def _ray_hits_2d(o: np.ndarray, d: np.ndarray, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Distance along horizontal ray directions d (N, 2) from o (2,), and the object id (0 wall, 1+ persons,
    -1 radiator); d need not be unit (distance in units of |d|)."""
    n = d.shape[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_wall = np.where(d[:, 0] > 1e-12, (scene.wall_x - o[0]) / d[:, 0], np.inf)
    best = t_wall.copy()
    obj = np.zeros(n, dtype=int)
    if scene.radiator is not None:
        y0, y1, depth = scene.radiator
        xf = scene.wall_x - depth
        with np.errstate(divide="ignore", invalid="ignore"):
            tf = np.where(d[:, 0] > 1e-12, (xf - o[0]) / d[:, 0], np.inf)
        yf = o[1] + tf * d[:, 1]
        hit = (yf >= y0) & (yf <= y1) & (tf > 0) & (tf < best)
        best = np.where(hit, tf, best)
        obj = np.where(hit, -1, obj)
    a = np.sum(d * d, axis=1)
    for k, (px, py, rad) in enumerate(scene.persons):
        oc = o - np.array([px, py])
        b = 2 * (d @ oc)
        c = oc @ oc - rad * rad
        disc = b * b - 4 * a * c
        with np.errstate(invalid="ignore"):
            tt = (-b - np.sqrt(disc)) / (2 * a)
        hit = (disc >= 0) & (tt > 0) & (tt < best)
        best = np.where(hit, tt, best)
        obj = np.where(hit, k + 1, obj)
    return best, obj


def make_scan(scene: Scene, rng: np.random.Generator, sigma: float = 0.01, stamp_ns: int = 0) -> LaserScan:
    inc = 2 * np.pi / N_BEAMS
    a = -np.pi + inc * np.arange(N_BEAMS)
    d = np.stack([np.cos(a), np.sin(a)], axis=1)
    r, _ = _ray_hits_2d(np.zeros(2), d, scene)
    r = r + rng.normal(0.0, sigma, r.size)
    r = np.where(np.isfinite(r) & (r < 30.0), r, np.inf)
    return LaserScan(stamp_ns, -np.pi, inc, r, range_min=0.05, range_max=30.0)


_RAYS: dict[int, tuple[CameraModel, np.ndarray]] = {}


def _pixel_rays(camera: CameraModel) -> np.ndarray:
    """Unit rays of every pixel centre (cached per camera object: undistortion is the slow part)."""
    hit = _RAYS.get(id(camera))
    if hit is None or hit[0] is not camera:
        vv, uu = np.mgrid[0 : camera.height, 0 : camera.width]
        uv = np.stack([uu.ravel(), vv.ravel()], axis=1).astype(float)
        hit = (camera, camera.unproject(uv))
        _RAYS[id(camera)] = hit
    return hit[1]


def make_thermal(
    scene: Scene,
    camera: CameraModel,
    T_camera_laser: RigidTransform,
    rng: np.random.Generator,
    blur_px: float = 1.5,
    stamp_ns: int = 0,
    *,
    person_z: tuple[float, float] = (-1.0, 0.8),
) -> ThermalFrame:
    """The thermal frame of ``scene``; persons are warm from ``person_z`` (low, high; m, laser frame: 0 is
    the scan plane) — the default a body whose middle the plane crosses, ``(-0.6, 1.0)`` one at leg height."""
    rays_cam = _pixel_rays(camera)
    T_laser_camera = T_camera_laser.inverse()
    rays = rays_cam @ T_laser_camera.R.T
    o = T_laser_camera.t
    dist, obj = _ray_hits_2d(o[:2], rays[:, :2], scene)
    z = o[2] + dist * rays[:, 2]
    temp = np.full(obj.size, scene.t_room)
    temp[(obj > 0) & (z > person_z[0]) & (z < person_z[1])] = scene.t_person
    temp[(obj == -1) & (z > -0.3) & (z < 0.5)] = scene.t_radiator
    img = temp.reshape(camera.height, camera.width).astype(np.float32)
    if blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_px)
    img = img + rng.normal(0.0, 0.08, img.shape).astype(np.float32)
    return ThermalFrame(stamp_ns, img)


def person_truth(x: float, y: float, radius: float) -> float:
    return float(np.hypot(x, y) - radius)
