"""Constructed thermal images of bodies for the image detector's tests (simulated data, made here; not the
project simulator and not fusion_scenes.py's infinite cylinders).

The rig of fusion_scenes.py (382x288, 62°x49°, camera 16 cm above the laser); the laser 1.0 m above a flat
floor. Every pixel's ray (laser frame) is cast against axis-aligned boxes: a wall at ``x = wall_x``, the floor
(19 °C), a ceiling 3 m up (21 °C), a radiator against the wall (55 °C, 1 m wide, 0.5-1.5 m above the floor),
standing bodies (two legs, a torso with arms, a head), bodies lying on the floor (a box 1.7 m long across
the view) and crates (furniture at the wall's temperature). The image is blurred (Gaussian PSF), seen through
smoke of radiance ``smoke_c`` and transmittance ``tau`` (``T_apparent = tau · T + (1 − tau) · smoke_c``, one
factor for the whole frame) and given noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from fusion_scenes import _pixel_rays

from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

FLOOR_Z = -1.0  # laser frame: the laser 1 m above the floor
CEILING_Z = 2.0

Box = tuple[float, float, float, float, float, float]  # x0, x1, y0, y1, z0, z1 (laser frame, metres)


def standing_boxes(x: float, y: float, height: float = 1.75) -> list[Box]:
    """A standing body, front at ``x`` (laser frame), centred on ``y``: legs, torso with arms, head."""
    s = height / 1.75
    d = 0.25
    hip, shoulder = FLOOR_Z + 0.85 * s, FLOOR_Z + 1.47 * s
    return [
        (x, x + d, y - 0.17 * s, y - 0.03 * s, FLOOR_Z, hip),
        (x, x + d, y + 0.03 * s, y + 0.17 * s, FLOOR_Z, hip),
        (x, x + d, y - 0.25 * s, y + 0.25 * s, hip, shoulder),
        (x + 0.03, x + 0.2, y - 0.09 * s, y + 0.09 * s, shoulder + 0.04 * s, FLOOR_Z + height),
    ]


def lying_boxes(x: float, y0: float, y1: float) -> list[Box]:
    """A body lying on the floor across the view, front at ``x``, from ``y0`` to ``y1``."""
    return [(x, x + 0.35, y0, y1, FLOOR_Z, FLOOR_Z + 0.25)]


@dataclass
class BodyScene:
    wall_x: float = 7.0
    bodies: list[list[Box]] = field(default_factory=list)
    radiator_y: tuple[float, float] | None = None
    body_c: float = 33.0
    wall_c: float = 20.0
    #: furniture at the wall's temperature (boxes, laser frame), hiding what is behind it
    crates: list[Box] = field(default_factory=list)


def _hit_boxes(o: np.ndarray, d: np.ndarray, boxes: list[Box]) -> np.ndarray:
    """Distance along rays ``d`` (N, 3) from ``o`` to the nearest of ``boxes`` (inf: none)."""
    best = np.full(d.shape[0], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
    for b in boxes:
        lo, hi = np.array(b[0::2]), np.array(b[1::2])
        with np.errstate(invalid="ignore"):
            t0, t1 = (lo - o) * inv, (hi - o) * inv
        tn = np.nanmax(np.minimum(t0, t1), axis=1)
        tf = np.nanmin(np.maximum(t0, t1), axis=1)
        hit = (tf >= tn) & (tn > 0)
        best = np.where(hit & (tn < best), tn, best)
    return best


def body_image(
    scene: BodyScene,
    camera: CameraModel,
    T_camera_laser: RigidTransform,
    rng: np.random.Generator,
    *,
    tau: float = 1.0,
    smoke_c: float = 20.0,
    blur_px: float = 1.5,
    noise_c: float = 0.08,
) -> np.ndarray:
    """(H, W) apparent temperatures, °C (module docstring)."""
    T_laser_camera = T_camera_laser.inverse()
    d = _pixel_rays(camera) @ T_laser_camera.R.T
    o = T_laser_camera.t
    with np.errstate(divide="ignore", invalid="ignore"):
        t_wall = np.where(d[:, 0] > 1e-9, (scene.wall_x - o[0]) / d[:, 0], np.inf)
        t_floor = np.where(d[:, 2] < -1e-9, (FLOOR_Z - o[2]) / d[:, 2], np.inf)
        t_ceil = np.where(d[:, 2] > 1e-9, (CEILING_Z - o[2]) / d[:, 2], np.inf)
    dist = np.minimum(np.minimum(t_wall, t_floor), t_ceil)
    temp = np.where(
        dist == t_floor, scene.wall_c - 1.0, np.where(dist == t_ceil, scene.wall_c + 1.0, scene.wall_c)
    )
    if scene.radiator_y is not None:
        y0, y1 = scene.radiator_y
        t_rad = _hit_boxes(o, d, [(scene.wall_x - 0.1, scene.wall_x, y0, y1, FLOOR_Z + 0.5, FLOOR_Z + 1.5)])
        temp = np.where(t_rad < dist, 55.0, temp)
        dist = np.minimum(dist, t_rad)
    if scene.crates:
        t_c = _hit_boxes(o, d, scene.crates)
        temp = np.where(t_c < dist, scene.wall_c, temp)
        dist = np.minimum(dist, t_c)
    for body in scene.bodies:
        t_b = _hit_boxes(o, d, body)
        temp = np.where(t_b < dist, scene.body_c, temp)
        dist = np.minimum(dist, t_b)
    img = temp.reshape(camera.height, camera.width).astype(np.float32)
    if blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_px)
    img = tau * img + (1.0 - tau) * smoke_c
    return np.asarray(img + rng.normal(0.0, noise_c, img.shape), dtype=np.float32)


def bearing_deg(x: float, y: float) -> float:
    """Laser-frame bearing of a point, degrees (REP-103)."""
    return float(np.degrees(np.arctan2(y, x)))
