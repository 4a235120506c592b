"""Joint laser–thermal extrinsic solve (simulated poses from tests/calibration/synth_v.py: ray-cast scans
with noise, rendered thermal images with blur and NETD; short simulator recordings (lasertherm.sim) for the
target with a hinge slit; the full simulator benchmark is in benchmarks/extrinsics.py)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from synth_v import make_scan, make_thermal, pose_laser_target, small_camera, standard_poses, true_extrinsic

from lasertherm.calibration.extrinsics import (
    ExtrinsicsConfig,
    PoseData,
    cramer_rao_bound,
    extract_pose,
    solve_extrinsics,
)
from lasertherm.calibration.laser_features import LaserFeatureConfig
from lasertherm.calibration.still_poses import StillPose
from lasertherm.calibration.target import Target, default_target, turned_right_triangles
from lasertherm.calibration.thermal_target import outline_model
from lasertherm.errors import CalibrationError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

#: the synthetic scans have point beams (no footprint): their plate edges lie half a beam out
CFG = ExtrinsicsConfig(laser=LaserFeatureConfig(beam_footprint=0.0))


def _poses_data(
    target: Target, poses: list[RigidTransform], seed: int, sigma: float = 0.001
) -> list[PoseData]:
    cam = small_camera()
    T_cl = true_extrinsic()
    rng = np.random.default_rng(seed)
    outline = outline_model(target)
    cfg = CFG
    out = []
    for i, T in enumerate(poses):
        scan = make_scan(target, T, sigma=sigma, rng=rng)
        frame = make_thermal(target, T_cl @ T, cam, blur=1.0, netd=0.03, rng=rng, ss=2)
        got = extract_pose(
            StillPose(i, 0, 0, scan, frame.temperature_c.astype(np.float64), 1, 1), cam, target, outline, cfg
        )
        assert not isinstance(got, str), got
        out.append(got)
    return out


@pytest.mark.parametrize(
    ("angle", "height", "width", "gap"),
    [(150.0, 0.8, 0.5, 0.0), (130.0, 0.7, 0.4, 0.0), (150.0, 0.8, 0.5, 0.012)],
)
def test_recovers_extrinsic_for_changed_targets(
    angle: float, height: float, width: float, gap: float
) -> None:
    target = default_target(angle, height, width, gap)
    poses = [
        pose_laser_target(y, t, r, d, lat, h * height)
        for y, t, r, d, lat, h in [
            (-20, -15, 5, 1.7, -0.3, 0.35),
            (15, 0, -8, 2.2, 0.2, 0.55),
            (5, 15, 3, 1.9, 0.0, 0.45),
            (-8, 12, -5, 2.6, 0.35, 0.4),
            (22, -12, 8, 2.0, -0.1, 0.6),
        ]
    ]
    data = _poses_data(target, poses, seed=1)
    res = solve_extrinsics(data, small_camera(), target, CFG)
    T = true_extrinsic()
    rot = np.rad2deg(res.T_camera_laser.rotation_angle_to(T))
    trans = res.T_camera_laser.translation_distance_to(T)
    # a coarse 192x144 camera and 5 poses: errors of a few tenths of a degree, consistent with sigma
    assert rot < 0.35
    assert trans < 0.008
    assert rot < 3 * np.linalg.norm(res.sigma[:3]) + 0.02
    assert trans * 1000 < 3 * np.linalg.norm(res.sigma[3:]) + 0.5
    assert len(res.poses_used) == 5
    assert res.residuals["laser_plane_rms_mm"] < 2.0


def test_outlier_pose_rejected_and_crb_close_to_covariance() -> None:
    target = default_target()
    poses = standard_poses(6, seed=3)
    data = _poses_data(target, poses, seed=2)
    # corrupt one pose: its scan belongs to another pose (laser and image disagree)
    bad = PoseData("pose 5", data[5].stamp_ns, data[0].v, data[5].thermal, data[5].candidates)
    res = solve_extrinsics([*data[:5], bad], small_camera(), target, CFG)
    assert "pose 5" in [p for p, _ in res.poses_rejected]
    T = true_extrinsic()
    assert np.rad2deg(res.T_camera_laser.rotation_angle_to(T)) < 0.2
    # deterministic: the same input gives the same calibration, bit for bit
    again = solve_extrinsics([*data[:5], bad], small_camera(), target, CFG)
    assert np.array_equal(again.T_camera_laser.matrix, res.T_camera_laser.matrix)
    truth = [T @ poses[int(lbl.split()[1])] for lbl in res.poses_used]
    crb = cramer_rao_bound(res, small_camera(), target, T, truth, CFG)
    s_crb = np.sqrt(np.diag(crb))
    s_res = np.sqrt(np.diag(res.covariance))
    assert np.all(np.isfinite(s_crb))
    assert np.all(s_crb < 2.0 * s_res) and np.all(s_crb > 0.3 * s_res)


def test_degenerate_poses_refused_with_missing_motion() -> None:
    """All poses at one orientation and height, only moved sideways: refused, naming a motion to add."""
    target = default_target()
    poses = [pose_laser_target(0.0, 0.0, 0.0, 2.0, lat, 0.4) for lat in (-0.3, 0.0, 0.3)]
    data = _poses_data(target, poses, seed=4, sigma=0.004)
    with pytest.raises(CalibrationError, match=r"tilt|turn|roll|vary|move") as info:
        solve_extrinsics(data, small_camera(), target, CFG)
    assert "\n" not in str(info.value)


def test_too_few_poses() -> None:
    target = default_target()
    data = _poses_data(target, standard_poses(2, seed=0), seed=0)
    with pytest.raises(CalibrationError, match="at least"):
        solve_extrinsics(data, small_camera(), target, CFG)


@pytest.mark.parametrize("seed", [21])
def test_hinge_slit_both_methods(seed: int) -> None:
    """The simulator's V target with a 2 cm slit along the hinge (beams through the gap at the apex, a cold
    line in the thermal and NoIR images): every still pose is used by both methods, within the issues'
    accuracy bounds (target method 0.15° / 5 mm, NoIR method 0.5° / 20 mm)."""
    from lasertherm.calibration.extrinsics import calibrate_extrinsics_from_target
    from lasertherm.calibration.noir import calibrate_noir
    from lasertherm.sim import default_rig, simulate_extrinsics

    s = simulate_extrinsics(
        default_rig(), n_poses=5, seed=seed, still_s=0.7, move_s=0.3, with_noir=True, hinge_gap=0.02
    )
    rig = s.rig
    res = calibrate_extrinsics_from_target(s.scans, s.thermal, rig.thermal, s.target)
    assert len(res.poses_used) == 5, res.poses_rejected
    assert np.rad2deg(res.T_camera_laser.rotation_angle_to(rig.T_camera_laser)) <= 0.15
    assert res.T_camera_laser.translation_distance_to(rig.T_camera_laser) <= 0.005
    # the slit is wider than the fixed 12-beam join limit at some pose: the wings were joined across it
    gaps = [int(p.v.wings[1].beam_indices[0] - p.v.wings[0].beam_indices[-1]) for p in res.pose_data]
    assert max(gaps) > 12
    noir = calibrate_noir(s.scans, s.thermal, s.noir, rig.thermal, rig.noir, s.target)
    assert len(noir.poses_used) == 5, noir.poses_rejected
    assert np.rad2deg(noir.T_camera_laser.rotation_angle_to(rig.T_camera_laser)) <= 0.5
    assert noir.T_camera_laser.translation_distance_to(rig.T_camera_laser) <= 0.020


def _asymmetric_v() -> Target:
    """A V whose triangles differ: widths 0.5 / 0.4 m, outer vertices at 0.3 / 0.5 m height, 150°."""
    a = np.deg2rad(75.0)
    tris = []
    for sign, width, z in ((1.0, 0.5, 0.3), (-1.0, 0.4, 0.5)):
        d = np.array([np.cos(a), sign * np.sin(a), 0.0])
        b, t, o = np.zeros(3), np.array([0.0, 0.0, 0.8]), width * d + np.array([0.0, 0.0, z])
        tris.append([b, o, t] if sign > 0 else [b, t, o])
    return Target(np.array(tris), name="asymmetric V")


def test_recovers_extrinsic_for_asymmetric_v() -> None:
    """Triangles of different widths whose outer vertices are at different heights (any V works)."""
    target = _asymmetric_v()
    poses = [
        pose_laser_target(y, t, r, d, lat, h)
        for y, t, r, d, lat, h in [
            (-20, -15, 5, 1.7, -0.3, 0.3),
            (15, 0, -8, 2.2, 0.2, 0.45),
            (5, 15, 3, 1.9, 0.0, 0.35),
            (-8, 12, -5, 2.6, 0.35, 0.5),
            (22, -12, 8, 2.0, -0.1, 0.4),
        ]
    ]
    data = _poses_data(target, poses, seed=6)
    res = solve_extrinsics(data, small_camera(), target, CFG)
    T = true_extrinsic()
    assert len(res.poses_used) == 5
    assert np.rad2deg(res.T_camera_laser.rotation_angle_to(T)) < 0.35
    assert res.T_camera_laser.translation_distance_to(T) < 0.008


def test_targets_that_are_not_a_v_are_refused_with_the_reason() -> None:
    tri = default_target().triangles
    with pytest.raises(CalibrationError, match=r"has 3 plate\(s\).*exactly two") as info:
        outline_model(Target(np.concatenate([tri, tri[:1] + np.array([0.0, 0.0, 1.0])])))
    assert "\n" not in str(info.value)
    flat = tri.copy()
    flat[:, :, 0] = 0.0  # both plates in the plane x = 0
    with pytest.raises(CalibrationError, match="coplanar"):
        outline_model(Target(flat))
    # plates that stop short of each other at the hinge ends (not one quadrilateral) are a valid V
    short = tri.copy()
    short[1, :, 2] = np.where(short[1, :, 2] == 0.0, 0.1, np.where(short[1, :, 2] == 0.8, 0.7, 0.4))
    assert outline_model(Target(short)).n_corners >= 4


_FAMILY_POSES = [
    (-20, -15, 5, 1.7, -0.3, 0.3),
    (15, 0, -8, 2.2, 0.2, 0.5),
    (5, 15, 3, 1.9, 0.0, 0.4),
    (-8, 12, -5, 2.6, 0.35, 0.45),
    (22, -12, 8, 2.0, -0.1, 0.35),
]


@pytest.mark.parametrize(
    "target",
    [turned_right_triangles(), default_target(160.0, gap=0.015)],
    ids=["turned-joined", "diamond-slit-160"],
)
def test_recovers_extrinsic_for_the_family_of_v_targets(target: Target) -> None:
    """Right triangles turned against each other (a parallelogram whose diagonal is the hinge: the laser
    decides which diagonal) and a diamond at 160° with a slit (the turned plates with a gap per plate are in
    the vertex-order test below, asymmetric ones in benchmarks/extrinsics.py --family)."""
    poses = [pose_laser_target(y, t, r, d, lat, h) for y, t, r, d, lat, h in _FAMILY_POSES]
    data = _poses_data(target, poses, seed=8)
    # five poses of a coarse 192x144 camera: σ may exceed the refusal limit; the accuracy is checked here
    res = solve_extrinsics(data, small_camera(), target, CFG, check_degeneracy=False)
    T = true_extrinsic()
    rot = np.rad2deg(res.T_camera_laser.rotation_angle_to(T))
    trans = res.T_camera_laser.translation_distance_to(T)
    assert len(res.poses_used) == 5, res.poses_rejected
    assert rot < 0.35 and trans < 0.008
    assert rot < 3 * np.linalg.norm(res.sigma[:3]) + 0.02
    assert trans * 1000 < 3 * np.linalg.norm(res.sigma[3:]) + 0.5


def test_any_vertex_and_plate_order_gives_the_identical_calibration() -> None:
    """The same recording with the target file's plates and vertices listed in other orders (one plate's
    winding reversed: the case that gave 30° instead of 150° before) gives the identical T_camera_laser."""
    target = turned_right_triangles(150.0, gap=0.01)
    poses = [pose_laser_target(y, t, r, d, lat, h) for y, t, r, d, lat, h in _FAMILY_POSES[:4]]
    data = _poses_data(target, poses, seed=9)
    res = solve_extrinsics(data, small_camera(), target, CFG, check_degeneracy=False)
    rng = np.random.default_rng(3)
    for _ in range(1):
        plates = [p[rng.permutation(p.shape[0])] for p in target.plates[::-1]]
        other = Target(plates)
        data2 = _poses_data(other, poses, seed=9)
        res2 = solve_extrinsics(data2, small_camera(), other, CFG, check_degeneracy=False)
        assert np.allclose(res2.T_camera_laser.matrix, res.T_camera_laser.matrix, atol=1e-9, rtol=0)


def _extract(target: Target, cam: CameraModel, poses: list[RigidTransform], seed: int) -> list[PoseData]:
    """Features of poses rendered with the true camera and target, read with ``cam`` / ``target``."""
    true_cam = small_camera()
    rng = np.random.default_rng(seed)
    out = []
    for i, T in enumerate(poses):
        scan = make_scan(default_target(), T, sigma=0.001, rng=rng)
        frame = make_thermal(
            default_target(), true_extrinsic() @ T, true_cam, blur=1.0, netd=0.03, rng=rng, ss=2
        )
        got = extract_pose(
            StillPose(i, 0, 0, scan, frame.temperature_c.astype(np.float64), 1, 1),
            cam,
            target,
            outline_model(target),
            CFG,
        )
        if not isinstance(got, str):
            out.append(got)
    return out


@pytest.mark.parametrize(
    ("case", "match"),
    [("focal", r"camera file looks wrong.*focal length 0\.98"), ("size", r"target file's size.*1\.03")],
)
def test_wrong_camera_or_target_file_is_refused_naming_it(case: str, match: str) -> None:
    """Issue 17: a camera file with fx, fy 2 % too large, or a target file 3 % too large, gives no confident
    calibration: one line that names the suspect input and by how much (simulated data, synth_v)."""
    cam = small_camera()
    target = default_target()
    if case == "focal":
        K = cam.K.copy()
        K[0, 0] *= 1.02
        K[1, 1] *= 1.02
        cam = replace(cam, K=K, P=None)
    else:
        target = target.scaled(1.0 / 1.03)  # the file says 3 % less than the target is: the data fit 1.03x
    data = _extract(target, cam, standard_poses(6, seed=3), seed=5)
    with pytest.raises(CalibrationError, match=match) as info:
        solve_extrinsics(data, cam, target, CFG, check_degeneracy=False)
    assert "\n" not in str(info.value) and "beyond their noise" in str(info.value)


def test_scale_inside_the_joint_problem_is_the_rescaled_files() -> None:
    """The misfit diagnosis fits a target scale or an image scale as one more parameter of the joint problem
    (check._fit_scale): its residuals at scale ``s`` are those of the problem built from the rescaled target
    file (Target.scaled, plate edges times s) or the image edge points times s (a focal length s times too
    large), which is what the refusal message's score is computed on."""
    from lasertherm.calibration.extrinsics.model import _make_pose, _Problem

    target = default_target()
    cam = small_camera()
    data = _poses_data(target, standard_poses(6, seed=3)[:2], seed=5)
    work = [_make_pose(pd, pd.candidates[0], (0, 1), CFG) for pd in data]
    outline = outline_model(target)
    T_cl = true_extrinsic()
    T_ct = [pd.candidates[0].T_camera_target for pd in data]
    x = np.random.default_rng(1).normal(0.0, 1e-3, 6 + 6 * len(work))
    base = _Problem(work, target, outline, cam)
    assert np.array_equal(base.residuals(x, T_cl, T_ct, 1.0, 1.0), base.residuals(x, T_cl, T_ct))
    for s in (0.96, 1.03):
        big = _Problem(
            [replace(P, edges_target=P.edges_target * s) for P in work], target.scaled(s), outline, cam
        )
        got = base.residuals(x, T_cl, T_ct, s, 1.0)
        assert np.allclose(got, big.residuals(x, T_cl, T_ct), rtol=1e-12, atol=1e-9)
        assert not np.allclose(got, base.residuals(x, T_cl, T_ct), atol=1e-3)  # the scale does something
        img = _Problem([replace(P, edge_xy=[e * s for e in P.edge_xy]) for P in work], target, outline, cam)
        got = base.residuals(x, T_cl, T_ct, 1.0, s)
        assert np.allclose(got, img.residuals(x, T_cl, T_ct), rtol=1e-12, atol=1e-9)
        assert not np.allclose(got, base.residuals(x, T_cl, T_ct), atol=1e-3)
        J = base.jacobian(x, T_cl, T_ct, True, s, 1.0)  # entries up to ~1e4; differences' noise ~1e-7
        assert np.allclose(J, big.jacobian(x, T_cl, T_ct, True), rtol=1e-7, atol=1e-4)


def test_calibrate_target_is_a_deprecated_alias() -> None:
    """The old name ``calibrate_target`` still imports, warns, and is the renamed function (no data)."""
    from lasertherm.calibration import extrinsics

    with pytest.warns(DeprecationWarning, match="calibrate_extrinsics_from_target"):
        from lasertherm.calibration.extrinsics import calibrate_target
    assert calibrate_target is extrinsics.calibrate_extrinsics_from_target
    with pytest.raises(AttributeError, match="no attribute"):
        _ = extrinsics.calibrate_nothing  # type: ignore[attr-defined]
