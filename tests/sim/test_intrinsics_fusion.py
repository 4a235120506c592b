"""Simulated intrinsics and fusion sessions: board in view, truth of person ranges, radiator in view.

Data: simulated (lasertherm.sim), no real data.
"""

from __future__ import annotations

import numpy as np
import pytest

from lasertherm.sensors import decode_thermal
from lasertherm.sim import Session, default_rig, simulate_fusion, simulate_intrinsics
from lasertherm.sim.frames import quantize_mono16
from lasertherm.sim.render import project_cv
from lasertherm.sim.sessions import BOARD_POSE_KEYS, FUSION_SCENARIOS, PersonPath, truth_T_optical_board


@pytest.mark.parametrize("camera", ["thermal", "noir"])
def test_intrinsics_board_views(camera: str) -> None:
    rig = default_rig()
    s = simulate_intrinsics(rig, n_views=10, seed=4, camera=camera, frames_per_view=1)
    frames = s.thermal if camera == "thermal" else s.noir
    assert len(frames) == 10 and (s.noir if camera == "thermal" else s.thermal) == []
    cam = rig.thermal if camera == "thermal" else rig.noir
    assert s.board is not None
    views = s.truth["views"]
    assert sum(not v["fully_visible"] for v in views) == 2  # 20 % partly out of view
    obj = s.board.object_points()
    for v, f in zip(views, frames, strict=True):
        assert set(v) & {"T_camera_board", "T_noir_board"} == {BOARD_POSE_KEYS[camera]}
        T = truth_T_optical_board(v, camera)
        assert np.isclose(np.linalg.det(T.R), 1.0)
        uv = project_cv(cam, T.apply(obj))
        inside = (uv[:, 0] > 2) & (uv[:, 0] < cam.width - 3) & (uv[:, 1] > 2) & (uv[:, 1] < cam.height - 3)
        img = f.temperature_c if camera == "thermal" else f.pixels.astype(float)
        vals = img[np.rint(uv[inside, 1]).astype(int), np.rint(uv[inside, 0]).astype(int)]
        if camera == "thermal":
            assert np.all(vals > 33.0)  # hot circle centres (42 °C blurred) on a 27 °C board
        else:
            assert np.all(vals < 120)  # dark circles on a bright board
        if v["fully_visible"]:
            assert inside.all()
        else:
            assert 0 < inside.sum() < obj.shape[0]


def test_mono16_round_trip_and_noise() -> None:
    t = np.array([-20.0, 0.0, 19.95, 20.04, 31.0, 34.0, 55.0, 100.0])
    q = quantize_mono16(t)
    assert np.all(np.abs(q - t) <= 0.05 + 1e-9)
    assert np.array_equal(quantize_mono16(q), q)
    s = simulate_fusion(default_rig(), scenario="radiator_only", seed=1, duration_s=0.5)
    # the wall straight ahead: 20 °C with NETD 0.08 K (quantised to 0.1 K steps)
    patch = np.stack([f.temperature_c[130:160, 170:210] for f in s.thermal]).astype(float)
    assert abs(np.median(patch) - 20.0) < 0.06
    assert 0.06 < np.std(patch) < 0.12
    # the simulator's temperatures sit on the Optris grid: encoding them by the formula and decoding them
    # with lasertherm's mono16 decoder gives them back exactly (to float32 precision)
    raw = np.rint((patch + 100.0) * 10.0).astype(np.uint16)
    assert np.allclose(decode_thermal(raw, "mono16"), patch, atol=1e-4)


def test_radiator_scene_shows_radiator_and_no_person() -> None:
    rig = default_rig()
    s = simulate_fusion(rig, scenario="radiator_only", seed=0, duration_s=0.4)
    assert all(r["n_persons"] == 0 and np.isnan(r["nearest_range_m"]) for r in s.truth_rows)
    # the radiator (55 °C) is inside the thermal image and crossed by the scan inside the camera's view
    f = s.thermal[0].temperature_c
    assert 50.0 < f.max() < 56.0
    v, u = np.unravel_index(np.argmax(f), f.shape)
    assert 10 < u < 372 and 10 < v < 278
    scan = s.scans[0]
    hot = np.isfinite(scan.ranges) & (np.abs(scan.ranges - 10.3) < 0.1)
    beams = np.rad2deg(scan.angles[hot])
    assert np.any((beams > 4.5) & (beams < 9.5))


def test_fusion_truth_is_the_noiseless_nearest_body_point() -> None:
    rig = default_rig(range_sigma=0.0)
    path = PersonPath(((2.0, 10.0), (2.0, 10.0)), pause_s=0.2)
    s = simulate_fusion(rig, paths=[path], duration_s=0.2)
    for scan, row in zip(s.scans, s.truth_rows, strict=True):
        assert row["n_persons"] == 1
        # facing the rig, the nearest torso point is 2.0 m away at 10°
        assert row["nearest_range_m"] == pytest.approx(2.0, abs=1e-5)
        assert row["nearest_bearing_deg"] == pytest.approx(10.0, abs=0.05)
        valid = np.isfinite(scan.ranges)
        valid &= np.abs(scan.angles) < np.deg2rad(30)
        assert np.min(scan.ranges[valid]) == pytest.approx(row["nearest_range_m"], abs=2e-4)
    noisy = simulate_fusion(default_rig(), paths=[path], duration_s=0.2)
    assert [r["nearest_range_m"] for r in noisy.truth_rows] == [r["nearest_range_m"] for r in s.truth_rows]


def test_person_scenario_covers_ranges_and_bearings_in_view() -> None:
    rig = default_rig()
    (wps,) = FUSION_SCENARIOS["persons"]
    ranges = [r for r, _ in wps]
    assert min(ranges) <= 0.6 and max(ranges) >= 10.0
    path = PersonPath(wps)
    left, right = np.arctan2(-0.6, 1.0), np.arctan2(0.6, 1.0)
    for t in np.linspace(0, path.duration(), 60):
        c = path.center_at(t)
        # the whole torso is inside the camera's horizontal view (±31°) at every moment
        half = np.arctan2(path.spec.torso_a, np.hypot(*c))
        b = np.arctan2(c[1], c[0])
        assert left < b - half and b + half < right
        p_world = rig.T_world_laser.apply(np.array([c[0], c[1], 0.0]))
        assert 0.3 < p_world[0] < 11.7 and 0.3 < p_world[1] < 7.7


def test_multi_persons_session(tmp_path) -> None:
    s: Session = simulate_fusion(default_rig(), scenario="multi", seed=0, duration_s=0.3)
    assert all(r["n_persons"] == 3 and r["n_persons_total"] == 3 for r in s.truth_rows)
    assert all(0.9 < r["nearest_range_m"] < 1.3 for r in s.truth_rows)


def test_board_pose_truth_key_old_name_read_with_warning() -> None:
    """Simulated (tiny) NoIR intrinsics truth: the pose is written as T_noir_board; a view written before the
    rename (NoIR pose under T_camera_board) is still read, with a DeprecationWarning; thermal truth is read
    under T_camera_board without a warning."""
    import warnings

    rig = default_rig()
    s = simulate_intrinsics(rig, n_views=1, seed=3, camera="noir", frames_per_view=1)
    view = s.truth["views"][0]
    T_noir_board = truth_T_optical_board(view, "noir")
    old = {("T_camera_board" if k == "T_noir_board" else k): v for k, v in view.items()}
    with pytest.warns(DeprecationWarning, match="T_noir_board"):
        T_old = truth_T_optical_board(old, "noir")
    assert np.array_equal(T_old.matrix, T_noir_board.matrix)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.array_equal(truth_T_optical_board(old, "thermal").matrix, T_noir_board.matrix)
    with pytest.raises(KeyError):
        truth_T_optical_board(view, "thermal")
