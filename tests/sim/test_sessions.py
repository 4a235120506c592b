"""Simulated sessions: content in the fields of view, truth, determinism, proper rotations.

Data: simulated (lasertherm.sim), no real data.
"""

from __future__ import annotations

import numpy as np
import pytest

from lasertherm.calibration.target import default_target
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sim import Session, default_rig, simulate_extrinsics
from lasertherm.sim.render import project_cv
from lasertherm.sim.rig import R_CAMERA_LASER_NOMINAL
from lasertherm.sim.sessions import check_target_pose, plane_cut


@pytest.fixture(scope="module")
def ext() -> Session:
    return simulate_extrinsics(default_rig(), n_poses=3, seed=5, still_s=0.6, move_s=0.3)


def test_rig_rotations_are_proper_and_mounting_is_as_specified() -> None:
    rig = default_rig()
    assert np.isclose(np.linalg.det(R_CAMERA_LASER_NOMINAL), 1.0)
    for T in (rig.T_camera_laser, rig.T_noir_laser, rig.T_world_laser, rig.T_world_camera):
        assert np.isclose(np.linalg.det(T.R), 1.0)
    # laser x -> camera z (forward), laser z (up) -> camera -y; camera ~16 cm above the laser, NoIR above it
    R = rig.T_camera_laser.R
    assert R[2, 0] > 0.99 and R[1, 2] < -0.99 and R[0, 1] < -0.99
    c_cam = rig.T_camera_laser.inverse().t
    c_noir = rig.T_noir_laser.inverse().t
    assert 0.15 < c_cam[2] < 0.17 and 0.04 < c_noir[2] - c_cam[2] < 0.06
    # misaligned by 1-3 degrees from the nominal mounting
    ang = np.rad2deg(
        rig.T_camera_laser.rotation_angle_to(RigidTransform(R_CAMERA_LASER_NOMINAL, np.zeros(3)))
    )
    assert 1.0 < ang < 3.5
    # the cameras' fields of view are as specified (62° x ~49°)
    cam = rig.thermal
    xy = cam.undistort_pixels(np.array([[-0.5, cam.cy], [cam.width - 0.5, cam.cy]]))
    assert np.isclose(np.rad2deg(np.arctan(xy[1, 0]) - np.arctan(xy[0, 0])), 62.0, atol=0.2)
    assert (cam.width, cam.height) == (382, 288) and (rig.noir.width, rig.noir.height) == (640, 480)


def test_extrinsics_session_streams_and_poses_are_in_view(ext: Session) -> None:
    rig, target = ext.rig, ext.target
    assert target is not None
    poses = ext.truth["poses"]
    assert len(poses) == 3
    dur = 3 * 0.6 + 2 * 0.3
    assert abs(len(ext.scans) - dur * 50) <= 2
    assert abs(len(ext.thermal) - dur * 10) <= 2
    assert abs(len(ext.noir) - dur * 5) <= 2
    stamps = [s.stamp_ns for s in ext.scans]
    assert stamps == sorted(stamps)
    for p in poses:
        T = RigidTransform.from_matrix(p["T_laser_target"])
        assert np.isclose(np.linalg.det(T.R), 1.0)
        assert check_target_pose(rig, target, T) == []
        # every triangle is crossed by the scan plane, and the scan really sees the cut
        tri_l = T.apply(target.triangles.reshape(-1, 3)).reshape(-1, 3, 3)
        scan = next(s for s in ext.scans if p["start_ns"] < s.stamp_ns < p["end_ns"])
        for k, tri in enumerate(tri_l):
            cut = plane_cut(tri)
            assert cut is not None
            assert np.allclose(p["scan_cuts_laser"][k], cut)
            mid = cut.mean(axis=0)
            i = int(np.argmin(np.abs(np.angle(np.exp(1j * (scan.angles - np.arctan2(mid[1], mid[0])))))))
            assert abs(scan.ranges[i] - np.hypot(mid[0], mid[1])) < 0.05
        # the thermal frame shows the hot target at its vertices' cv2 projections (inside the image)
        frame = next(f for f in ext.thermal if p["start_ns"] < f.stamp_ns < p["end_ns"])
        Tc = RigidTransform.from_matrix(p["T_camera_target"])
        centroid = Tc.apply(target.triangles.mean(axis=1))
        uv = project_cv(rig.thermal, centroid)
        for u, v in uv:
            assert frame.temperature_c[round(v), round(u)] > 40.0
        assert np.linalg.norm(T.t) + 0.5 > 2.0 and np.linalg.norm(T.t) < 4.0


def test_extrinsics_is_deterministic_for_a_seed() -> None:
    a = simulate_extrinsics(default_rig(), n_poses=2, seed=11, with_noir=False, still_s=0.3, move_s=0.2)
    b = simulate_extrinsics(default_rig(), n_poses=2, seed=11, with_noir=False, still_s=0.3, move_s=0.2)
    c = simulate_extrinsics(default_rig(), n_poses=2, seed=12, with_noir=False, still_s=0.3, move_s=0.2)
    assert all(np.array_equal(x.ranges, y.ranges) for x, y in zip(a.scans, b.scans, strict=True))
    assert all(
        np.array_equal(x.temperature_c, y.temperature_c) for x, y in zip(a.thermal, b.thermal, strict=True)
    )
    assert a.truth == b.truth
    assert a.truth["poses"][0]["T_laser_target"] != c.truth["poses"][0]["T_laser_target"]


def test_degenerate_poses_share_one_orientation_and_hinge_gap_shows_cold_line() -> None:
    s = simulate_extrinsics(
        default_rig(), n_poses=3, seed=2, degenerate=True, with_noir=False, still_s=0.2, move_s=0.2
    )
    Rs = [np.array(p["T_laser_target"])[:3, :3] for p in s.truth["poses"]]
    assert all(np.allclose(R, Rs[0], atol=1e-9) for R in Rs)
    assert not np.allclose(s.truth["poses"][0]["T_laser_target"], s.truth["poses"][1]["T_laser_target"])
    g = simulate_extrinsics(
        default_rig(), n_poses=1, seed=2, hinge_gap=0.02, with_noir=False, still_s=0.3, move_s=0.2
    )
    assert g.target is not None and np.isclose(g.target.plate_gap(0), 0.02)
    # beams through the slit reach the wall behind the apex
    T = RigidTransform.from_matrix(g.truth["poses"][0]["T_laser_target"])
    h0, h1 = T.apply(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.8]]))
    apex = h0 + (h1 - h0) * (-h0[2] / (h1[2] - h0[2]))
    scan = g.scans[2]
    i = int(np.argmin(np.abs(scan.angles - np.arctan2(apex[1], apex[0]))))
    window = scan.ranges[i - 3 : i + 4]
    assert np.nanmax(window) > np.hypot(apex[0], apex[1]) + 0.5


@pytest.mark.parametrize(("angle", "height", "width"), [(120.0, 0.6, 0.4), (165.0, 0.9, 0.6)])
def test_other_target_geometries_are_placed_in_view(angle: float, height: float, width: float) -> None:
    rig = default_rig()
    target = default_target(hinge_angle_deg=angle, height=height, width=width)
    s = simulate_extrinsics(rig, target, n_poses=4, seed=1, with_noir=False, still_s=0.1, move_s=0.1)
    assert s.target is target
    for p in s.truth["poses"]:
        T = RigidTransform.from_matrix(p["T_laser_target"])
        assert check_target_pose(rig, target, T, with_noir=False) == []
