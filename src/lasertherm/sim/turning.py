"""A turning rig with a late thermal camera: the recording that ``lasertherm time-offset`` needs.

The rig turns on the spot about the laser's vertical axis (the laser origin stays where it is, the yaw
follows a :class:`TurnProfile`). Three things a real turning recording has, and the static simulator does
not:

- **Per-beam times.** The scanner sweeps one revolution per scan: beam ``i`` is cast at
  ``stamp + i * time_increment`` from the rig's pose *at that instant* (ROS: the header stamp is the first
  beam's time). ``sweep=False`` makes instantaneous scans (``time_increment = 0``).
- **A thermal delay.** A frame exposed at ``t`` (the middle of its integration) is stamped
  ``t + thermal_latency_s`` (a driver that stamps on arrival).
- **Motion smear.** During the integration time the image moves by ``ω · integration_s`` radians: a
  horizontal box blur of that many pixels (edges get wider, they do not move).

Truth: per scan (``Session.truth_rows``, the usual fusion columns at mid-sweep plus ``yaw_deg``, the rig's
yaw at the stamp, ``persons`` and ``all_persons``) and per thermal frame (``truth["frames"]``: ``stamp_ns``,
``exposure_ns``, ``n_persons`` in the thermal view at the exposure instant, ``persons`` (their
``[range_m, bearing_deg]``), ``all_persons`` (every person, in view or not), ``nearest_range_m``,
``nearest_bearing_deg``, ``yaw_deg``); ``truth["scans"]`` repeats the per-scan ``persons`` /
``all_persons`` for the truth file. Bearings are in the laser frame at that
instant; ranges are noiseless (laser origin to the nearest body point in the scan plane).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sim.frames import thermal_frame
from lasertherm.sim.raycast import Box, EllipticCylinder, Primitive, cast
from lasertherm.sim.render import CameraRenderer, LaserRenderer, PixelRays, project_cv
from lasertherm.sim.rig import SimRig, make_transform, rot
from lasertherm.sim.scene import Material, Materials, Scene, build_room, person_primitives
from lasertherm.sim.session_common import Session, _progress, rig_truth
from lasertherm.sim.session_fusion import PersonPath, _person_prims, person_truth

Array = npt.NDArray[np.float64]

#: Default persons (laser-frame waypoints (range m, bearing deg) at the start pose): one standing, one
#: walking slowly to and fro.
TURNING_PERSONS: tuple[tuple[tuple[float, float], ...], ...] = (
    ((3.0, 8.0),),
    ((2.2, -16.0), (4.2, -6.0), (2.6, -12.0)),
)


@dataclass(frozen=True)
class TurnProfile:
    """The rig's yaw over time (radians, counter-clockwise about the laser's z, relative to the start pose).

    ``kind="sine"``: to and fro, ``yaw = A sin(2π t / period_s)`` with the peak rate ``rate_deg_s`` (so
    ``A = rate · period / 2π``; 63 °/s over 4 s sweeps ±40°). ``"constant"``: ``yaw = rate · t``.
    """

    rate_deg_s: float
    period_s: float = 4.0
    kind: str = "sine"

    def __post_init__(self) -> None:
        if self.kind not in ("sine", "constant"):
            raise InputError(f"turn profile must be 'sine' or 'constant', not {self.kind!r}")
        if not (np.isfinite(self.rate_deg_s) and self.period_s > 0):
            raise InputError("the turn rate must be finite and the period positive")

    def yaw(self, t: npt.ArrayLike) -> Array:
        tt = np.asarray(t, dtype=np.float64)
        w = np.deg2rad(self.rate_deg_s)
        if self.kind == "constant":
            return np.asarray(w * tt, dtype=np.float64)
        amp = w * self.period_s / (2 * np.pi)
        return np.asarray(amp * np.sin(2 * np.pi * tt / self.period_s), dtype=np.float64)

    def rate(self, t: npt.ArrayLike) -> Array:
        """Yaw rate, rad/s."""
        tt = np.asarray(t, dtype=np.float64)
        w = np.deg2rad(self.rate_deg_s)
        if self.kind == "constant":
            return np.full(tt.shape, w)
        return np.asarray(w * np.cos(2 * np.pi * tt / self.period_s), dtype=np.float64)


def turning_extras(materials: Materials) -> list[Primitive]:
    """Scene content with depth edges: a hot heating pipe 25 cm in front of the right wall, a door frame
    (two posts standing 12 cm out of the far wall, wall temperature) and a pillar (room temperature)."""
    pipe = materials.add(Material("heating pipe", 48.0, 0.7, 0.3))
    wall = materials.add(Material("door frame", 20.0, 0.6, 0.25))
    return [
        EllipticCylinder(7.5, 0.25, 0.04, 0.04, 0.0, 0.0, 3.0, pipe),
        Box(np.array([11.88, 2.0, 0.0]), np.array([12.0, 2.1, 2.1]), wall),
        Box(np.array([11.88, 3.0, 0.0]), np.array([12.0, 3.1, 2.1]), wall),
        Box(np.array([5.0, 6.1, 0.0]), np.array([5.3, 6.4, 3.0]), wall),
    ]


def _box_blur_u(img: Array, width_px: float) -> Array:
    """Horizontal box blur of ``width_px`` pixels (fractional ends), the smear of a camera turning about its
    vertical axis during the integration time."""
    if width_px < 0.25:
        return img
    half = width_px / 2.0
    m = int(np.ceil(half - 0.5))
    k = np.ones(2 * m + 1)
    k[[0, -1]] = half - (m - 0.5) if m > 0 else 1.0
    k /= k.sum()
    out = cv2.filter2D(img, -1, k.reshape(1, -1), borderType=cv2.BORDER_REPLICATE)
    return np.asarray(out, dtype=np.float64)


def _in_camera_sector(
    prims: Sequence[Primitive], T_world_camera: RigidTransform, half_fov: float
) -> list[int]:
    """Indices of the primitives whose bounding box can be in the camera's horizontal field of view (the room
    itself, index 0, always): culling speeds up the per-frame static render of a turning camera."""
    c = T_world_camera.t
    z = T_world_camera.R[:, 2]
    axis = float(np.arctan2(z[1], z[0]))
    keep = [0]
    for k, p in enumerate(prims[1:], start=1):
        lo, hi = p.bounds()
        xs, ys = np.array([lo[0], hi[0], lo[0], hi[0]]), np.array([lo[1], lo[1], hi[1], hi[1]])
        if lo[0] - 0.3 <= c[0] <= hi[0] + 0.3 and lo[1] - 0.3 <= c[1] <= hi[1] + 0.3:
            keep.append(k)
            continue
        az = np.angle(np.exp(1j * (np.arctan2(ys - c[1], xs - c[0]) - axis)))
        if np.ptp(az) > np.pi or np.any(np.abs(az) < half_fov):
            keep.append(k)
    return keep


def _pose(rig: SimRig, yaw0: float, yaw: float, pivot: Array | None = None) -> RigidTransform:
    """``T_world_laser`` of the rig turned by ``yaw`` from its start pose about the vertical axis through
    ``pivot`` (laser frame of the start pose, metres; None: the laser's own axis)."""
    if pivot is None:
        return make_transform(rot("z", yaw0 + yaw), rig.T_world_laser.t)
    p = np.array([pivot[0], pivot[1], 0.0])
    c = rig.T_world_laser.t + rot("z", yaw0) @ p  # the pivot in the world
    return make_transform(rot("z", yaw0 + yaw), c - rot("z", yaw0 + yaw) @ p)


def simulate_turning(
    rig: SimRig,
    *,
    turn_deg_s: float = 40.0,
    thermal_latency_s: float = 0.065,
    seed: int = 0,
    duration_s: float = 6.0,
    period_s: float = 4.0,
    profile: str = "sine",
    sweep: bool = True,
    integration_s: float = 0.008,
    paths: Sequence[PersonPath] | None = None,
    extras: bool = True,
    radiator: bool = True,
    thermal_supersample: int = 4,
    pivot_laser: tuple[float, float] | None = None,
    progress: bool = False,
) -> Session:
    """A fusion recording on a turning rig with late thermal stamps (module docstring).

    Args:
        turn_deg_s: peak yaw rate, °/s (0: a static rig).
        thermal_latency_s: how much later than its exposure a frame is stamped, seconds.
        sweep: per-beam times (``time_increment = 1 / (rate · n_beams)``); False: instantaneous scans.
        integration_s: thermal integration time (motion smear), seconds.
        paths: persons (default :data:`TURNING_PERSONS`, waypoints jittered by the seed).
        extras: the heating pipe, door frame and pillar of :func:`turning_extras`.
        pivot_laser: the rig turns about the vertical axis through this point ``(x, y)`` of the start pose's
            laser frame (a robot turning on the spot with the scanner ahead of its centre); None: about the
            laser's own axis. The laser then moves too: every beam is cast from the origin at its own time.
    """
    if not (np.isfinite(thermal_latency_s) and abs(thermal_latency_s) < 1.0):
        raise InputError("the thermal latency must be finite and below 1 s")
    if duration_s <= 0 or integration_s < 0:
        raise InputError("the duration must be positive and the integration time not negative")
    turn = TurnProfile(turn_deg_s, period_s, profile)
    pivot = None if pivot_laser is None else np.asarray(pivot_laser, dtype=np.float64)
    rng_scene = np.random.default_rng([seed, 1])
    rng = np.random.default_rng([seed, 2])
    if paths is None:
        paths = [
            PersonPath(
                tuple(
                    (r * float(rng_scene.uniform(0.95, 1.05)), b + float(rng_scene.uniform(-3.0, 3.0)))
                    for r, b in wps
                ),
                speed=0.5,
                pause_s=duration_s if len(wps) == 1 else 0.4,
            )
            for wps in TURNING_PERSONS
        ]
    mats = Materials()
    scene = build_room(mats, radiator=radiator)
    person_primitives(0.0, 0.0, 0.0, mats)  # register the materials
    for p in paths:
        person_primitives(0.0, 0.0, 0.0, mats, p.spec)
    static = list(scene.static) + (turning_extras(mats) if extras else [])
    scene = Scene(mats, static, scene.room_lo, scene.room_hi)
    R0 = rig.T_world_laser.R
    yaw0 = float(np.arctan2(R0[1, 0], R0[0, 0]))
    spec = rig.laser
    n = spec.n_beams
    dt_beam = 1.0 / (spec.rate_hz * n) if sweep else 0.0
    refl = mats.table("reflectivity")
    temps = mats.table("temperature_c")

    def persons_at(t: float) -> list[Primitive]:
        prims: list[Primitive] = []
        for p in paths:
            prims += _person_prims(rig, p, t, mats)
        return prims

    def truth_at(t: float) -> dict[str, Any]:
        """Persons whose nearest body point is in the thermal image and not hidden from the laser, at the
        rig's pose at ``t``."""
        rig_t = replace(rig, T_world_laser=_pose(rig, yaw0, float(turn.yaw(t)), pivot))
        allp = [_person_prims(rig, p, t, mats) for p in paths]  # placed in the start pose's frame
        ranges, bearings, everyone = [], [], []
        for k, prims in enumerate(allp):
            r, b = person_truth(rig_t, prims)
            if not np.isfinite(r):
                continue
            everyone.append([float(r), float(np.rad2deg(b))])
            p_laser = np.array([[r * np.cos(b), r * np.sin(b), 0.0]])
            p_camera = rig.T_camera_laser.apply(p_laser)
            uv = project_cv(rig.thermal, p_camera)[0]
            cam = rig.thermal
            in_img = (
                p_camera[0, 2] > 0.05
                and -0.5 <= uv[0] <= cam.width - 0.5
                and -0.5 <= uv[1] <= cam.height - 0.5
            )
            # hidden from the laser by the room's furniture or another person?
            o = rig_t.T_world_laser.t[None, :]
            p_w = rig_t.T_world_laser.apply(p_laser)
            d = p_w - o
            dist = float(np.linalg.norm(d))
            others = [q for j, pr in enumerate(allp) if j != k for q in pr]
            hit = cast(np.ascontiguousarray(o), d / dist, static[1:] + others)
            if in_img and not (float(hit.t[0]) < dist - 0.01):
                ranges.append(r)
                bearings.append(b)
        k = int(np.argmin(ranges)) if ranges else -1
        return {
            "persons": [[float(r), float(np.rad2deg(b))] for r, b in zip(ranges, bearings, strict=True)],
            "all_persons": everyone,
            "n_persons": len(ranges),
            "nearest_range_m": float(ranges[k]) if ranges else float("nan"),
            "nearest_bearing_deg": float(np.rad2deg(bearings[k])) if ranges else float("nan"),
            "n_persons_total": len(paths),
        }

    session = Session("fusion", rig, seed=seed)
    # ---- scans: every beam from the pose at its own time
    s = spec.sub_rays
    n_scans = int(np.floor(duration_s * spec.rate_hz + 1e-9)) + 1
    for k in _progress(list(range(n_scans)), "scans", progress):
        t = k / spec.rate_hz
        stamp = rig.stamp0_ns + round(t * 1e9)
        yaw_k = float(turn.yaw(t))
        ren = LaserRenderer(spec, _pose(rig, yaw0, yaw_k, pivot), [], refl)
        yaw_beams = turn.yaw(t + dt_beam * np.arange(n))
        delta = np.repeat(yaw_beams - yaw_k, s)  # extra yaw per sub-ray
        c, sn = np.cos(delta), np.sin(delta)
        d = ren.d.copy()
        ren.d = np.stack([c * d[:, 0] - sn * d[:, 1], sn * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
        if pivot is not None:  # the laser origin moves with the turn: each beam from where it was then
            o = np.array([_pose(rig, yaw0, float(y), pivot).t for y in yaw_beams[:: max(1, n // 64)]])
            idx = np.minimum(np.arange(n) // max(1, n // 64), o.shape[0] - 1)
            ren.o = np.ascontiguousarray(np.repeat(o[idx], s, axis=0))
        ren._sub_angles = np.mod(ren._sub_angles + delta, 2 * np.pi)
        ren.static = static
        ren.static_hits = cast(ren.o, ren.d, static)
        t_mid = t + dt_beam * n / 2
        geom = ren.geometry(persons_at(t_mid))
        scan = replace(ren.scan(geom, stamp, rng), time_increment=dt_beam, scan_time=1.0 / spec.rate_hz)
        session.scans.append(scan)
        row = {
            "stamp": stamp * 1e-9,
            "stamp_ns": stamp,
            **truth_at(t_mid),
            "yaw_deg": float(np.rad2deg(yaw_k)),
        }
        session.truth_rows.append(row)
    # ---- thermal frames: exposed at t, stamped t + latency, smeared over the integration time
    rays = PixelRays(rig.thermal)
    T_laser_camera = rig.T_camera_laser.inverse()
    rate = rig.thermal_spec.rate_hz
    left, right = rig.thermal.horizontal_fov()
    half_fov = max(abs(left), abs(right)) + np.radians(12.0)
    frames_truth: list[dict[str, Any]] = []
    n_frames = int(np.floor((duration_s - 0.013) * rate + 1e-9)) + 1
    for j in _progress(list(range(n_frames)), "thermal", progress):
        t = 0.013 + j / rate
        stamp = rig.stamp0_ns + round((t + thermal_latency_s) * 1e9)
        T_world_camera = _pose(rig, yaw0, float(turn.yaw(t)), pivot) @ T_laser_camera
        seen = [static[i] for i in _in_camera_sector(static, T_world_camera, half_fov)]
        cren = CameraRenderer(rig.thermal, T_world_camera, seen, temps, thermal_supersample, rays=rays)
        values = cren.render(persons_at(t), thermal_supersample)
        smear_px = abs(float(turn.rate(t))) * integration_s * rig.thermal.fx
        values = _box_blur_u(values, smear_px)
        session.thermal.append(thermal_frame(values, rig.thermal_spec, rng, stamp))
        frames_truth.append(
            {
                "stamp_ns": stamp,
                "exposure_ns": rig.stamp0_ns + round(t * 1e9),
                **truth_at(t),
                "yaw_deg": float(np.rad2deg(turn.yaw(t))),
            }
        )
    truth = rig_truth(rig)
    truth.update({"kind": "fusion", "seed": seed, "scenario": "turning", "radiator": bool(radiator)})
    truth["turn"] = {
        "profile": profile,
        "peak_rate_deg_s": float(turn_deg_s),
        "period_s": float(period_s),
        "about": "the laser's z axis (the laser origin stays put)"
        if pivot is None
        else f"the vertical axis through {list(map(float, pivot))} m of the start pose's laser frame",
    }
    truth["thermal_latency_s"] = float(thermal_latency_s)
    truth["integration_s"] = float(integration_s)
    truth["time_increment_s"] = float(dt_beam)
    truth["persons"] = [
        {"waypoints_range_m_bearing_deg": [[float(r), float(b)] for r, b in p.waypoints], "speed": p.speed}
        for p in paths
    ]
    truth["frames"] = frames_truth
    truth["scans"] = [
        {"stamp_ns": r["stamp_ns"], "persons": r["persons"], "all_persons": r["all_persons"]}
        for r in session.truth_rows
    ]
    session.truth = truth
    return session
