"""``fuse --thermal-latency SECONDS|auto|FILE`` on a turning rig (simulated data: a short turning session)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fusion"))
from turning_sessions import turning_session

from lasertherm.cli.main import main
from lasertherm.io.files import dump_yaml, write_text_atomic
from lasertherm.io.sessions import write_session

# turning_sessions caches its sessions in the process: these tests run on one xdist worker (tests/conftest.py)
pytestmark = pytest.mark.shares("turning_sessions")


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    folder = tmp_path_factory.mktemp("turning")
    s = turning_session()
    files = write_session(s, folder)
    extr = folder / "extrinsics.yaml"
    write_text_atomic(extr, dump_yaml({"T_camera_laser": s.truth["T_camera_laser"]}))
    return files.bag, files.thermal_yaml, extr


def _fuse(bag: tuple[Path, Path, Path], out: Path, *extra: str) -> list[dict]:
    b, cam, extr = bag
    rc = main(["fuse", str(b), "--camera", str(cam), "--extrinsics", str(extr), "-o", str(out), *extra])
    assert rc == 0
    return [json.loads(line) for line in out.read_text().splitlines()]


def _found(lines: list[dict], at: str) -> tuple[int, int, int]:
    """(persons in view found, persons in view, detections not near any person), against the truth at the
    instant each result is stamped with: the exposure of its frame (``at="exposure"``, latency given), or
    the scan it was fused with (``at="scan"``, the delay ignored: per-scan truth)."""
    s = turning_session()
    rows = s.truth["frames"] if at == "exposure" else s.truth_rows
    key = "exposure_ns" if at == "exposure" else "stamp_ns"
    by_time = {f[key]: f for f in rows}
    found = total = false = 0
    for line in lines:
        ns = round(line["stamp"] * 1e9)
        f = by_time[min(by_time, key=lambda k: abs(k - ns))]  # auto: within the estimate's error

        def xy(r: float, b: float) -> np.ndarray:
            return r * np.array([np.cos(np.radians(b)), np.sin(np.radians(b))])

        # found: a laser range within 0.3 m of the person; false: a detection near no person (one without a
        # range, from the image alone, e.g. a body cut by the image border: its bearing farther from every
        # person's nearest point than the person's half-width (0.25 m) plus 1 deg)
        dets = [xy(p["range_m"], p["bearing_deg"]) for p in line["persons"] if p["range_m"] is not None]
        bearings = [p["bearing_deg"] for p in line["persons"] if p["range_m"] is None]
        for r, b in f["persons"]:
            total += 1
            found += any(np.linalg.norm(d - xy(r, b)) < 0.3 for d in dets)
        false += sum(all(np.linalg.norm(d - xy(r, b)) > 0.5 for r, b in f["all_persons"]) for d in dets)
        false += sum(
            all(abs(bd - b) > np.degrees(np.arctan2(0.25, r)) + 1.0 for r, b in f["all_persons"])
            for bd in bearings
        )
    return found, total, false


def test_auto_latency_finds_the_persons_the_stamps_miss(bag: tuple[Path, Path, Path], tmp_path: Path) -> None:
    ignored = _fuse(bag, tmp_path / "ignored.jsonl")
    auto = _fuse(bag, tmp_path / "auto.jsonl", "--thermal-latency", "auto")
    f_auto, n_auto, false_auto = _found(auto, "exposure")
    assert n_auto >= 10
    assert f_auto >= 0.95 * n_auto and false_auto == 0
    # the delay ignored: frames are fused with a scan 65 ms later, the rig turned 4 deg in between
    f_ign, n_ign, false_ign = _found(ignored, "scan")
    assert f_ign < 0.8 * n_ign or false_ign > 0
    # JSON stamps are the exposure instants
    exposures = np.array([f["exposure_ns"] for f in turning_session().truth["frames"]])
    assert all(np.min(np.abs(exposures - round(line["stamp"] * 1e9))) < 5e6 for line in auto)


def test_latency_from_a_file_and_seconds_agree(bag: tuple[Path, Path, Path], tmp_path: Path) -> None:
    off = tmp_path / "offset.yaml"
    write_text_atomic(off, dump_yaml({"thermal_latency_s": 0.065, "thermal_latency_sigma_s": 0.001}))
    a = _fuse(bag, tmp_path / "file.jsonl", "--thermal-latency", str(off))
    b = _fuse(bag, tmp_path / "secs.jsonl", "--thermal-latency", "0.065")
    assert a == b


@pytest.mark.parametrize(
    ("value", "message"),
    [("soon", "neither seconds"), ("2.5", "below 1 s"), ("nan", "finite")],
)
def test_bad_latency_is_one_line(
    bag: tuple[Path, Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str, message: str
) -> None:
    b, cam, extr = bag
    out = tmp_path / "x.jsonl"
    rc = main(
        [
            "fuse",
            str(b),
            "--camera",
            str(cam),
            "--extrinsics",
            str(extr),
            "-o",
            str(out),
            "--thermal-latency",
            value,
        ]
    )
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err
    assert not out.exists()
