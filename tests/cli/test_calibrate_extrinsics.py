"""``lasertherm calibrate-extrinsics`` end to end on simulated bags (lasertherm.sim, few poses to stay fast)
and on bad input (target-free recording: CARMEN-free synthetic office with no target; degenerate poses)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from lasertherm.cli.main import main
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.extrinsics_yaml import load_extrinsics
from lasertherm.io.sessions import write_session
from lasertherm.sim import default_rig, simulate_extrinsics


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path, RigidTransform]:
    out = tmp_path_factory.mktemp("ext")
    rig = default_rig()
    ses = simulate_extrinsics(rig, n_poses=4, seed=7, with_noir=False, still_s=0.8, move_s=0.4)
    files = write_session(ses, out)
    return files.bag, files.thermal_yaml, files.target_yaml, rig.T_camera_laser


def test_calibrates_simulated_bag(
    good_bag: tuple[Path, Path, Path, RigidTransform], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag, cam, target, T_true = good_bag
    out = tmp_path / "extrinsics.yaml"
    rc = main(
        [
            "calibrate-extrinsics",
            str(bag),
            "--camera",
            str(cam),
            "--target",
            str(target),
            "-o",
            str(out),
            "--report",
            str(tmp_path / "report"),
        ]
    )
    assert rc == 0
    T = load_extrinsics(out)
    assert np.rad2deg(T.rotation_angle_to(T_true)) < 0.3
    assert T.translation_distance_to(T_true) < 0.008
    data = yaml.safe_load(out.read_text())
    for key in (
        "rvec_camera_laser",
        "tvec_camera_laser",
        "q_camera_laser",
        "laser_in_camera",
        "camera_in_laser",
        "sigma",
        "residuals",
        "poses_used",
        "poses_rejected",
        "tool_version",
        "date",
        "command_line",
        "static_transform_publisher",
    ):
        assert key in data
    assert (tmp_path / "report" / "scan_fits.png").is_file()
    assert data["command_line"].startswith("lasertherm calibrate-extrinsics ")
    assert "static_transform_publisher" in capsys.readouterr().out


def test_target_free_recording_fails_without_output(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rig = default_rig()
    # the target far outside the sensors' view: the recording shows only the room
    far = RigidTransform(np.diag([-1.0, -1.0, 1.0]), np.array([-3.0, 0.0, -0.4]))
    ses = simulate_extrinsics(
        rig, n_poses=3, seed=1, with_noir=False, still_s=0.8, move_s=0.3, poses=[far, far, far]
    )
    files = write_session(ses, tmp_path / "bag")
    out = tmp_path / "x.yaml"
    rc = main(
        [
            "calibrate-extrinsics",
            str(files.bag),
            "--camera",
            str(files.thermal_yaml),
            "--target",
            str(files.target_yaml),
            "-o",
            str(out),
        ]
    )
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and "target" in err
    assert not out.exists()


def test_missing_topic_and_noir_seam(
    good_bag: tuple[Path, Path, Path, RigidTransform], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag, cam, target, _ = good_bag
    out = tmp_path / "y.yaml"
    rc = main(
        [
            "calibrate-extrinsics",
            str(bag),
            "--camera",
            str(cam),
            "--target",
            str(target),
            "-o",
            str(out),
            "--scan-topic",
            "/nope",
        ]
    )
    assert rc == 2 and not out.exists()
    assert "/nope" in capsys.readouterr().err


def test_target_that_is_not_a_v_is_refused_before_reading(
    good_bag: tuple[Path, Path, Path, RigidTransform], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Three triangles: one line naming the count, exit 2, no output (the bag is not even opened)."""
    _, cam, _, _ = good_bag
    tri = [[[0, 0, 0], [0.4, 0.1, 0.4], [0, 0, 0.8]], [[0, 0, 0], [0, 0, 0.8], [0.4, -0.1, 0.4]]]
    target = tmp_path / "three.yaml"
    target.write_text(yaml.safe_dump({"triangles": [*tri, [[0, 0, 1], [0.4, 0.1, 1.4], [0, 0, 1.8]]]}))
    out = tmp_path / "e.yaml"
    args = ["calibrate-extrinsics", str(tmp_path / "missing.bag"), "--camera", str(cam)]
    rc = main([*args, "--target", str(target), "-o", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and not out.exists()
    assert len(err.splitlines()) == 1 and "3 plate(s)" in err and "two" in err


def test_guess_file_is_used_and_checked_first(
    good_bag: tuple[Path, Path, Path, RigidTransform], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--guess`` takes any YAML with T_camera_laser (here the simulator's truth file, 3° off); a broken
    guess file fails with one line before the bag is read, and writes nothing."""
    bag, cam, target, T_true = good_bag
    rough = RigidTransform.from_rvec_tvec([0.0, np.deg2rad(3.0), 0.0], [0.02, 0.0, 0.0]) @ T_true
    guess = tmp_path / "guess.yaml"
    guess.write_text(yaml.safe_dump({"T_camera_laser": rough.matrix.tolist()}))
    out = tmp_path / "extrinsics.yaml"
    base = ["calibrate-extrinsics", str(bag), "--camera", str(cam), "--target", str(target), "-o", str(out)]
    assert main([*base, "--guess", str(guess)]) == 0
    T = load_extrinsics(out)
    assert np.rad2deg(T.rotation_angle_to(T_true)) < 0.3
    assert "--guess" in yaml.safe_load(out.read_text())["command_line"]
    out.unlink()
    capsys.readouterr()
    broken = tmp_path / "broken.yaml"
    broken.write_text("T_camera_laser: [[1, 0], [0, 1]]\n")
    assert main([*base, "--guess", str(broken)]) == 2
    err = capsys.readouterr().err.strip()
    assert "T_camera_laser" in err
    assert len(err.splitlines()) == 1
    assert not out.exists()
