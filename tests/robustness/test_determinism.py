"""Determinism: the same input gives the same calibration, bit for bit — twice in one process and in two
fresh processes with different hash seeds (set/dict order), one of them on a single thread (BLAS/OpenCV
reduction order). The output files are compared byte for byte, leaving out only the ``date`` and
``command_line`` entries. Simulated sessions."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from robust_sessions import assert_no_nan_in, run_cli

Capsys = pytest.CaptureFixture[str]
VOLATILE = ("date", "command_line", "run")  # run: the command's record (output path, working folder)


def strip_volatile(text: str) -> str:
    """The YAML text without the top-level ``date:`` / ``command_line:`` / ``run:`` entries (and their
    continuation lines) and without the ``# command:`` / ``# date:`` / run-record header comments."""
    out: list[str] = []
    skipping = False
    for line in text.splitlines(keepends=True):
        if line.startswith(("# command:", "# date:", "# working_directory:", "# options:")):
            continue  # the same entries as a header comment
        top = bool(line) and not line[0].isspace() and not line.startswith("-")
        if top:
            skipping = any(line.startswith(f"{k}:") for k in VOLATILE)
        if not skipping:
            out.append(line)
    return "".join(out)


def test_strip_volatile_keeps_everything_else() -> None:
    text = (
        "# command: lasertherm x\n# keep\na: 1\ndate: '2026'\ncommand_line: lasertherm x\n  --y z\nb:\n- 2\n"
    )
    assert strip_volatile(text) == "# keep\na: 1\nb:\n- 2\n"


THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OPENCV_FOR_THREADS_NUM")
ONE_THREAD = dict.fromkeys(THREAD_VARS, "1")


def _subprocess(argv: list[object], seed: str, single_thread: bool = False) -> None:
    env = {**os.environ, "PYTHONHASHSEED": seed, **(ONE_THREAD if single_thread else {})}
    proc = subprocess.run(
        [sys.executable, "-m", "lasertherm.cli.main", *(str(a) for a in argv)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr


def _ce(sim: Any, out: Path) -> list[object]:
    return [
        "calibrate-extrinsics",
        sim.ext_bag,
        "--camera",
        sim.thermal_yaml,
        "--target",
        sim.target_yaml,
        "-o",
        out,
    ]


def test_extrinsic_calibration_is_bit_for_bit_repeatable(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    outs = []
    for k in range(2):
        out = tmp_path / f"inproc{k}.yaml"
        rc, _o, err = run_cli(capsys, *_ce(sim, out))
        assert rc == 0, err
        outs.append(out)
    for k, seed in enumerate(("1", "4242")):
        out = tmp_path / f"proc{k}.yaml"
        _subprocess(_ce(sim, out), seed, single_thread=k == 1)  # the second one on a single thread
        outs.append(out)
    texts = [strip_volatile(p.read_text(encoding="utf-8")) for p in outs]
    assert_no_nan_in(outs[0])
    data = yaml.safe_load(texts[0])
    assert len(data["T_camera_laser"]) == 4
    assert "T_camera_laser" in texts[0]
    for t in texts[1:]:
        assert t == texts[0]
    # the volatile entries are really there (so leaving them out hides nothing else)
    full = yaml.safe_load(outs[0].read_text(encoding="utf-8"))
    assert "date" in full


def test_intrinsic_calibration_is_bit_for_bit_repeatable(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    argv: list[object] = ["calibrate-intrinsics", sim.intrinsics_bag, "--pattern", "circles", "--rows", "4"]
    argv += ["--cols", "5", "--spacing", "0.04", "-q", "-o"]
    outs = []
    for k in range(2):
        out = tmp_path / f"cam{k}.yaml"
        rc, _o, err = run_cli(capsys, *argv, out)
        assert rc == 0, err
        outs.append(out)
    out = tmp_path / "cam_proc.yaml"
    _subprocess([*argv, out], "7")
    outs.append(out)
    texts = [strip_volatile(p.read_text(encoding="utf-8")) for p in outs]
    assert_no_nan_in(outs[0])
    assert "camera_matrix" in texts[0]
    assert texts[1] == texts[0]
    assert texts[2] == texts[0]


def test_fusion_is_bit_for_bit_repeatable(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    outs = []
    for k, kind in enumerate(("bag", "bag", "db3", "mcap")):
        out = tmp_path / f"d{k}.jsonl"
        argv = ["fuse", sim.fusion_bags[kind], "--camera", sim.thermal_yaml, "--extrinsics"]
        rc, _o, err = run_cli(capsys, *argv, sim.truth_extrinsics, "-o", out)
        assert rc == 0, err
        assert_no_nan_in(out)
        outs.append(out.read_bytes())
    assert len(outs[0].splitlines()) >= 15
    # the same recording in any of the three bag kinds gives the same detections
    assert all(o == outs[0] for o in outs[1:])


def test_solve_pnp_is_bit_for_bit_repeatable(tmp_path: Path, capsys: Capsys) -> None:
    """RANSAC over 40 noisy pairs with 6 gross outliers: the same inliers and the same pose every run."""
    import numpy as np
    from robust_common import T_camera_laser, camera

    from lasertherm.io.camera_yaml import save_camera_yaml

    cam = camera()
    save_camera_yaml(cam, tmp_path / "cam.yaml")
    rng = np.random.default_rng(0)
    a, r = rng.uniform(-0.4, 0.4, 40), rng.uniform(1.0, 6.0, 40)
    p_laser = np.stack([r * np.cos(a), r * np.sin(a), np.zeros(40)], axis=1)
    uv, _ = cam.project(T_camera_laser().apply(p_laser))
    uv += rng.normal(0.0, 0.3, uv.shape)
    uv[::7] += rng.uniform(-40.0, 40.0, (len(uv[::7]), 2))
    rows = [
        f"{p[0]!r},{p[1]!r},{q[0]!r},{q[1]!r}" for p, q in zip(p_laser.tolist(), uv.tolist(), strict=True)
    ]
    (tmp_path / "pairs.csv").write_text("x,y,u,v\n" + "\n".join(rows) + "\n")
    argv: list[object] = ["solve-pnp", tmp_path / "pairs.csv", "--camera", tmp_path / "cam.yaml", "-o"]
    outs = []
    for k in range(2):
        out = tmp_path / f"e{k}.yaml"
        rc, _o, err = run_cli(capsys, *argv, out)
        assert rc == 0, err
        outs.append(out)
    out = tmp_path / "e_proc.yaml"
    _subprocess([*argv, out], "99", single_thread=True)
    outs.append(out)
    texts = [strip_volatile(p.read_text(encoding="utf-8")) for p in outs]
    assert_no_nan_in(outs[0])
    assert texts[1] == texts[0]
    assert texts[2] == texts[0]
    t = np.asarray(yaml.safe_load(texts[0])["T_camera_laser"])[:3, 3]
    assert np.linalg.norm(t - T_camera_laser().t) < 0.01
