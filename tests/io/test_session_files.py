"""write_session and ``lasertherm simulate``: files, bag content read back, truth YAML/CSV.

Data: simulated (lasertherm.sim), no real data.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from lasertherm.cli.main import main
from lasertherm.errors import InputError
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.bags import open_bag
from lasertherm.io.camera_yaml import load_camera_yaml
from lasertherm.io.extrinsics_yaml import load_extrinsics
from lasertherm.io.sessions import read_truth_jsonl, write_session
from lasertherm.io.target_yaml import load_target
from lasertherm.sim import Session, default_rig, simulate_extrinsics, simulate_fusion


@pytest.fixture(scope="module")
def ext_session() -> Session:
    """A small extrinsics session (2 still poses, with NoIR), simulated once for both bag kinds."""
    return simulate_extrinsics(default_rig(), n_poses=2, seed=3, still_s=0.3, move_s=0.2)


@pytest.mark.parametrize("fmt", ["bag", "mcap"])
def test_write_session_round_trip(ext_session: Session, tmp_path: Path, fmt: str) -> None:
    s = ext_session
    files = write_session(s, tmp_path, fmt)
    assert files.truth_csv is None and files.target_yaml is not None
    with open_bag(files.bag) as bag:
        topics = bag.topics()
        for t in (
            "/scan",
            "/thermal/image_raw",
            "/thermal/camera_info",
            "/noir/image_raw",
            "/noir/camera_info",
        ):
            assert t in topics
        scans = list(bag.scans("/scan"))
        frames = list(bag.thermal("/thermal/image_raw"))
        noir = list(bag.images("/noir/image_raw"))
        cam = bag.camera_info("/thermal/camera_info")
    assert len(scans) == len(s.scans) and len(frames) == len(s.thermal) and len(noir) == len(s.noir)
    for a, b in zip(scans, s.scans, strict=True):
        assert a.stamp_ns == b.stamp_ns
        assert np.array_equal(a.ranges, b.ranges)  # in-memory scans are float32-exact
    for a, b in zip(frames, s.thermal, strict=True):
        assert np.array_equal(a.temperature_c, b.temperature_c)  # mono16 round trip is exact
    assert np.array_equal(noir[0].pixels, s.noir[0].pixels)
    assert cam is not None and np.allclose(cam.K, s.rig.thermal.K)
    assert np.allclose(load_camera_yaml(files.thermal_yaml).D, s.rig.thermal.D)
    assert np.allclose(load_camera_yaml(files.noir_yaml).K, s.rig.noir.K)
    assert np.allclose(load_target(files.target_yaml).triangles, s.target.triangles)  # type: ignore[union-attr]
    truth = yaml.safe_load(files.truth_yaml.read_text())
    T = RigidTransform.from_matrix(truth["T_camera_laser"])
    assert np.allclose(T.matrix, s.rig.T_camera_laser.matrix)
    # the truth file is a valid extrinsics file for `fuse` (any YAML with a T_camera_laser key)
    assert np.allclose(load_extrinsics(files.truth_yaml).matrix, s.rig.T_camera_laser.matrix)
    assert len(truth["poses"]) == 2 and truth["poses"][0]["end_ns"] > truth["poses"][0]["start_ns"]


def test_fusion_truth_csv(tmp_path: Path) -> None:
    s = simulate_fusion(default_rig(), scenario="persons", seed=0, duration_s=0.3)
    files = write_session(s, tmp_path, "db3")
    assert files.truth_csv is not None
    rows = list(csv.DictReader(files.truth_csv.open()))
    assert len(rows) == len(s.scans)
    assert int(rows[0]["stamp_ns"]) == s.scans[0].stamp_ns
    assert math.isclose(float(rows[0]["nearest_range_m"]), s.truth_rows[0]["nearest_range_m"])
    assert rows[0]["n_persons"] == "1"
    assert files.truth_jsonl is None  # clear-air rows are all scalar: truth.csv holds them


def test_smoke_truth_jsonl_round_trip(tmp_path: Path) -> None:
    from lasertherm.sim.smoke import simulate_smoke

    s = simulate_smoke(default_rig(), "dense", scenario="lying", seed=3, duration_s=0.1)
    files = write_session(s, tmp_path, "bag")
    assert files.truth_jsonl is not None and files.truth_jsonl.name == "truth.jsonl"
    rows = read_truth_jsonl(files.truth_jsonl)
    assert len(rows) == len(s.truth_rows) == len(s.scans)
    for got, want in zip(rows, s.truth_rows, strict=True):
        assert got.keys() == want.keys()
        assert got["bearings_deg"] == want["bearings_deg"] and got["n_below_plane"] == 1
        assert got["standing_ranges_m"] == want["standing_ranges_m"]
        for k, v in want.items():
            if isinstance(v, float) and math.isnan(v):
                assert got[k] is None  # strict JSON: NaN is null
    (tmp_path / "bad.jsonl").write_text('{"stamp": 1}\n[1, 2]\n')
    with pytest.raises(InputError, match=r"bad\.jsonl:2"):
        read_truth_jsonl(tmp_path / "bad.jsonl")


def test_cli_simulate_extrinsics(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(
        ["simulate", "extrinsics", str(tmp_path), "--poses", "2", "--no-noir", "--quiet", "--seed", "4"]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert "extrinsics" in out and "T_camera_laser" in out
    assert (tmp_path / "extrinsics.bag").exists() and (tmp_path / "truth.yaml").exists()
    assert (tmp_path / "target.yaml").exists() and (tmp_path / "thermal.yaml").exists()
    # an existing bag is refused with a one-line error, exit 2
    assert main(["simulate", "extrinsics", str(tmp_path), "--poses", "2", "--no-noir", "--quiet"]) == 2


def _status(argv: list[str]) -> int:
    """main()'s exit status; an option argparse refuses (a bad number) exits with SystemExit(2)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def test_cli_rejects_bad_arguments(tmp_path: Path) -> None:
    assert _status(["simulate", "extrinsics", str(tmp_path / "a"), "--seed", "-1", "--quiet"]) == 2
    assert _status(["simulate", "fusion", str(tmp_path / "b"), "--thermal-rate", "0", "--quiet"]) == 2
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
