"""The front door ``import lasertherm as lt`` (simulated data: the synthetic scenes of tests/fusion and small
sessions of lasertherm.sim).

Checks that the library functions return result objects that agree with what the commands write (the CLI is
a thin loop over them), that every ROS bag kind opens as the same typed streams, and that the sinks leave no
file behind when a run fails.
"""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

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
    cfg = lt.FusionConfig(tolerance_ms=1.0, widen_tolerance=False)  # the plain rule: 9 ms is too far
    with pytest.raises(InputError, match="could be paired"):
        lt.fuse_to_files(bag, rig_camera(), rig_extrinsics(), out, config=cfg, overlay_dir=ov)
    assert not out.exists() and not list(ov.glob("*.png"))
    # the same bag with the default tolerance: the JSONL and one overlay per fused frame
    summary = lt.fuse_to_files(bag, rig_camera(), rig_extrinsics(), out, overlay_dir=ov)
    assert summary.frames_fused == 6 == len(out.read_text().splitlines())
    assert sorted(f.name for f in ov.glob("*.png")) == [f"overlay_{i:06d}.png" for i in range(6)]


@pytest.fixture(scope="module")
def v_session(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Any, Any]:
    """A small V-target session (4 still poses, no NoIR) written as a ROS 1 bag: (rig, session, files)."""
    from lasertherm.io.sessions import write_session
    from lasertherm.sim import default_rig, simulate_extrinsics

    rig = default_rig()
    session = simulate_extrinsics(rig, n_poses=4, seed=7, with_noir=False, still_s=0.8, move_s=0.4)
    return rig, session, write_session(session, tmp_path_factory.mktemp("v") / "data")


@pytest.fixture(scope="module")
def grid_session(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Any]:
    """A small circle-grid session (6 views, one frame each, thermal camera) written as a ROS 1 bag: (rig,
    files)."""
    from lasertherm.io.sessions import write_session
    from lasertherm.sim import default_rig, simulate_intrinsics

    rig = default_rig()
    session = simulate_intrinsics(rig, n_views=6, frames_per_view=1, seed=1, camera="thermal")
    return rig, write_session(session, tmp_path_factory.mktemp("grid"), name="intr")


def test_calibrate_extrinsics_returns_a_result_that_saves(
    v_session: tuple[Any, Any, Any], tmp_path: Path
) -> None:
    rig, session, files = v_session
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


def _rerun_recorded(command_line: str, working_directory: str, monkeypatch: pytest.MonkeyPatch) -> None:
    argv = shlex.split(command_line)
    assert argv[0] == "lasertherm"
    monkeypatch.chdir(working_directory)
    assert main(argv[1:]) == 0


def test_the_recorded_extrinsics_command_reproduces_the_run(
    v_session: tuple[Any, Any, Any], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The YAML records the command as given (every flag, relative paths and the folder they are relative
    to) and the resolved options; running the recorded command gives the same calibration."""
    _rig, _session, files = v_session
    monkeypatch.chdir(files.bag.parent)
    argv = ["calibrate-extrinsics", files.bag.name, "--camera", "thermal.yaml", "--target", "target.yaml"]
    argv += ["-o", str(tmp_path / "ext.yaml"), "--camera-frame", "cam_optical", "--laser-frame", "base_laser"]
    argv += ["--noir-mapping", "affine", "--thermal-encoding", "optris"]
    assert main(argv) == 0
    first = yaml.safe_load((tmp_path / "ext.yaml").read_text())
    assert first["command_line"] == shlex.join(["lasertherm", *argv])
    run = first["run"]
    assert run["working_directory"] == str(files.bag.parent)
    opts = run["options"]
    assert opts["camera_frame"] == "cam_optical" and opts["noir_mapping"] == "affine"
    assert opts["scan_topic"] == "/scan" and opts["method"] == "target"  # defaults resolved and recorded
    (tmp_path / "ext.yaml").rename(tmp_path / "first.yaml")
    _rerun_recorded(first["command_line"], run["working_directory"], monkeypatch)
    again = yaml.safe_load((tmp_path / "ext.yaml").read_text())
    for key in ("T_camera_laser", "sigma", "residuals", "poses_used", "laser_in_camera", "run"):
        assert again[key] == first[key], key


def _shell(argv: list[str], cwd: Path | str) -> None:
    """Run ``lasertherm <argv>`` in a fresh process, as from a shell."""
    cmd = [sys.executable, "-m", "lasertherm.cli.main", *argv]
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr


def test_the_recorded_intrinsics_command_reproduces_the_run(
    grid_session: tuple[Any, Any], tmp_path: Path
) -> None:
    """Run from a shell (fresh processes: a calibration in a process that already ran one can differ in the
    last digits, a bug reported for issue 14.3), the camera YAML's recorded command gives the same YAML."""
    _rig, files = grid_session
    out = tmp_path / "cam.yaml"
    argv = ["calibrate-intrinsics", str(files.bag), "--pattern", "circles", "--rows", "6", "--cols", "9"]
    argv += ["--spacing", "0.0375", "--polarity", "hot", "--refine-centres", "--camera-name", "lwir"]
    argv += ["--max-views", "6", "-o", str(out), "-q"]
    _shell(argv, tmp_path)
    text = out.read_text()
    header = dict(ln[2:].split(": ", 1) for ln in text.splitlines() if re.match(r"# [a-z_]+: ", ln))
    assert header["command"] == shlex.join(["lasertherm", *argv])
    options = json.loads(header["options"])
    assert options["polarity"] == "hot" and options["refine_centres"] is True
    assert options["camera_name"] == "lwir"
    assert options["distortion_model"] == "plumb_bob"  # the default, resolved
    first = yaml.safe_load(text)
    out.unlink()
    _shell(shlex.split(header["command"])[1:], json.loads(header["working_directory"]))
    assert yaml.safe_load(out.read_text()) == first


def test_renamed_names_keep_their_deprecated_aliases() -> None:
    import warnings

    from lasertherm import errors

    assert errors.LasertermError is errors.LaserthermError is lt.LaserthermError
    import lasertherm.sim

    with pytest.warns(DeprecationWarning, match="lasertherm.io.sessions"):
        old = lasertherm.sim.write_session
    assert old is lt.write_session
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        from lasertherm.sim import default_rig  # the simulator itself warns of nothing

        assert default_rig() is not None
