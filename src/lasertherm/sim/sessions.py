"""Simulated recording sessions: extrinsics (V target at still poses, carried between them), intrinsics
(circle-grid board at many poses), fusion (persons, radiator).

Every session is deterministic for its ``seed``: the scene (poses, paths) comes from
``default_rng([seed, 1])``, the sensor noise from ``default_rng([seed, 2])``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation, Slerp

from lasertherm.calibration.target import Target, default_target
from lasertherm.errors import InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import Image, LaserScan, ThermalFrame
from lasertherm.sim.frames import laser_spots_laser, noir_frame, stripe_spots, thermal_frame
from lasertherm.sim.raycast import Primitive, cast
from lasertherm.sim.render import BeamCast, CameraRenderer, LaserRenderer, project_cv, undistort
from lasertherm.sim.rig import SimRig, make_transform, proper_rotation, rot
from lasertherm.sim.scene import (
    BoardSpec,
    Materials,
    PersonSpec,
    Scene,
    board_primitive,
    build_room,
    person_primitives,
    target_primitive,
)

Array = npt.NDArray[np.float64]
K = TypeVar("K")

TOPICS = {
    "scan": "/scan",
    "thermal": "/thermal/image_raw",
    "thermal_info": "/thermal/camera_info",
    "noir": "/noir/image_raw",
    "noir_info": "/noir/camera_info",
}


@dataclass
class Session:
    """A simulated recording held in memory.

    Attributes:
        kind: ``"extrinsics"``, ``"intrinsics"`` or ``"fusion"``.
        rig: the rig that recorded it (true cameras and transforms).
        scans, thermal, noir: the messages, each in stamp order.
        truth: YAML-able mapping (``T_camera_laser`` 4×4 nested list, ``T_noir_laser``, ``intrinsics``,
            and per session kind ``poses`` / ``views`` / ``persons``), see docs/simulator.md.
        truth_rows: fusion: one row per scan (``stamp``, ``stamp_ns``, ``n_persons``, ``nearest_range_m``,
            ``nearest_bearing_deg``, ``n_persons_total``); empty for the other kinds.
        target: the calibration target (extrinsics), board: the circle grid (intrinsics).
    """

    kind: str
    rig: SimRig
    scans: list[LaserScan] = field(default_factory=list)
    thermal: list[ThermalFrame] = field(default_factory=list)
    noir: list[Image] = field(default_factory=list)
    truth: dict[str, Any] = field(default_factory=dict)
    truth_rows: list[dict[str, Any]] = field(default_factory=list)
    target: Target | None = None
    board: BoardSpec | None = None
    seed: int = 0


# ---- helpers ---------------------------------------------------------------------------------------


def _matrix_list(T: RigidTransform) -> list[list[float]]:
    return [[float(v) for v in row] for row in T.matrix]


def _camera_truth(cam: CameraModel) -> dict[str, Any]:
    return {
        "width": cam.width,
        "height": cam.height,
        "distortion_model": cam.distortion_model,
        "K": [[float(v) for v in row] for row in cam.K],
        "D": [float(v) for v in cam.D],
        "fx": cam.fx,
        "fy": cam.fy,
        "cx": cam.cx,
        "cy": cam.cy,
    }


def rig_truth(rig: SimRig) -> dict[str, Any]:
    """The rig part of a session's truth mapping."""
    rvec, tvec = rig.T_camera_laser.as_rvec_tvec()
    return {
        "T_camera_laser": _matrix_list(rig.T_camera_laser),
        "rvec_camera_laser": [float(v) for v in rvec],
        "tvec_camera_laser": [float(v) for v in tvec],
        "T_noir_laser": _matrix_list(rig.T_noir_laser),
        "T_camera_noir": _matrix_list(rig.T_camera_laser @ rig.T_noir_laser.inverse()),
        "T_world_laser": _matrix_list(rig.T_world_laser),
        "intrinsics": {"thermal": _camera_truth(rig.thermal), "noir": _camera_truth(rig.noir)},
        "laser": {
            "n_beams": rig.laser.n_beams,
            "rate_hz": rig.laser.rate_hz,
            "range_sigma": rig.laser.range_sigma,
            "range_max": rig.laser.range_max,
            "sub_rays": rig.laser.sub_rays,
        },
        "thermal": {
            "rate_hz": rig.thermal_spec.rate_hz,
            "netd_k": rig.thermal_spec.netd_k,
            "blur_sigma_px": rig.thermal_spec.blur_sigma_px,
            "encoding": "mono16 optris (degC = raw / 10 - 100)",
        },
        "noir": {"rate_hz": rig.noir_spec.rate_hz, "stripe_sigma_px": rig.noir_spec.stripe_sigma_px},
        "topics": dict(TOPICS),
    }


def _stamps(rig: SimRig, duration_s: float, rate_hz: float, offset_s: float) -> list[tuple[float, int]]:
    """(time since start s, stamp_ns) at ``rate_hz`` over ``[0, duration_s]``, starting at ``offset_s``."""
    n = int(np.floor((duration_s - offset_s) * rate_hz + 1e-9)) + 1 if duration_s >= offset_s else 0
    out = []
    for i in range(n):
        t = offset_s + i / rate_hz
        out.append((t, rig.stamp0_ns + round(t * 1e9)))
    return out


def _progress(items: Sequence[K], desc: str, enabled: bool) -> Iterable[K]:
    if not enabled:
        return items
    from tqdm import tqdm

    bar: Iterable[K] = tqdm(items, desc=desc, unit="msg", leave=False)
    return bar


class _Cache:
    """Memoise noiseless renders by a key (still pose index); ``None`` keys are not stored."""

    def __init__(self) -> None:
        self.store: dict[Any, Any] = {}

    def get(self, key: Any, make: Callable[[], Any]) -> Any:
        if key is None:
            return make()
        if key not in self.store:
            self.store[key] = make()
        return self.store[key]


@dataclass
class _Sensors:
    """Renderers of one static scene for the rig."""

    rig: SimRig
    scene: Scene
    laser: LaserRenderer
    thermal: CameraRenderer
    noir: CameraRenderer | None
    noir_ambient_dn: float

    @classmethod
    def build(
        cls, rig: SimRig, scene: Scene, with_noir: bool, noir_ambient_dn: float | None = None
    ) -> _Sensors:
        mats = scene.materials
        laser = LaserRenderer(rig.laser, rig.T_world_laser, scene.static, mats.table("reflectivity"))
        thermal = CameraRenderer(
            rig.thermal,
            rig.T_world_camera,
            scene.static,
            mats.table("temperature_c"),
            rig.thermal_spec.supersample,
        )
        amb = rig.noir_spec.ambient_dn if noir_ambient_dn is None else noir_ambient_dn
        noir = (
            CameraRenderer(
                rig.noir,
                rig.T_world_noir,
                scene.static,
                mats.table("albedo") * amb,
                rig.noir_spec.supersample,
            )
            if with_noir
            else None
        )
        return cls(rig, scene, laser, thermal, noir, amb)

    def noir_image(
        self,
        dynamic: Sequence[Primitive],
        geom: BeamCast | None,
        rng: np.random.Generator,
        stamp_ns: int,
        ambient: Array | None = None,
    ) -> Image:
        assert self.noir is not None
        rig = self.rig
        amb = self.noir.render(dynamic) if ambient is None else ambient
        if geom is None:
            spots, wts = np.zeros((0, 3)), np.zeros(0)
        else:
            p_laser, ok = laser_spots_laser(geom, rig.laser)
            vis = np.zeros(ok.size, dtype=bool)
            idx = np.nonzero(ok)[0]
            # only the spots that can be in the NoIR image are tested for visibility
            p_noir = rig.T_noir_laser.apply(p_laser[idx])
            cand = idx[p_noir[:, 2] > 0.05]
            if cand.size:
                vis[cand] = self.noir.visible(rig.T_world_laser.apply(p_laser[cand]), dynamic)
            spots, wts = stripe_spots(
                geom, rig.laser, rig.T_noir_laser, vis, self.scene.materials.table("reflectivity")
            )
        return noir_frame(amb, rig.noir, rig.noir_spec, rng, stamp_ns, spots, wts)


# ---- extrinsics ------------------------------------------------------------------------------------


def plane_cut(tri_laser: Array) -> Array | None:
    """The segment (2, 3) where a convex plate (n, 3) (a triangle or any convex polygon), laser frame,
    crosses the scan plane ``z = 0``; ``None`` if it does not."""
    pts = []
    n = tri_laser.shape[0]
    for a, b in ((i, (i + 1) % n) for i in range(n)):
        za, zb = tri_laser[a, 2], tri_laser[b, 2]
        if (za < 0) != (zb < 0):
            s = za / (za - zb)
            pts.append(tri_laser[a] + s * (tri_laser[b] - tri_laser[a]))
    if len(pts) != 2:
        return None
    return np.array(pts)


def _in_image(cam: CameraModel, p_optical: Array, margin: float) -> bool:
    if np.any(p_optical[:, 2] < 0.2):
        return False
    uv = project_cv(cam, p_optical)
    return bool(
        np.all(uv[:, 0] >= -0.5 + margin)
        and np.all(uv[:, 0] <= cam.width - 0.5 - margin)
        and np.all(uv[:, 1] >= -0.5 + margin)
        and np.all(uv[:, 1] <= cam.height - 0.5 - margin)
    )


def check_target_pose(
    rig: SimRig,
    target: Target,
    T_laser_target: RigidTransform,
    scene: Scene | None = None,
    with_noir: bool = True,
    margin_px: float = 6.0,
) -> list[str]:
    """Reasons why a target pose does not show what an extrinsics recording needs (empty list: fine):
    every vertex inside the thermal (and NoIR) image, the scan plane crossing every plate over at least
    30 % of its extent and away from its vertices, the target inside the room and seen by camera and laser."""
    reasons = []
    tri_l = [T_laser_target.apply(p) for p in target.plates]
    v_l = np.concatenate(tri_l)
    if not _in_image(rig.thermal, rig.T_camera_laser.apply(v_l), margin_px):
        reasons.append("a vertex is outside the thermal image")
    if with_noir and not _in_image(rig.noir, rig.T_noir_laser.apply(v_l), margin_px):
        reasons.append("a vertex is outside the NoIR image")
    cuts = []
    for k, tri in enumerate(tri_l):
        cut = plane_cut(tri)
        if cut is None:
            reasons.append(f"the scan plane misses plate {k}")
            continue
        m = tri.shape[0]
        extent = max(np.linalg.norm(tri[i] - tri[j]) for i in range(m) for j in range(m))
        area2 = sum(np.linalg.norm(np.cross(tri[i] - tri[0], tri[i + 1] - tri[0])) for i in range(1, m - 1))
        h = area2 / extent  # the plate's height over its longest extent
        if np.linalg.norm(cut[1] - cut[0]) < 0.3 * h:
            reasons.append(f"the scan crosses plate {k} too near a vertex")
        if np.min(np.linalg.norm(cut[:, None, :] - tri[None], axis=2)) < 0.03:
            reasons.append(f"the scan crosses plate {k} within 3 cm of a vertex")
        cuts.append(cut)
    if cuts and not _in_image(rig.thermal, rig.T_camera_laser.apply(np.concatenate(cuts)), margin_px):
        reasons.append("the scan line on the target is outside the thermal image")
    if scene is not None:
        v_w = rig.T_world_laser.apply(v_l)
        if np.any(v_w < scene.room_lo + 0.05) or np.any(v_w > scene.room_hi - 0.05):
            reasons.append("the target leaves the room")
        else:
            o = np.broadcast_to(rig.T_world_camera.t, v_w.shape)
            d = v_w - o
            dist = np.linalg.norm(d, axis=1)
            hits = cast(np.ascontiguousarray(o), d / dist[:, None], scene.static[1:])
            if np.any(hits.t < dist):
                reasons.append("furniture hides the target from the camera")
            for cut in cuts:
                pw = rig.T_world_laser.apply(cut)
                o = np.broadcast_to(rig.T_world_laser.t, pw.shape)
                d = pw - o
                dist = np.linalg.norm(d, axis=1)
                if np.any(cast(np.ascontiguousarray(o), d / dist[:, None], scene.static[1:]).t < dist):
                    reasons.append("furniture hides the target from the laser")
    return reasons


def target_pose(
    target: Target, distance: float, bearing: float, yaw: float, pitch: float, roll: float, height_frac: float
) -> RigidTransform:
    """``T_laser_target`` of a target facing the laser (its +x towards the laser) at ``bearing``, turned by
    ``yaw`` about its vertical axis and tilted by ``pitch`` (about its y) and ``roll`` (about its x); the
    anchor point (vertex centroid in x, y; ``height_frac`` of the z extent) lies in the scan plane at
    ``distance`` (radians, metres)."""
    v = target.vertices()
    anchor = np.array([v[:, 0].mean(), v[:, 1].mean(), v[:, 2].min() + height_frac * np.ptp(v[:, 2])])
    R = proper_rotation(rot("z", bearing + np.pi + yaw) @ rot("y", pitch) @ rot("x", roll))
    p = distance * np.array([np.cos(bearing), np.sin(bearing), 0.0])
    return make_transform(R, p - R @ anchor)


def sample_target_poses(
    rig: SimRig,
    target: Target,
    n_poses: int,
    rng: np.random.Generator,
    *,
    scene: Scene | None = None,
    distance_range: tuple[float, float] = (1.2, 3.0),
    bearing_range_deg: float = 22.0,
    yaw_range_deg: float = 30.0,
    tilt_range_deg: float = 15.0,
    degenerate: bool = False,
    with_noir: bool = True,
    max_tries: int = 400,
) -> list[RigidTransform]:
    """Still poses of the target, varied in distance (stratified over ``distance_range``), bearing,
    yaw (±``yaw_range_deg``) and tilts (pitch, roll ±``tilt_range_deg``); each passes
    :func:`check_target_pose`. ``degenerate=True``: every pose has the same orientation (upright, facing the
    laser's x axis), only the position varies — a set that cannot fix all six degrees of freedom."""
    d_lo, d_hi = distance_range
    strata = (np.arange(n_poses) + rng.uniform(0.1, 0.9, n_poses)) / max(n_poses, 1)
    distances = d_lo + (d_hi - d_lo) * rng.permutation(strata)
    poses: list[RigidTransform] = []
    for k in range(n_poses):
        for _ in range(max_tries):
            d = float(distances[k])
            b = np.deg2rad(rng.uniform(-bearing_range_deg, bearing_range_deg))
            if degenerate:
                yaw, pitch, roll, hf = -b, 0.0, 0.0, 0.35
            else:
                yaw = np.deg2rad(rng.uniform(-yaw_range_deg, yaw_range_deg))
                pitch = np.deg2rad(rng.uniform(-tilt_range_deg, tilt_range_deg))
                roll = np.deg2rad(rng.uniform(-tilt_range_deg, tilt_range_deg))
                hf = rng.uniform(0.3, 0.7)
            T = target_pose(target, d, b, yaw, pitch, roll, hf)
            if not check_target_pose(rig, target, T, scene, with_noir):
                poses.append(T)
                break
            # the distance may be too near for a large target: let it drift outwards
            distances[k] = min(d_hi * 1.5, d * 1.01 + 0.005)
        else:
            raise InputError(
                f"could not place the target in view for pose {k}; use a smaller target or a wider range "
                "of distances"
            )
    return poses


class PoseTimeline:
    """Still poses of ``still_s`` each, linked by ``move_s`` of motion (smooth-step translation, slerp)."""

    def __init__(self, poses: Sequence[RigidTransform], still_s: float, move_s: float) -> None:
        self.poses = list(poses)
        self.still_s = still_s
        self.move_s = move_s
        self.period = still_s + move_s
        self.duration = len(self.poses) * still_s + max(len(self.poses) - 1, 0) * move_s

    def window(self, k: int) -> tuple[float, float]:
        return k * self.period, k * self.period + self.still_s

    def at(self, t: float) -> tuple[RigidTransform, int | None]:
        """Pose at time ``t`` (s since start) and the still-pose index (``None`` while moving)."""
        k = int(np.clip(np.floor(t / self.period), 0, len(self.poses) - 1))
        tau = t - k * self.period
        if tau <= self.still_s or k == len(self.poses) - 1:
            return self.poses[k], k
        s = (tau - self.still_s) / self.move_s
        s = s * s * (3 - 2 * s)
        A, B = self.poses[k], self.poses[k + 1]
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([A.R, B.R])))
        R = proper_rotation(slerp([s]).as_matrix()[0])
        return make_transform(R, (1 - s) * A.t + s * B.t), None


def _scan_cuts(target: Target, T_laser_target: RigidTransform) -> list[list[list[float]] | None]:
    """Per plate, the noiseless segment (2 points, laser frame, metres) where the scan plane crosses it."""
    tri_l = [T_laser_target.apply(p) for p in target.plates]
    out: list[list[list[float]] | None] = []
    for tri in tri_l:
        cut = plane_cut(tri)
        out.append(None if cut is None else [[float(v) for v in p] for p in cut])
    return out


def simulate_extrinsics(
    rig: SimRig,
    target: Target | None = None,
    *,
    n_poses: int = 12,
    seed: int = 0,
    range_sigma: float | None = None,
    with_noir: bool = True,
    still_s: float = 1.5,
    move_s: float = 0.7,
    degenerate: bool = False,
    distance_range: tuple[float, float] = (1.2, 3.0),
    yaw_range_deg: float = 30.0,
    tilt_range_deg: float = 15.0,
    hinge_gap: float | None = None,
    poses: Sequence[RigidTransform] | None = None,
    room_temp_c: float = 20.0,
    radiator: bool = False,
    progress: bool = False,
) -> Session:
    """An extrinsics recording: the heated V target held still at ``n_poses`` poses for ``still_s`` each
    and carried between them for ``move_s`` while scans (50 Hz), thermal frames and NoIR frames stream on.

    Args:
        target: the target (default: :func:`default_target`, 45 °C plates); ``hinge_gap`` (metres) builds the
            default target with a slit along the hinge (a cold line in the image, beams through at the apex).
        range_sigma: overrides the rig's laser range noise (metres).
        degenerate: all poses at one orientation (see :func:`sample_target_poses`).
        poses: explicit ``T_laser_target`` still poses instead of sampled ones.
    Truth: ``poses`` (per still pose: ``T_laser_target``, ``T_camera_target``, ``T_noir_target``,
    ``scan_cuts_laser`` (per plate the two end points where the scan plane crosses it, laser frame),
    ``start_ns``, ``end_ns``) besides the rig truth.
    """
    if target is None:
        target = default_target(gap=hinge_gap or 0.0)
    elif hinge_gap:
        raise InputError("give either a target or hinge_gap (which builds the default target), not both")
    if range_sigma is not None:
        rig = rig.with_range_sigma(range_sigma)
    rng_scene = np.random.default_rng([seed, 1])
    rng = np.random.default_rng([seed, 2])
    mats = Materials()
    scene = build_room(mats, room_temp_c=room_temp_c, radiator=radiator)
    target_primitive(target, RigidTransform.identity(), mats)  # register the plate material
    if poses is None:
        poses = sample_target_poses(
            rig,
            target,
            n_poses,
            rng_scene,
            scene=scene,
            distance_range=distance_range,
            yaw_range_deg=yaw_range_deg,
            tilt_range_deg=tilt_range_deg,
            degenerate=degenerate,
            with_noir=with_noir,
        )
    timeline = PoseTimeline(poses, still_s, move_s)
    sensors = _Sensors.build(rig, scene, with_noir)

    def dynamic_at(t: float) -> tuple[list[Primitive], int | None]:
        T, key = timeline.at(t)
        return [target_primitive(target, rig.T_world_laser @ T, mats)], key

    session = Session("extrinsics", rig, target=target, seed=seed)
    _stream(session, sensors, timeline.duration, dynamic_at, rng, with_noir, progress)
    truth = rig_truth(rig)
    truth["kind"] = "extrinsics"
    truth["seed"] = seed
    truth["target"] = target.to_dict()
    truth["degenerate"] = bool(degenerate)
    truth["poses"] = []
    for k, T in enumerate(timeline.poses):
        t0, t1 = timeline.window(k)
        truth["poses"].append(
            {
                "index": k,
                "T_laser_target": _matrix_list(T),
                "T_camera_target": _matrix_list(rig.T_camera_laser @ T),
                "T_noir_target": _matrix_list(rig.T_noir_laser @ T),
                "scan_cuts_laser": _scan_cuts(target, T),
                "start_ns": rig.stamp0_ns + round(t0 * 1e9),
                "end_ns": rig.stamp0_ns + round(t1 * 1e9),
                "start_s": t0,
                "end_s": t1,
            }
        )
    session.truth = truth
    return session


def _render_fn(renderer: CameraRenderer, dyn: list[Primitive], n: int | None) -> Callable[[], Array]:
    def make() -> Array:
        return renderer.render(dyn, n)

    return make


def _stream(
    session: Session,
    sensors: _Sensors,
    duration: float,
    dynamic_at: Callable[[float], tuple[list[Primitive], Any]],
    rng: np.random.Generator,
    with_noir: bool,
    progress: bool,
    scan_hook: Callable[[float, int, BeamCast, list[Primitive]], None] | None = None,
) -> None:
    """Scans, thermal and NoIR frames over ``duration`` seconds; noiseless renders memoised per key."""
    rig = sensors.rig
    geo_cache, th_cache, nr_cache = _Cache(), _Cache(), _Cache()

    def geometry(dyn: list[Primitive], key: Any) -> BeamCast:
        result: BeamCast = geo_cache.get(key, lambda: sensors.laser.geometry(dyn))
        return result

    for t, stamp in _progress(_stamps(rig, duration, rig.laser.rate_hz, 0.0), "scans", progress):
        dyn, key = dynamic_at(t)
        geom = geometry(dyn, key)
        session.scans.append(sensors.laser.scan(geom, stamp, rng))
        if scan_hook is not None:
            scan_hook(t, stamp, geom, dyn)
    for t, stamp in _progress(_stamps(rig, duration, rig.thermal_spec.rate_hz, 0.013), "thermal", progress):
        dyn, key = dynamic_at(t)
        values = th_cache.get(key, _render_fn(sensors.thermal, dyn, None if key is not None else 4))
        session.thermal.append(thermal_frame(values, rig.thermal_spec, rng, stamp))
    if with_noir and sensors.noir is not None:
        for t, stamp in _progress(_stamps(rig, duration, rig.noir_spec.rate_hz, 0.007), "noir", progress):
            dyn, key = dynamic_at(t)
            amb = nr_cache.get(key, _render_fn(sensors.noir, dyn, None if key is not None else 2))
            session.noir.append(sensors.noir_image(dyn, geometry(dyn, key), rng, stamp, amb))


# ---- intrinsics ------------------------------------------------------------------------------------


def _board_view_check(cam: CameraModel, spec: BoardSpec, T_optical_board: RigidTransform) -> tuple[bool, int]:
    """(fully visible, number of circles whose whole outline is inside the image) for a board pose."""
    centers = spec.object_points()
    phi = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ring = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], 1) * spec.radius
    pts = (centers[:, None, :] + ring[None]).reshape(-1, 3)
    p_optical = T_optical_board.apply(pts)
    if np.any(p_optical[:, 2] < 0.1):
        return False, 0
    uv = project_cv(cam, p_optical).reshape(centers.shape[0], -1, 2)
    m = 1.0
    inside = (
        (uv[..., 0] >= -0.5 + m)
        & (uv[..., 0] <= cam.width - 0.5 - m)
        & (uv[..., 1] >= -0.5 + m)
        & (uv[..., 1] <= cam.height - 0.5 - m)
    ).all(axis=1)
    return bool(inside.all()), int(inside.sum())


def sample_board_poses(
    cam: CameraModel,
    spec: BoardSpec,
    n_views: int,
    rng: np.random.Generator,
    *,
    distance_range: tuple[float, float],
    partial_fraction: float = 0.2,
    max_tilt_deg: float = 40.0,
) -> list[tuple[RigidTransform, bool, int]]:
    """Board poses ``T_camera_board`` spread over the image (position, size, tilt). About
    ``partial_fraction`` of them have the board partly out of view (10–70 % of the circles outside)."""
    out: list[tuple[RigidTransform, bool, int]] = []
    n_partial = round(partial_fraction * n_views)
    kinds = rng.permutation([True] * n_partial + [False] * (n_views - n_partial))
    n_all = spec.rows * spec.cols
    for partial in kinds:
        for _ in range(2000):
            d = rng.uniform(*distance_range)
            if partial:
                side = rng.integers(4)
                u = [rng.uniform(-0.05, 0.05), rng.uniform(0.95, 1.05)][side % 2] * cam.width
                v = rng.uniform(0.2, 0.8) * cam.height
                if side >= 2:
                    u = rng.uniform(0.2, 0.8) * cam.width
                    v = [rng.uniform(-0.05, 0.05), rng.uniform(0.95, 1.05)][side % 2] * cam.height
            else:
                u = rng.uniform(0.15, 0.85) * cam.width
                v = rng.uniform(0.15, 0.85) * cam.height
            tilt = np.deg2rad(max_tilt_deg)
            R = proper_rotation(
                rot("z", rng.uniform(-0.4, 0.4))
                @ rot("y", rng.uniform(-tilt, tilt))
                @ rot("x", rng.uniform(-tilt, tilt))
            )
            ray = np.append(undistort(cam, np.array([[u, v]]))[0], 1.0)
            ray /= np.linalg.norm(ray)
            T = make_transform(R, d * ray - R @ spec.center())
            full, n_in = _board_view_check(cam, spec, T)
            # the board must face the camera (its normal towards the camera, not seen edge-on)
            facing = abs(float(R[:, 2] @ ray)) > 0.35
            if not facing:
                continue
            if (not partial and full) or (partial and 0.3 * n_all <= n_in <= 0.9 * n_all):
                out.append((T, full, n_in))
                break
        else:
            raise InputError("could not place the calibration board in view; widen the distance range")
    return out


#: Truth key of a view's board pose per camera (docs/conventions.md: the thermal camera's frame: ``camera``).
BOARD_POSE_KEYS = {"thermal": "T_camera_board", "noir": "T_noir_board"}


def truth_T_optical_board(view: dict[str, Any], camera: str) -> RigidTransform:
    """The board pose ``T_<camera>_board`` of one intrinsics truth view (``truth["views"][i]``) of a session
    simulated with ``camera`` (``"thermal"`` or ``"noir"``). Truth written before the rename holds the NoIR
    camera's pose under ``T_camera_board``: read with a DeprecationWarning."""
    key = BOARD_POSE_KEYS[camera]
    if key not in view and camera == "noir" and "T_camera_board" in view:
        warnings.warn(
            "this NoIR intrinsics truth holds the board pose under the old key T_camera_board; "
            "it is T_noir_board now (simulate the session again)",
            DeprecationWarning,
            stacklevel=2,
        )
        key = "T_camera_board"
    return RigidTransform.from_matrix(np.asarray(view[key], dtype=float))


def simulate_intrinsics(
    rig: SimRig,
    *,
    n_views: int = 40,
    seed: int = 0,
    camera: str = "thermal",
    frames_per_view: int = 3,
    board: BoardSpec | None = None,
    partial_fraction: float = 0.2,
    distance_range: tuple[float, float] | None = None,
    hot_circles: bool = True,
    view_s: float = 0.5,
    gap_s: float = 0.3,
    progress: bool = False,
) -> Session:
    """An intrinsics recording: the heated 9×6 circle-grid board (3.75 cm) shown at ``n_views`` poses (some
    partly out of view), ``frames_per_view`` frames each (identical geometry, fresh noise), ``view_s`` per
    view and ``gap_s`` between views (no frames while the board is moved).

    ``camera="thermal"``: mono16 thermal frames, hot circles (42 °C) on a cooler board (27 °C) in a 20 °C
    room (``hot_circles=False``: cold circles on a warm board). ``camera="noir"``: mono8 frames in a lit room,
    dark circles on a bright board. Truth: ``views[i]`` ``{T_camera_board (camera="thermal") or T_noir_board
    (camera="noir"), fully_visible, n_visible, start_ns, end_ns}`` and ``board`` (pattern size, spacing,
    object points order); :func:`truth_T_optical_board` reads the pose of either.
    """
    if camera not in ("thermal", "noir"):
        raise InputError(f"camera must be 'thermal' or 'noir', not {camera!r}")
    spec = board or BoardSpec()
    if not hot_circles:
        spec = BoardSpec(
            **{**spec.__dict__, "circle_temp_c": spec.board_temp_c, "board_temp_c": spec.circle_temp_c}
        )
    cam = rig.thermal if camera == "thermal" else rig.noir
    T_world_optical = rig.T_world_camera if camera == "thermal" else rig.T_world_noir
    if distance_range is None:
        distance_range = (0.45, 1.1) if camera == "thermal" else (0.5, 1.3)
    rng_scene = np.random.default_rng([seed, 1])
    rng = np.random.default_rng([seed, 2])
    views = sample_board_poses(
        cam, spec, n_views, rng_scene, distance_range=distance_range, partial_fraction=partial_fraction
    )
    mats = Materials()
    scene = build_room(mats)
    board_primitive(spec, RigidTransform.identity(), mats)  # register the materials
    if camera == "thermal":
        ren = CameraRenderer(
            cam, T_world_optical, scene.static, mats.table("temperature_c"), rig.thermal_spec.supersample
        )
        rate = rig.thermal_spec.rate_hz
    else:
        ambient = 230.0  # a lit room for the NoIR board images
        ren = CameraRenderer(
            cam, T_world_optical, scene.static, mats.table("albedo") * ambient, rig.noir_spec.supersample
        )
        rate = rig.noir_spec.rate_hz
    session = Session("intrinsics", rig, board=spec, seed=seed)
    truth = rig_truth(rig)
    truth.update({"kind": "intrinsics", "seed": seed, "camera": camera})
    truth["board"] = {
        "pattern": "circles",
        "cols": spec.cols,
        "rows": spec.rows,
        "spacing": spec.spacing,
        "radius": spec.radius,
        "hot_circles": bool(hot_circles),
        "object_points_order": "row by row, x fastest: (i * spacing, j * spacing, 0), i < cols, j < rows",
    }
    truth["views"] = []
    t = 0.0
    step = 1.0 / rate
    for k, (T_optical_board, full, n_in) in enumerate(_progress(views, "views", progress)):
        dyn: list[Primitive] = [board_primitive(spec, T_world_optical @ T_optical_board, mats)]
        values = ren.render(dyn, 6 if camera == "thermal" else 4)
        t0 = t
        for _ in range(frames_per_view):
            stamp = rig.stamp0_ns + round(t * 1e9)
            if camera == "thermal":
                session.thermal.append(thermal_frame(values, rig.thermal_spec, rng, stamp))
            else:
                session.noir.append(
                    noir_frame(values, cam, rig.noir_spec, rng, stamp, np.zeros((0, 3)), np.zeros(0))
                )
            t += step
        truth["views"].append(
            {
                "index": k,
                BOARD_POSE_KEYS[camera]: _matrix_list(T_optical_board),
                "fully_visible": bool(full),
                "n_visible": int(n_in),
                "start_ns": rig.stamp0_ns + round(t0 * 1e9),
                "end_ns": rig.stamp0_ns + round((t - step) * 1e9),
            }
        )
        t += max(view_s - frames_per_view * step, 0.0) + gap_s
    session.truth = truth
    return session


# ---- fusion ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PersonPath:
    """A person walking through waypoints ``(range_m, bearing_deg)`` in the laser frame (the range is that of
    the nearest point of the torso when facing the laser), at ``speed`` m/s, pausing ``pause_s`` at each
    waypoint; always facing the rig."""

    waypoints: tuple[tuple[float, float], ...]
    speed: float = 1.2
    pause_s: float = 0.4
    spec: PersonSpec = field(default_factory=PersonSpec)

    def _centers(self) -> Array:
        pts = []
        for r, b_deg in self.waypoints:
            b = np.deg2rad(b_deg)
            pts.append((r + self.spec.torso_b) * np.array([np.cos(b), np.sin(b)]))
        return np.array(pts)

    def duration(self) -> float:
        c = self._centers()
        legs = np.linalg.norm(np.diff(c, axis=0), axis=1)
        return float(legs.sum() / self.speed + self.pause_s * len(c))

    def center_at(self, t: float) -> Array:
        """Torso centre (x, y) in the laser frame at time ``t`` (s); the path holds its end afterwards."""
        c = self._centers()
        tau = t
        for k in range(len(c)):
            if tau <= self.pause_s:
                return np.asarray(c[k], dtype=np.float64)
            tau -= self.pause_s
            if k == len(c) - 1:
                break
            leg = float(np.linalg.norm(c[k + 1] - c[k]))
            if tau <= leg / self.speed:
                s = tau * self.speed / max(leg, 1e-12)
                return np.asarray(c[k] + s * (c[k + 1] - c[k]), dtype=np.float64)
            tau -= leg / self.speed
        return np.asarray(c[-1], dtype=np.float64)


FUSION_SCENARIOS: dict[str, tuple[tuple[tuple[float, float], ...], ...]] = {
    "persons": (
        ((0.5, 0.0), (1.2, 18.0), (2.5, -15.0), (4.0, 20.0), (6.0, -10.0), (8.0, -14.0), (10.0, -4.0)),
    ),
    "radiator_only": (),
    "multi": (
        ((1.0, -20.0), (2.2, -12.0)),
        ((3.0, 15.0), (3.1, 16.0)),
        ((7.0, 2.0), (5.0, -2.0)),
    ),
}


def _person_prims(rig: SimRig, path: PersonPath, t: float, mats: Materials) -> list[Primitive]:
    c_l = path.center_at(t)
    c_w = rig.T_world_laser.apply(np.array([c_l[0], c_l[1], 0.0]))
    heading = float(np.arctan2(-c_l[1], -c_l[0])) + float(
        np.arctan2(rig.T_world_laser.R[1, 0], rig.T_world_laser.R[0, 0])
    )
    prims: list[Primitive] = list(person_primitives(float(c_w[0]), float(c_w[1]), heading, mats, path.spec))
    return prims


def person_truth(rig: SimRig, prims: Sequence[Primitive]) -> tuple[float, float]:
    """Noiseless range (m) and bearing (rad) from the laser origin to the nearest point of one person's body
    in the scan plane (the laser is level: the plane is horizontal at the laser's height)."""
    from lasertherm.sim.raycast import EllipticCylinder

    o = rig.T_world_laser.t
    best, best_pt = np.inf, None
    for p in prims:
        if isinstance(p, EllipticCylinder) and p.z0 <= o[2] <= p.z1:
            pts = p.outline(8192)
            dist = np.hypot(pts[:, 0] - o[0], pts[:, 1] - o[1])
            i = int(np.argmin(dist))
            if dist[i] < best:
                best, best_pt = float(dist[i]), pts[i]
    if best_pt is None:
        return float("inf"), float("nan")
    p_laser = rig.T_world_laser.inverse().apply(np.array([best_pt[0], best_pt[1], o[2]]))
    return best, float(np.arctan2(p_laser[1], p_laser[0]))


def simulate_fusion(
    rig: SimRig,
    *,
    scenario: str = "persons",
    seed: int = 0,
    paths: Sequence[PersonPath] | None = None,
    duration_s: float | None = None,
    radiator: bool = True,
    with_noir: bool = False,
    range_sigma: float | None = None,
    progress: bool = False,
) -> Session:
    """A fusion recording: persons walking in front of the rig (``scenario="persons"``: one person from 0.5
    to 10 m at bearings −15…+20°; ``"multi"``: three persons at once; ``"radiator_only"``: the empty room with
    the 55 °C radiator, which is in view in every scenario unless ``radiator=False``).

    The waypoints of the scenario are jittered by the seed (±2° bearing; ±3 % range except the first and
    the last). Truth rows per scan:
    ``n_persons`` whose nearest body point is inside the thermal image and seen by the laser,
    ``nearest_range_m`` (noiseless, laser origin to the nearest body point in the scan plane; NaN if none),
    ``nearest_bearing_deg``, ``n_persons_total``.
    """
    if range_sigma is not None:
        rig = rig.with_range_sigma(range_sigma)
    if paths is None:
        if scenario not in FUSION_SCENARIOS:
            raise InputError(
                f"unknown fusion scenario {scenario!r}; use one of {', '.join(FUSION_SCENARIOS)}"
            )
        rng_scene = np.random.default_rng([seed, 1])
        paths = []
        for wps in FUSION_SCENARIOS[scenario]:
            jittered = tuple(
                (
                    r * float(rng_scene.uniform(0.97, 1.03)) if 0 < k < len(wps) - 1 else r,
                    b + float(rng_scene.uniform(-2.0, 2.0)),
                )
                for k, (r, b) in enumerate(wps)
            )
            paths.append(PersonPath(jittered))
    rng = np.random.default_rng([seed, 2])
    mats = Materials()
    scene = build_room(mats, radiator=radiator)
    person_primitives(0.0, 0.0, 0.0, mats)  # register the materials
    for p in paths:
        person_primitives(0.0, 0.0, 0.0, mats, p.spec)
    duration = duration_s if duration_s is not None else max([p.duration() for p in paths] + [4.0])
    sensors = _Sensors.build(rig, scene, with_noir)
    static_key = "static" if not paths else None

    def dynamic_at(t: float) -> tuple[list[Primitive], Any]:
        prims: list[Primitive] = []
        for p in paths:
            prims += _person_prims(rig, p, t, mats)
        return prims, static_key

    session = Session("fusion", rig, seed=seed)
    cam = rig.thermal

    def hook(t: float, stamp: int, geom: BeamCast, dyn: list[Primitive]) -> None:
        ranges, bearings = [], []
        for p in paths:
            prims = _person_prims(rig, p, t, mats)
            r, b = person_truth(rig, prims)
            if not np.isfinite(r):
                continue
            p_laser = np.array([[r * np.cos(b), r * np.sin(b), 0.0]])
            p_camera = rig.T_camera_laser.apply(p_laser)
            uv = project_cv(cam, p_camera)[0]
            in_img = (
                p_camera[0, 2] > 0.05
                and -0.5 <= uv[0] <= cam.width - 0.5
                and -0.5 <= uv[1] <= cam.height - 0.5
            )
            i = int(np.round((b - rig.laser.angle_min) / rig.laser.angle_increment)) % rig.laser.n_beams
            seen = bool(geom.center_range[i] >= r - 0.05)
            if in_img and seen:
                ranges.append(r)
                bearings.append(b)
        k = int(np.argmin(ranges)) if ranges else -1
        session.truth_rows.append(
            {
                "stamp": stamp * 1e-9,
                "stamp_ns": stamp,
                "n_persons": len(ranges),
                "nearest_range_m": float(ranges[k]) if ranges else float("nan"),
                "nearest_bearing_deg": float(np.rad2deg(bearings[k])) if ranges else float("nan"),
                "n_persons_total": len(paths),
            }
        )

    _stream(session, sensors, duration, dynamic_at, rng, with_noir, progress, scan_hook=hook)
    truth = rig_truth(rig)
    truth.update({"kind": "fusion", "seed": seed, "scenario": scenario if paths is not None else "custom"})
    truth["radiator"] = bool(radiator)
    truth["persons"] = [
        {
            "waypoints_range_m_bearing_deg": [[float(r), float(b)] for r, b in p.waypoints],
            "speed": p.speed,
            "clothing_c": p.spec.clothing_c,
            "skin_c": p.spec.skin_c,
        }
        for p in paths
    ]
    truth["truth_csv_columns"] = [
        "stamp",
        "stamp_ns",
        "n_persons",
        "nearest_range_m",
        "nearest_bearing_deg",
        "n_persons_total",
    ]
    session.truth = truth
    return session
