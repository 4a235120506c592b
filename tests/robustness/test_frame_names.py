"""Issue 17 part 5: a frame id from a bag must never end up runnable in a printed or saved
``static_transform_publisher`` line (synthetic bag written here with lasertherm's BagWriter)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from robust_common import T0, T_camera_laser, camera

from lasertherm.cli.main import main
from lasertherm.errors import InputError
from lasertherm.io.bags import BagWriter
from lasertherm.io.camera_yaml import save_camera_yaml
from lasertherm.io.extrinsics_yaml import extrinsics_to_dict, save_extrinsics
from lasertherm.io.tf_export import frame_from_header
from lasertherm.sensors import LaserScan, ThermalFrame

HOSTILE = "thermal;touch${IFS}/tmp/x;#"


def test_frame_from_header_rules() -> None:
    assert frame_from_header("", "thermal_optical_frame", "thermal image", "--camera-frame") == (
        "thermal_optical_frame"
    )
    assert frame_from_header("/laser", "laser", "scan", "--laser-frame") == "laser"  # tf1-era name, as tf2
    assert frame_from_header("r2000/laser", "laser", "scan", "--laser-frame") == "r2000/laser"
    for bad in (HOSTILE, "a b", "//x", "$(id)", "1x"):
        with pytest.raises(InputError, match="pass --camera-frame NAME"):
            frame_from_header(bad, "x", "thermal image", "--camera-frame")


def test_calibrate_extrinsics_refuses_a_hostile_bag_frame_id(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cam = camera()
    bag = tmp_path / "rec.bag"
    with BagWriter(bag, "bag") as w:
        for i in range(3):
            stamp = T0 + i * 100_000_000
            ranges = np.full(360, 2.0)
            w.write_scan(
                "/scan", LaserScan(stamp, -np.pi, np.radians(1.0), ranges, np.zeros(360), 0.05, 30.0)
            )
            w.write_thermal(
                "/thermal/image_raw", ThermalFrame(stamp, np.full((cam.height, cam.width), 21.0), HOSTILE)
            )
    save_camera_yaml(cam, tmp_path / "thermal.yaml")
    out = tmp_path / "extrinsics.yaml"
    rc = main(
        ["calibrate-extrinsics", str(bag), "--camera", str(tmp_path / "thermal.yaml"), "--target",
         str(Path(__file__).resolve().parents[2] / "src/lasertherm/data/default_target.yaml"), "-o", str(out)]
    )  # fmt: skip
    captured = capsys.readouterr()
    assert rc == 2
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "not a valid ROS frame id" in err[0] and "--camera-frame" in err[0], err
    assert not out.exists() and HOSTILE not in captured.out
    # A name given on the command line is checked before the bag is read.
    rc = main(
        ["calibrate-extrinsics", str(tmp_path / "missing.bag"), "--camera", str(tmp_path / "thermal.yaml"),
         "--target", "t.yaml", "-o", str(out), "--laser-frame", "laser;id"]
    )  # fmt: skip
    assert rc == 2 and "--laser-frame" in capsys.readouterr().err


def test_saved_extrinsics_never_hold_a_runnable_line(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not a valid ROS frame id"):
        extrinsics_to_dict(T_camera_laser(), camera_frame=HOSTILE)
    ok = extrinsics_to_dict(T_camera_laser(), camera_frame="cam_optical_frame", laser_frame="r2000/laser")
    save_extrinsics(tmp_path / "e.yaml", ok)
    assert ok["static_transform_publisher"]["ros1"].endswith(" cam_optical_frame r2000/laser")
