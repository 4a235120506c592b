"""FusionPipeline, its JSON record, the blind zone (simulated data: synthetic scenes, fusion_scenes.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fusion_scenes import Scene, make_scan, make_thermal, rig_extrinsics

from lasertherm.errors import InputError
from lasertherm.fusion.pipeline import (
    FusionConfig,
    FusionPipeline,
    blind_zone_range,
    blind_zone_ranges,
    optical_axis_bearing,
)
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform


def test_blind_zone_matches_the_paper_geometry() -> None:
    """16 cm offset, 49° vertical FOV, no distortion: r = 0.16 / tan(24.5°) ≈ 0.35 m (paper §3.3.3)."""
    cam = CameraModel.from_fov(382, 288, np.radians(62.0), np.radians(49.0))
    T = rig_extrinsics(0.16)
    expected = 0.16 / np.tan(np.radians(49.0) / 2)
    assert blind_zone_range(cam, T) == pytest.approx(expected, abs=1e-3)
    assert 0.34 < expected < 0.36
    # off-axis bearings: the depth is r cos(b), so the blind zone grows as 1 / cos(b)
    b = np.radians(20.0)
    assert blind_zone_ranges(cam, T, [b])[0] == pytest.approx(expected / np.cos(b), rel=2e-3)
    # a bearing outside the horizontal FOV is never in view
    assert np.isinf(blind_zone_ranges(cam, T, [np.radians(90.0)])[0])
    # a yawed camera: the optical axis bearing follows
    assert optical_axis_bearing(rig_extrinsics(0.16, yaw=0.3)) == pytest.approx(0.3)
    assert blind_zone_range(cam, rig_extrinsics(0.30)) == pytest.approx(0.30 / np.tan(np.radians(24.5)), 1e-3)


def test_json_record_schema_and_determinism(camera: CameraModel, T_camera_laser: RigidTransform) -> None:
    scene = Scene(wall_x=5.0, persons=[(3.0, 0.4, 0.2), (1.5, -0.3, 0.18)], radiator=(0.9, 1.6, 0.1))
    outs = []
    for _ in range(2):
        rng = np.random.default_rng(21)
        pipe = FusionPipeline(camera, T_camera_laser)
        scan = make_scan(scene, rng, stamp_ns=1_700_000_000_123_456_789)
        frame = make_thermal(scene, camera, T_camera_laser, rng, stamp_ns=1_700_000_000_120_000_000)
        res = pipe.process(scan, frame)
        outs.append(json.dumps(res.to_json_dict()))
    assert outs[0] == outs[1]
    rec = json.loads(outs[0])
    assert set(rec) == {"stamp", "frame_stamp", "persons", "hottest", "smoke"}
    assert rec["smoke"] == {"fraction": 0.0, "detected": False}  # clear air, a closed room
    assert rec["stamp"] == pytest.approx(1_700_000_000.123456789)
    assert rec["frame_stamp"] == pytest.approx(1_700_000_000.12)
    assert len(rec["persons"]) == 2
    for p in rec["persons"]:
        assert set(p) == {
            "range_m",
            "range_source",
            "range_age_s",
            "bearing_deg",
            "bearing_extent_deg",
            "temperature_c",
            "width_m",
            "track_id",
            "in_blind_zone",
        }
        assert p["range_source"] == "laser" and p["range_age_s"] == 0.0  # measured in this frame
        lo, hi = p["bearing_extent_deg"]
        assert lo < p["bearing_deg"] < hi
    assert [p["range_m"] for p in rec["persons"]] == sorted(p["range_m"] for p in rec["persons"])
    near, far = rec["persons"]
    assert near["bearing_deg"] < 0 < far["bearing_deg"]  # REP-103: left of the robot (y > 0) is positive
    assert set(rec["hottest"]) == {"range_m", "range_source", "bearing_deg", "temperature_c"}
    assert rec["hottest"]["temperature_c"] > 50
    assert res.blind_zone_m == pytest.approx(0.35, abs=0.01)


def test_track_ids_persist_over_frames(camera: CameraModel, T_camera_laser: RigidTransform) -> None:
    rng = np.random.default_rng(2)
    pipe = FusionPipeline(camera, T_camera_laser)
    ids = []
    for k in range(6):
        scene = Scene(wall_x=6.0, persons=[(2.0 + 0.03 * k, 0.3, 0.2), (4.0, -0.8, 0.2)])
        stamp = k * 40_000_000
        res = pipe.process(
            make_scan(scene, rng, stamp_ns=stamp), make_thermal(scene, camera, T_camera_laser, rng)
        )
        ids.append([p.track_id for p in res.persons])
    assert all(i == [1, 2] for i in ids)


def test_no_thermal_overlap_gives_empty_result(camera: CameraModel) -> None:
    rng = np.random.default_rng(0)
    T_back = rig_extrinsics(yaw=np.pi)
    pipe = FusionPipeline(camera, T_back)
    scene = Scene(wall_x=3.0, persons=[(2.0, 0.0, 0.2)])  # in front, the camera looks backwards
    res = pipe.process(make_scan(scene, rng), make_thermal(scene, camera, rig_extrinsics(), rng))
    assert res.persons == []
    assert res.to_json_dict()["persons"] == []


def test_config_validation() -> None:
    with pytest.raises(InputError):
        FusionConfig(band_c=(38.0, 28.0))
    with pytest.raises(InputError):
        FusionConfig(min_width_m=2.0)
    assert FusionConfig().to_dict()["band_c"] == [28.0, 38.0]


def test_person_followed_into_the_blind_zone(camera: CameraModel, T_camera_laser: RigidTransform) -> None:
    """Walking up to the rig: found by temperature, then followed by the laser alone inside the blind zone."""
    rng = np.random.default_rng(8)
    pipe = FusionPipeline(camera, T_camera_laser)
    seen = []
    for k, front in enumerate(np.arange(1.0, 0.17, -0.07)):
        scene = Scene(wall_x=4.0, persons=[(front + 0.15, 0.0, 0.15)])
        stamp = k * 40_000_000
        res = pipe.process(
            make_scan(scene, rng, stamp_ns=stamp), make_thermal(scene, camera, T_camera_laser, rng)
        )
        assert len(res.persons) == 1, front
        p = res.persons[0]
        assert p.range_m == pytest.approx(front, abs=0.02)
        assert p.track_id == 1
        seen.append((front, p.in_blind_zone, p.temperature_c))
    for front, flagged, temp in seen:
        assert flagged == (front < 0.35 - 0.02) or abs(front - 0.35) <= 0.02
        assert 30 < temp < 35  # the last measured temperature is carried into the blind zone
    assert any(f for _, f, _ in seen) and not all(f for _, f, _ in seen)
    # without coasting the person disappears in the blind zone
    pipe2 = FusionPipeline(camera, T_camera_laser, FusionConfig(coast_blind_zone=False))
    far = Scene(wall_x=4.0, persons=[(0.6, 0.0, 0.15)])  # front at 0.45 m: in view
    assert pipe2.process(
        make_scan(far, rng, stamp_ns=0), make_thermal(far, camera, T_camera_laser, rng)
    ).persons
    near = Scene(wall_x=4.0, persons=[(0.45, 0.0, 0.15)])  # front at 0.30 m: only the body's sides in view
    res = pipe2.process(
        make_scan(near, rng, stamp_ns=40_000_000), make_thermal(near, camera, T_camera_laser, rng)
    )
    assert all(p.in_blind_zone for p in res.persons)  # found by its sides, flagged: the front is not in view
    nearer = Scene(wall_x=4.0, persons=[(0.32, 0.0, 0.15)])  # front at 0.17 m: no beam in view
    res = pipe2.process(
        make_scan(nearer, rng, stamp_ns=80_000_000), make_thermal(nearer, camera, T_camera_laser, rng)
    )
    # the camera still sees the body above the scan line: found in the image, its range from the laser
    assert len(res.persons) == 1 and res.persons[0].in_blind_zone
    assert res.persons[0].range_m == pytest.approx(0.17, abs=0.02)
