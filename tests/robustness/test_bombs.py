"""Tiny inputs that would eat the machine, refused with one line before they allocate: YAML alias bombs
(camera file, target file, a ROS 2 bag's metadata.yaml), 100 000 nested brackets, a bag frame declaring
10000x10000 pixels, ``simulate --thermal-rate 1e5``, a FIFO named x.bag, /dev/zero as a bag, and a
metadata.yaml whose storage files lie outside its folder. Peak memory of each case:
benchmarks/bad_input_memory.py (docs/bad-input.md). Simulated sessions (robust_sessions) and files made
here."""

from __future__ import annotations

import os
import shutil
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from robust_sessions import assert_clean_failure, files_in, run_cli

from lasertherm.errors import InputError
from lasertherm.io.bags import BagWriter, open_bag
from lasertherm.io.files import YAML_MAX_DEPTH, safe_load_limited

Capsys = pytest.CaptureFixture[str]


def alias_bomb(levels: int = 9, width: int = 9, key: str = "camera_matrix") -> str:
    """A 'billion laughs' YAML: each level a list of ``width`` aliases of the level below (width**levels
    leaves after expansion, a few hundred bytes of text)."""
    lines = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels):
        lines.append(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]")
    lines.append(f"{key}: *l{levels - 1}")
    return "\n".join(lines) + "\n"


def test_limited_loader_refuses_bombs_keeps_ordinary_yaml() -> None:
    with pytest.raises(InputError, match="expands to more than"):
        safe_load_limited(alias_bomb())
    with pytest.raises(InputError, match="nested deeper"):
        safe_load_limited("a: " + "[" * 100_000 + "]" * 100_000)
    with pytest.raises(InputError, match="nested deeper"):
        safe_load_limited("a:\n" + "".join("  " * i + f"k{i}:\n" for i in range(1, YAML_MAX_DEPTH + 5)))
    # aliases as people use them (a shared anchor or two), recursion and plain files still load
    text = "base: &b {fx: 1.0, fy: 2.0}\nleft: *b\nright: *b\nlist: [1, 2, 3]\n"
    assert safe_load_limited(text) == yaml.safe_load(text)
    rec = safe_load_limited("a: &a [1, *a]\n")
    assert rec["a"][1] is rec["a"]


@pytest.mark.parametrize(
    ("what", "text", "expect"),
    [
        ("camera", alias_bomb(), "expands to more than"),
        ("target", alias_bomb(key="triangles"), "expands to more than"),
        ("camera", "camera_matrix: " + "[" * 100_000 + "]" * 100_000 + "\n", "nested deeper"),
    ],
)
def test_yaml_bombs_as_camera_or_target(
    sim: Any, tmp_path: Path, capsys: Capsys, what: str, text: str, expect: str
) -> None:
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(text)
    camera = bomb if what == "camera" else sim.thermal_yaml
    target = bomb if what == "target" else sim.target_yaml
    before = files_in(tmp_path)
    rc, _o, err = run_cli(
        capsys,
        "calibrate-extrinsics",
        sim.ext_bag,
        "--camera",
        camera,
        "--target",
        target,
        "-o",
        tmp_path / "e.yaml",
    )
    assert_clean_failure(rc, err, "calibrate-extrinsics", f"{what} file .*{expect}", tmp_path, before)


def _ros2_copy(sim: Any, tmp_path: Path) -> Path:
    src = Path(sim.fusion_bags["db3"])
    folder = src if src.is_dir() else src.parent
    dst = tmp_path / "r2"
    shutil.copytree(folder, dst)
    return dst


def test_metadata_yaml_bomb_and_paths_outside_the_folder(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    bag = _ros2_copy(sim, tmp_path)
    meta = bag / "metadata.yaml"
    good = meta.read_text()
    meta.write_text(alias_bomb(key="rosbag2_bagfile_information"))
    rc, _o, err = run_cli(capsys, "info", bag)
    assert_clean_failure(rc, err, "info", "metadata.yaml.*expands to more than", tmp_path, files_in(tmp_path))
    # storage files outside the folder: ../../other.db3 would read another recording
    other = tmp_path / "other"
    other.mkdir()
    db3 = next(bag.glob("*.db3"))
    shutil.move(db3, other / db3.name)
    meta.write_text(
        good.replace(f"- {db3.name}", f"- ../other/{db3.name}").replace(
            f"path: {db3.name}", f"path: ../other/{db3.name}"
        )
    )
    for argv in (
        ["info", bag],
        ["fuse", bag, "--extrinsics", sim.truth_extrinsics, "-o", tmp_path / "d.jsonl"],
    ):
        rc, _o, err = run_cli(capsys, *argv)
        assert_clean_failure(rc, err, str(argv[0]), "outside the bag folder", tmp_path, files_in(tmp_path))


def test_fifo_and_dev_zero_as_bag(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    fifo = tmp_path / "x.bag"
    os.mkfifo(fifo)
    done: list[tuple[int, str, str]] = []
    worker = threading.Thread(target=lambda: done.append(run_cli(capsys, "info", fifo)), daemon=True)
    worker.start()
    worker.join(30)
    if not done:  # unblock the reader so that the test run can go on, then fail
        with open(fifo, "wb"):
            pass
        worker.join(5)
        pytest.fail("info on a FIFO blocked")
    rc, _o, err = done[0]
    assert_clean_failure(rc, err, "info", "not a regular file", tmp_path, files_in(tmp_path))
    rc, _o, err = run_cli(
        capsys,
        "fuse",
        "/dev/zero",
        "--camera",
        sim.thermal_yaml,
        "--extrinsics",
        sim.truth_extrinsics,
        "-o",
        tmp_path / "d.jsonl",
    )
    assert_clean_failure(rc, err, "fuse", "'/dev/zero' is not a regular file", tmp_path, files_in(tmp_path))


def _bag_with_huge_frame(src: Path, dst: Path) -> Path:
    """A copy of the fusion bag whose 3rd thermal frame declares 10000x10000 mono16 pixels (2 kB of data)."""
    with open_bag(src) as r, BagWriter(dst) as w:
        for scan in r.scans("/scan"):
            w.write_scan("/scan", scan)
        for k, frame in enumerate(r.thermal("/thermal/image_raw")):
            if k != 2:
                w.write_thermal("/thermal/image_raw", frame)
                continue
            msg = w._msg(
                "sensor_msgs/msg/Image",
                header=w._header(frame.stamp_ns, frame.frame_id, "/thermal/image_raw"),
                height=10000,
                width=10000,
                encoding="mono16",
                is_bigendian=0,
                step=20000,
                data=np.zeros(2048, dtype=np.uint8),
            )
            w._write("/thermal/image_raw", "sensor_msgs/msg/Image", frame.stamp_ns, msg)
    return dst


def test_frame_declaring_10000x10000(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    bag = _bag_with_huge_frame(sim.fusion_bags["bag"], tmp_path / "huge.bag")
    before = files_in(tmp_path)
    rc, _o, err = run_cli(
        capsys,
        "fuse",
        bag,
        "--camera",
        sim.thermal_yaml,
        "--extrinsics",
        sim.truth_extrinsics,
        "-o",
        tmp_path / "d.jsonl",
    )
    assert_clean_failure(rc, err, "fuse", "camera file is for 382x288 .* are 10000x10000", tmp_path, before)
    # without a camera to compare with (an image source of calibrate-intrinsics): the pixel limit; a later
    # frame that cannot be decoded is skipped with a note, as any damaged message
    with open_bag(bag) as r:
        n = sum(1 for _ in r.images("/thermal/image_raw"))
        assert n == r.message_count("/thermal/image_raw") - 1
        assert any("declares 10000x10000 pixels, more than the 40 MP" in s for s in r.skipped), r.skipped


def test_simulate_thermal_rate_is_capped(tmp_path: Path, capsys: Capsys) -> None:
    for rate in ("1e5", "61", "inf", "nan"):
        rc, _o, err = run_cli(capsys, "simulate", "fusion", tmp_path / "s", "--thermal-rate", rate, "--quiet")
        assert_clean_failure(rc, err, "simulate", "--thermal-rate: must be", tmp_path, set())
