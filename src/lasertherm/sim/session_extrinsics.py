"""The simulated extrinsics session (:func:`simulate_extrinsics`): the V target (two triangles at 150 deg) at
still poses that the laser plane cuts and both cameras see (:func:`sample_target_poses`,
:func:`check_target_pose`), carried between them (:class:`PoseTimeline`), with the truth of every pose.
Deterministic for its ``seed`` (scene from ``default_rng([seed, 1])``, noise from ``default_rng([seed, 2])``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from lasertherm.calibration.target import Target, default_target
from lasertherm.errors import InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sim.raycast import Primitive, cast
from lasertherm.sim.render import project_cv
from lasertherm.sim.rig import SimRig, make_transform, proper_rotation, rot
from lasertherm.sim.scene import (
    Materials,
    Scene,
    build_room,
    target_primitive,
)
from lasertherm.sim.session_common import (
    Array,
    Session,
    _matrix_list,
    _Sensors,
    _stream,
    rig_truth,
)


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
