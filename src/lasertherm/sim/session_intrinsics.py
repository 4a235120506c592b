"""The simulated intrinsics session (:func:`simulate_intrinsics`): the heated circle-grid board at many poses
(:func:`sample_board_poses`, some partly out of view) in front of the thermal or the NoIR camera, with the
board pose of every view in the truth (:data:`BOARD_POSE_KEYS`, read by :func:`truth_T_optical_board`).
Deterministic for its ``seed`` (scene from ``default_rng([seed, 1])``, noise from ``default_rng([seed, 2])``).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from lasertherm.errors import InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sim.frames import noir_frame, thermal_frame
from lasertherm.sim.raycast import Primitive
from lasertherm.sim.render import CameraRenderer, project_cv, undistort
from lasertherm.sim.rig import SimRig, make_transform, proper_rotation, rot
from lasertherm.sim.scene import (
    BoardSpec,
    Materials,
    board_primitive,
    build_room,
)
from lasertherm.sim.session_common import (
    Session,
    _matrix_list,
    _progress,
    rig_truth,
)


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
