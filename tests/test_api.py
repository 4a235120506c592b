"""The front door ``import lasertherm as lt`` (simulated data: the synthetic scenes of tests/fusion and small
sessions of lasertherm.sim).

Checks that the library functions return result objects that agree with what the commands write (the CLI is
a thin loop over them), that every ROS bag kind opens as the same typed streams, and that the sinks leave no
file behind when a run fails.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "fusion"))
from fusion_scenes import Scene, make_scan, make_thermal, rig_camera, rig_extrinsics

import lasertherm as lt
from lasertherm.cli.main import main
from lasertherm.errors import InputError
from lasertherm.io.bags import BagWriter
from lasertherm.io.camera_yaml import save_camera_yaml
from lasertherm.io.files import dump_yaml, write_text_atomic

T0 = 1_700_000_000_000_000_000


def _bag(path: Path, fmt: str = "bag", n_frames: int = 6, frame_offset_ns: int = 3_000_000) -> Path:
    cam, T = rig_camera(), rig_extrinsics()
    rng = np.random.default_rng(7)
    scene = Scene(wall_x=5.0, persons=[(2.5, 0.3, 0.2)], radiator=(-1.3, -0.7, 0.1))
    base = make_thermal(scene, cam, T, rng).temperature_c
    with BagWriter(path, fmt) as w:
        w.write_camera_info("/thermal/camera_info", cam, T0, "thermal")
        for k in range(2 * n_frames + 2):
            w.write_scan("/scan", make_scan(scene, rng, stamp_ns=T0 + k * 20_000_000))
        for k in range(n_frames):
            noisy = base + rng.normal(0, 0.05, base.shape).astype(np.float32)
            w.write_thermal(
                "/thermal/image_raw", lt.ThermalFrame(T0 + k * 40_000_000 + frame_offset_ns, noisy)
            )
    return path


def test_the_package_exports_what_it_lists() -> None:
    for name in lt.__all__:
        assert getattr(lt, name) is not None, name
    assert set(lt.__all__) == {"__version__", *lt._EXPORTS}
    with pytest.raises(AttributeError):
        _ = lt.no_such_name  # type: ignore[attr-defined]


def test_import_lasertherm_stays_light() -> None:
    """``import lasertherm`` (what the CLI's start-up pays) imports neither OpenCV nor the bag reader."""
    heavy = "('cv2', 'rosbags', 'lasertherm.api')"
    code = f"import sys, lasertherm; print(sorted(m for m in {heavy} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("fmt", ["bag", "db3", "mcap"])
def test_open_recording_gives_the_same_streams_for_every_bag_kind(tmp_path: Path, fmt: str) -> None:
    rec = lt.open_recording(_bag(tmp_path / "s.bag" if fmt == "bag" else tmp_path / "s", fmt))
    assert rec.topics()["/scan"] == "sensor_msgs/msg/LaserScan"
    scans = list(rec.scans("/scan"))
    frames = list(rec.thermal("/thermal/image_raw"))
    assert (len(scans), len(frames)) == (14, 6)
    assert rec.message_count("/thermal/image_raw") == 6
    assert [s.stamp_ns for s in scans] == [T0 + k * 20_000_000 for k in range(14)]
    assert frames[0].temperature_c.dtype == np.float32
    cam = rec.camera_info("/thermal/camera_info")
    assert cam is not None and (cam.width, cam.height) == (rig_camera().width, rig_camera().height)
    assert len(list(rec.scans("/scan"))) == 14  # a stream can be read again
    assert lt.open_recording(rec) is rec
    with pytest.raises(lt.LaserthermError, match="/nope"):
        list(rec.scans("/nope"))


def test_fuse_yields_results_and_the_command_writes_exactly_them(tmp_path: Path) -> None:
    bag = _bag(tmp_path / "s.bag")
    run = lt.fuse(bag, rig_camera(), rig_extrinsics())
    results = list(run)
    assert len(results) == 6 and run.summary.frames_fused == 6 and run.summary.scans_read == 14
    assert all(r.frame is not None for r in results)
    assert all(len(r.persons) == 1 for r in results)
    p = results[0].persons[0]
    assert p.range_m == pytest.approx(2.5 - 0.2, abs=0.05)  # the person's front, 2.5 m away, radius 0.2
    # the command is the same loop with a JSONL sink: identical records
    cam_yaml, ext = tmp_path / "thermal.yaml", tmp_path / "extrinsics.yaml"
    save_camera_yaml(rig_camera(), cam_yaml)
    write_text_atomic(ext, dump_yaml({"T_camera_laser": rig_extrinsics().matrix.tolist()}))
    out = tmp_path / "det.jsonl"
    assert main(["fuse", str(bag), "--camera", str(cam_yaml), "--extrinsics", str(ext), "-o", str(out)]) == 0
    written = [json.loads(line) for line in out.read_text().splitlines()]
    assert written == [json.loads(json.dumps(r.to_dict())) for r in results]


def test_fuse_takes_the_camera_from_the_bag_and_the_config_thresholds(tmp_path: Path) -> None:
    bag = _bag(tmp_path / "s.bag")
    # a band the person (about 34 °C) is not in: no person, and the hottest target is still found
    cold = lt.FusionConfig(band_c=(10.0, 20.0))
    results = list(lt.fuse(lt.open_recording(bag), None, rig_extrinsics(), cold))
    assert results and all(not r.persons for r in results)
    assert all(r.hottest is not None for r in results)


def test_fuse_to_files_writes_nothing_when_no_frame_pairs(tmp_path: Path) -> None:
    bag = _bag(tmp_path / "s.bag", frame_offset_ns=9_000_000)  # 9 ms from a scan
    out, ov = tmp_path / "det.jsonl", tmp_path / "ov"
    cfg = lt.FusionConfig(tolerance_ms=1.0)
    with pytest.raises(InputError, match="could be paired"):
        lt.fuse_to_files(bag, rig_camera(), rig_extrinsics(), out, config=cfg, overlay_dir=ov)
    assert not out.exists() and not list(ov.glob("*.png"))
    # the same bag with the default tolerance: the JSONL and one overlay per fused frame
    summary = lt.fuse_to_files(bag, rig_camera(), rig_extrinsics(), out, overlay_dir=ov)
    assert summary.frames_fused == 6 == len(out.read_text().splitlines())
    assert sorted(f.name for f in ov.glob("*.png")) == [f"overlay_{i:06d}.png" for i in range(6)]


def test_calibrate_extrinsics_returns_a_result_that_saves(tmp_path: Path) -> None:
    from lasertherm.io.sessions import write_session
    from lasertherm.sim import default_rig, simulate_extrinsics

    rig = default_rig()
    session = simulate_extrinsics(rig, n_poses=4, seed=7, with_noir=False, still_s=0.8, move_s=0.4)
    files = write_session(session, tmp_path / "data")
    assert files.target_yaml is not None
    cam, target = lt.load_camera(files.thermal_yaml), lt.load_target(files.target_yaml)
    ext = lt.calibrate_extrinsics(lt.open_recording(files.bag), cam, target, method="target")
    assert np.degrees(ext.T_camera_laser.rotation_angle_to(rig.T_camera_laser)) < 0.3
    assert ext.T_camera_laser.translation_distance_to(rig.T_camera_laser) < 0.008
    assert ext.sigma.shape == (6,) and np.all(ext.sigma > 0)
    assert ext.camera_frame == session.thermal[0].frame_id and ext.laser_frame == session.scans[0].frame_id
    saved = ext.save(tmp_path / "extrinsics.yaml", command_line="python -c ...")
    assert lt.load_extrinsics(saved).matrix == pytest.approx(ext.T_camera_laser.matrix, abs=1e-12)
    d = ext.to_dict()
    assert d["method"] == "target" and d["laser_in_camera"]["parent"] == ext.camera_frame
    assert d["poses_used"] == list(ext.result.poses_used)
    with pytest.raises(InputError, match="unknown method"):
        lt.calibrate_extrinsics(files.bag, cam, target, method="magic")


def test_simulate_dataset_takes_plain_parameters_and_checks_them(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="--seed"):
        lt.simulate_dataset("fusion", tmp_path, seed=-1)
    with pytest.raises(InputError, match="unknown kind"):
        lt.simulate_dataset("everything", tmp_path)


def test_calibrate_intrinsics_on_a_recordings_image_stream(tmp_path: Path) -> None:
    """The sketch's way: the raw images of a bag topic (16-bit counts; the detector stretches each frame)."""
    from lasertherm.io.sessions import write_session
    from lasertherm.sim import default_rig, simulate_intrinsics

    rig = default_rig()
    files = write_session(
        simulate_intrinsics(rig, n_views=8, seed=1, camera="thermal"), tmp_path, name="intr"
    )
    calib = lt.open_recording(files.bag)
    intr = lt.calibrate_intrinsics(
        calib.images("/thermal/image_raw"), lt.PatternSpec("circles", 6, 9, 0.0375)
    )
    assert intr.views_used >= 5 and intr.rms_px < 0.5
    assert intr.camera.fx == pytest.approx(rig.thermal.fx, rel=0.01)
    assert pytest.approx(intr.camera.K) == lt.load_camera(intr.save(tmp_path / "cam.yaml")).K
    assert intr.to_dict()["rms_px"] == pytest.approx(intr.rms_px)
