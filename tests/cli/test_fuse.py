"""``lasertherm fuse`` end to end on small bags (simulated data: synthetic scenes of fusion_scenes.py)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fusion"))
from fusion_scenes import Scene, make_scan, make_thermal, person_truth, rig_camera, rig_extrinsics

from lasertherm.cli.main import main
from lasertherm.io.bags import BagWriter
from lasertherm.io.camera_yaml import save_camera_yaml
from lasertherm.io.files import dump_yaml, write_text_atomic
from lasertherm.sensors import ThermalFrame

T0 = 1_700_000_000_000_000_000


def _write_bag(path: Path, fmt: str, n_frames: int = 8) -> None:
    cam, T = rig_camera(), rig_extrinsics()
    rng = np.random.default_rng(5)
    scene = Scene(wall_x=5.0, persons=[(2.5, 0.3, 0.2)], radiator=(-1.3, -0.7, 0.1))
    base = make_thermal(scene, cam, T, rng).temperature_c
    with BagWriter(path, fmt) as w:
        w.write_camera_info("/thermal/camera_info", cam, T0, "thermal")
        for k in range(2 * n_frames + 2):  # scans at 50 Hz
            w.write_scan("/scan", make_scan(scene, rng, stamp_ns=T0 + k * 20_000_000))
        for k in range(n_frames):  # frames at 25 Hz, 3 ms after a scan
            noisy = base + rng.normal(0, 0.05, base.shape).astype(np.float32)
            w.write_thermal("/thermal/image_raw", ThermalFrame(T0 + k * 40_000_000 + 3_000_000, noisy))


def _inputs(tmp: Path) -> tuple[str, str]:
    cam_yaml = tmp / "thermal.yaml"
    save_camera_yaml(rig_camera(), cam_yaml)
    ext = tmp / "extrinsics.yaml"
    write_text_atomic(ext, dump_yaml({"T_camera_laser": rig_extrinsics().matrix.tolist()}))
    return str(cam_yaml), str(ext)


def test_fuse_bag_with_overlays_and_mcap(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "session.bag"
    _write_bag(bag, "bag")
    cam_yaml, ext = _inputs(tmp_path)
    out = tmp_path / "det.jsonl"
    rc = main(
        ["fuse", str(bag), "--camera", cam_yaml, "--extrinsics", ext, "-o", str(out),
         "--overlay-dir", str(tmp_path / "ov"), "--mcap", str(tmp_path / "fused.mcap")]
    )  # fmt: skip
    assert rc == 0
    lines = [json.loads(s) for s in out.read_text().splitlines()]
    assert len(lines) == 8
    truth = person_truth(2.5, 0.3, 0.2)
    for k, rec in enumerate(lines):
        assert rec["stamp"] == pytest.approx((T0 + k * 40_000_000) * 1e-9)  # the paired scan's stamp
        assert len(rec["persons"]) == 1
        assert rec["persons"][0]["range_m"] == pytest.approx(truth, abs=0.02)
        assert rec["persons"][0]["track_id"] == 1
        assert rec["hottest"]["temperature_c"] > 50
    assert len(list((tmp_path / "ov").glob("overlay_*.png"))) == 8
    assert (tmp_path / "fused.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"
    text = capsys.readouterr().out
    assert "fused 8 of 8 thermal frames" in text
    assert "1 track(s)" in text
    assert "blind zone: nearer than 0.35 m" in text


def test_camera_from_camera_info_and_tolerance(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "session_db3"
    _write_bag(bag, "db3", n_frames=4)
    _, ext = _inputs(tmp_path)
    out = tmp_path / "det.jsonl"
    assert main(["fuse", str(bag), "--extrinsics", ext, "-o", str(out)]) == 0
    assert len(out.read_text().splitlines()) == 4
    # a tolerance below the 3 ms offset: the frames still pair with their scans (0.55 of the 20 ms period,
    # the rig does not turn); with --strict-tolerance nothing pairs: a one-line error (exit 2) and no file
    assert main(["fuse", str(bag), "--extrinsics", ext, "-o", str(out), "--tolerance-ms", "2"]) == 0
    assert len(out.read_text().splitlines()) == 4
    out.unlink()
    capsys.readouterr()
    strict = ["--tolerance-ms", "2", "--strict-tolerance"]
    assert main(["fuse", str(bag), "--extrinsics", ext, "-o", str(out), *strict]) == 2
    assert not out.exists()
    err = capsys.readouterr().err.strip()
    assert "tolerance" in err and "+0.003 s" in err and len(err.splitlines()) == 1


def test_a_10_hz_scanner_out_of_phase_with_the_camera(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A 10 Hz scanner and a 10 Hz camera 50 ms apart (the plain 15 ms rule pairs no frame: fuse failed):
    every frame is fused with its nearest scan (the earlier on the tie), the person at its range."""
    cam, T = rig_camera(), rig_extrinsics()
    rng = np.random.default_rng(6)
    scene = Scene(wall_x=5.0, persons=[(2.5, 0.3, 0.2)])
    base = make_thermal(scene, cam, T, rng).temperature_c
    bag = tmp_path / "slow.bag"
    with BagWriter(bag, "bag") as w:
        for k in range(12):
            w.write_scan("/scan", make_scan(scene, rng, stamp_ns=T0 + k * 100_000_000))
        for k in range(10):
            noisy = base + rng.normal(0, 0.05, base.shape).astype(np.float32)
            w.write_thermal("/thermal/image_raw", ThermalFrame(T0 + k * 100_000_000 + 50_000_000, noisy))
    cam_yaml, ext = _inputs(tmp_path)
    out = tmp_path / "det.jsonl"
    args = ["fuse", str(bag), "--camera", cam_yaml, "--extrinsics", ext, "-o", str(out)]
    assert main(args) == 0
    lines = [json.loads(s) for s in out.read_text().splitlines()]
    assert len(lines) == 10
    for k, rec in enumerate(lines):
        assert rec["stamp"] == pytest.approx((T0 + k * 100_000_000) * 1e-9)  # the scan's own stamp
        assert [p["range_m"] for p in rec["persons"]] == [
            pytest.approx(person_truth(2.5, 0.3, 0.2), abs=0.02)
        ]
    assert "fused 10 of 10 thermal frames" in capsys.readouterr().out
    assert main([*args, "--strict-tolerance"]) == 2
    assert "none of 10 thermal frames could be paired" in capsys.readouterr().err


def test_errors_are_one_line_and_leave_no_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "session.bag"
    _write_bag(bag, "bag", n_frames=2)
    cam_yaml, ext = _inputs(tmp_path)
    out = tmp_path / "det.jsonl"
    rc = main(
        ["fuse", str(bag), "--camera", cam_yaml, "--extrinsics", ext, "-o", str(out), "--scan-topic", "/nope"]
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert "/nope" in err and "/scan" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_truncated_bag_is_fused_as_far_as_it_goes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / "session.bag"
    _write_bag(bag, "bag", n_frames=8)
    data = bag.read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: int(len(data) * 0.7)])
    cam_yaml, ext = _inputs(tmp_path)
    out = tmp_path / "det.jsonl"
    rc = main(["fuse", str(cut), "--camera", cam_yaml, "--extrinsics", ext, "-o", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    n = len(out.read_text().splitlines())
    assert 1 <= n < 8
    assert "skipped" in text and "damaged" in text


def test_fuse_imports_only_what_a_pass_needs(tmp_path: Path) -> None:
    """A whole ``lasertherm fuse`` pass (one person, apart from the radiator) in a fresh interpreter never
    imports the calibrations, the simulator or SciPy at all (SciPy's modules are 0.1–0.5 s of CPU each at
    start-up, as long as the pass itself over a few seconds of bag; the tracker imports scipy.optimize only
    where two tracks share a detection's gate)."""
    bag = tmp_path / "session.bag"
    _write_bag(bag, "bag")
    cam_yaml, ext = _inputs(tmp_path)
    heavy = ("lasertherm.api.calibrations", "lasertherm.sim", "scipy")
    argv = ["fuse", str(bag), "--camera", cam_yaml, "--extrinsics", ext, "-o", str(tmp_path / "d.jsonl")]
    probe = (
        "import sys\n"
        "from lasertherm.cli.main import main\n"
        f"rc = main({argv!r})\n"
        f"print(rc, sorted(m for m in {heavy!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "0 []"
    assert len((tmp_path / "d.jsonl").read_text().splitlines()) == 8
