"""Occlusion in the simulator's smoke recordings: boxes on the floor (:class:`Obstacle`) and the truth of a
standing person the laser sees only in part or not at all (:func:`visible_person_truth`,
:func:`standing_truth`), for :func:`lasertherm.sim.smoke.simulate_smoke` (``obstacles``, ``occlusion_truth``).
Laser frame: x forward, y left, metres; bearings REP-103.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from lasertherm.sim.raycast import Box, EllipticCylinder, Primitive, Sphere
from lasertherm.sim.render import BeamCast, project_cv
from lasertherm.sim.rig import SimRig
from lasertherm.sim.scene import Material, Materials
from lasertherm.sim.session_common import _Sensors
from lasertherm.sim.session_fusion import PersonPath, _person_prims, person_truth

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Obstacle:
    """A solid box standing on the floor (furniture, a crate, a partition wall): ``x_m`` and ``y_m`` its
    (low, high) extent in the laser frame (x forward, y left; metres; the box is axis-aligned in the room,
    so for a rig turned about z its laser-frame corners' bounding box), ``height_m`` its top above the
    floor. A box taller than the scan plane hides what is behind it from the laser; the camera, mounted
    above or below the scanner, may see a body over it."""

    x_m: tuple[float, float]
    y_m: tuple[float, float]
    height_m: float
    temperature_c: float = 20.0
    reflectivity: float = 0.55


def obstacle_prim(rig: SimRig, ob: Obstacle, mats: Materials) -> Box:
    mat = mats.add(Material("obstacle", ob.temperature_c, ob.reflectivity, 0.25))
    corners = np.array([[x, y, 0.0] for x in ob.x_m for y in ob.y_m])
    w = rig.T_world_laser.apply(corners)
    lo = np.array([w[:, 0].min(), w[:, 1].min(), 0.0])
    hi = np.array([w[:, 0].max(), w[:, 1].max(), float(ob.height_m)])
    return Box(lo, hi, mat)


def visible_person_truth(
    rig: SimRig, prims: Sequence[Primitive], center_range: Array, tol_m: float = 0.05
) -> tuple[float, float]:
    """Noiseless range (m) and bearing (rad, laser frame) of the nearest point of one person's body in the
    scan plane **that the laser sees**: of the torso's (or, at leg height, the legs') outline points, those
    whose beam (``center_range``, (N,) the scan's noiseless centre ranges, every body and obstacle in the
    scene) reaches them (``center_range >= distance - tol_m``: nothing nearer on that beam — another body,
    a box, the body's own front for its back). ``(inf, nan)`` when none is seen. Where the nearest point
    itself is seen this is :func:`person_truth`'s point."""
    from lasertherm.sim.raycast import EllipticCylinder

    o = rig.T_world_laser.t
    T_laser_world = rig.T_world_laser.inverse()
    n = center_range.size
    best, best_b = np.inf, float("nan")
    for p in prims:
        if not (isinstance(p, EllipticCylinder) and p.z0 <= o[2] <= p.z1):
            continue
        pts = p.outline(8192)
        p_l = T_laser_world.apply(np.column_stack([pts[:, 0], pts[:, 1], np.full(len(pts), o[2])]))
        dist = np.hypot(p_l[:, 0], p_l[:, 1])
        bear = np.arctan2(p_l[:, 1], p_l[:, 0])
        i = np.round((bear - rig.laser.angle_min) / rig.laser.angle_increment).astype(np.int64) % n
        seen = center_range[i] >= dist - tol_m
        if np.any(seen):
            k = int(np.flatnonzero(seen)[np.argmin(dist[seen])])
            if dist[k] < best:
                best, best_b = float(dist[k]), float(bear[k])
    return best, best_b


def standing_truth(
    rig: SimRig,
    sensors: _Sensors,
    paths: Sequence[PersonPath],
    t: float,
    *,
    mats: Materials,
    geom: BeamCast,
    dyn: Sequence[Primitive],
    occlusion_truth: bool,
) -> tuple[list[float], list[float], list[float], list[tuple[float, float, float]]]:
    """The standing persons in view at ``t`` (:func:`simulate_smoke`): their ranges (m), bearings and body
    centres' bearings (degrees), and (``occlusion_truth``) the persons the laser does not see but the
    camera does as ``(range, bearing, centre bearing)``."""
    cam = rig.thermal
    ranges: list[float] = []
    bearings: list[float] = []
    centres: list[float] = []
    hidden: list[tuple[float, float, float]] = []
    for p in paths:
        prims = _person_prims(rig, p, t, mats)
        if occlusion_truth:
            r, b = visible_person_truth(rig, prims, geom.center_range)
            if not np.isfinite(r):
                r, b = person_truth(rig, prims)
                if np.isfinite(r) and _body_seen(rig, sensors, prims, dyn):
                    hidden.append((r, float(np.degrees(b)), _centre_deg(p, t)))
                continue
        else:
            r, b = person_truth(rig, prims)
        if not np.isfinite(r):
            continue
        p_camera = rig.T_camera_laser.apply(np.array([[r * np.cos(b), r * np.sin(b), 0.0]]))
        uv = project_cv(cam, p_camera)[0]
        in_img = (
            p_camera[0, 2] > 0.05 and -0.5 <= uv[0] <= cam.width - 0.5 and -0.5 <= uv[1] <= cam.height - 0.5
        )
        i = int(np.round((b - rig.laser.angle_min) / rig.laser.angle_increment)) % rig.laser.n_beams
        if in_img and bool(geom.center_range[i] >= r - 0.05):
            ranges.append(r)
            bearings.append(float(np.degrees(b)))
            centres.append(_centre_deg(p, t))
    return ranges, bearings, centres, hidden


def _body_seen(rig: SimRig, sensors: _Sensors, prims: Sequence[Primitive], dyn: Sequence[Primitive]) -> bool:
    """Whether the thermal camera sees a part of one person's body (``prims``; ``dyn`` every dynamic
    primitive of the scene) inside its image: the front (towards the camera) of the head or of the torso at
    five heights."""

    c_cam = np.asarray(rig.T_world_camera.t)
    pts = []
    for p in prims:
        if isinstance(p, Sphere):
            centres, depth = [np.asarray(p.center)], float(p.radius)
        elif isinstance(p, EllipticCylinder) and p.z1 > 1.0:  # the torso (the legs end at its bottom)
            centres = [np.array([p.cx, p.cy, z]) for z in np.linspace(p.z0 + 0.05, p.z1 - 0.03, 5)]
            depth = float(min(p.a, p.b))
        else:
            continue
        for c in centres:
            u = c_cam - c
            u[2] = 0.0 if not isinstance(p, Sphere) else u[2]
            pts.append(c + 0.97 * depth * u / max(float(np.linalg.norm(u)), 1e-9))
    if not pts:
        return False
    pw = np.array(pts)
    p_camera = rig.T_world_camera.inverse().apply(pw)
    uv = project_cv(rig.thermal, p_camera)
    cam = rig.thermal
    in_img = (
        (p_camera[:, 2] > 0.05)
        & (uv[:, 0] >= 0)
        & (uv[:, 0] < cam.width)
        & (uv[:, 1] >= 0)
        & (uv[:, 1] < cam.height)
    )
    return bool(np.any(in_img & sensors.thermal.visible(pw, list(dyn), tol=0.02)))


def _centre_deg(path: PersonPath, t: float) -> float:
    """Bearing (degrees, laser frame) of the torso's axis of the person on ``path`` at ``t`` (s)."""
    c = path.center_at(t)
    return float(np.degrees(np.arctan2(c[1], c[0])))


__all__ = ["Obstacle", "obstacle_prim", "standing_truth", "visible_person_truth"]
