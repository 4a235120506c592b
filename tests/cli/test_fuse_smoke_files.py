"""Persons in smoke through real files: a short recording of benchmarks/smoke_family.py (the differently made
smoke model) written as bags the way drivers and ``rosbag record`` write them, fused by the ``fuse`` command's
entry point, gives frame by frame the persons (and the whole JSON line) of the in-memory fusion of the same
recording as the files store it (benchmarks/smoke_bags.py; docs/fusion.md "Through files").

Two files of one 3 s recording (``multi``: three persons, medium smoke): a ROS 1 bag with ``mono16`` counts
at 0.04 K/count, big-endian, receive times 40-48 ms after the frames' header stamps, other topic names and
frame_ids, the intrinsics as CameraInfo in the bag; and the multi-echo member's scans as
``sensor_msgs/MultiEchoLaserScan`` in a ROS 2 MCAP bag with ``16UC1`` centikelvin images and a camera YAML.
All data is simulated.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

from smoke_bags import (  # benchmarks/ is not a package: on sys.path above
    FILE_VARIANTS,
    as_stored,
    by_scan_stamp,
    in_memory,
    json_round,
    persons_key,
    run_fuse,
    write_files,
)
from smoke_family import VARIANTS, FamilySmoke, clear_session, smoke_on

pytestmark = pytest.mark.filterwarnings("ignore::lasertherm.errors.LaserthermWarning")


@pytest.fixture(scope="module")
def clear_air() -> object:
    _, _, scanner = VARIANTS[0]  # the base member's scanner and camera (the multi-echo member's too)
    return clear_session(scanner, "multi", 0, 3.0, None)


def _late_names() -> object:
    fv = next(v for v in FILE_VARIANTS if "late receive" in v.name)
    assert fv.fmt == "bag" and fv.big_endian and fv.camera == "bag" and fv.frame_delay_ms >= 40
    return fv


def _mcap_16uc1() -> object:
    fv = next(v for v in FILE_VARIANTS if v.fmt == "mcap")
    assert fv.image_encoding == "16UC1" and fv.thermal == "lepton-centikelvin" and fv.camera == "yaml"
    return fv


@pytest.mark.parametrize(
    ("smoke", "variant"),
    [(FamilySmoke(), _late_names), (FamilySmoke(multi_echo=True), _mcap_16uc1)],
    ids=["ros1-late-names", "mcap-multi-echo"],
)
def test_fuse_of_the_files_gives_the_in_memory_persons_frame_by_frame(
    tmp_path: Path, clear_air: object, smoke: FamilySmoke, variant: object
) -> None:
    fv = variant()  # type: ignore[operator]
    session = smoke_on(clear_air, "medium", smoke, 0)
    assert bool(session.multi_echo) == smoke.multi_echo
    _bag, args = write_files(session, fv, tmp_path / "rec", seed=0)
    lines, _, _ = run_fuse(args, tmp_path / "detections.jsonl", "auto")

    truth_stamps = [r["stamp_ns"] for r in session.truth_rows]
    got = by_scan_stamp(lines, truth_stamps, [f.stamp_ns for f in session.thermal])
    want = {k: json_round(v) for k, v in in_memory(as_stored(session, fv))}
    assert len(want) >= 25  # 10 Hz frames over 3 s, each paired
    assert sorted(got) == sorted(want)  # the same frames fused with the same scans
    ranged = 0
    for k, rec in want.items():
        assert persons_key(got[k]) == persons_key(rec), f"frame at {k} ns"
        assert got[k] == rec, f"frame at {k} ns"  # hottest, smoke, temperatures, tracks too
        ranged += sum(p["range_m"] is not None for p in rec["persons"])
    assert ranged >= 2 * len(want)  # persons with ranges in most frames: the comparison means something

    # the float recording fused in memory (benchmarks/smoke.py's numbers) differs from the files only by
    # the files' precision (0.04 K counts / centikelvin, float32 scan fields): the same persons per frame
    mem = {k: json_round(v) for k, v in in_memory(session)}
    assert sorted(mem) == sorted(got)
    for k, rec in mem.items():
        assert len(got[k]["persons"]) == len(rec["persons"]), f"frame at {k} ns"


def test_as_stored_is_what_the_files_hold(clear_air: object) -> None:
    """The reference of the test above is not the files themselves: it is built from the recording."""
    fv = _mcap_16uc1()
    session = smoke_on(clear_air, "medium", FamilySmoke(), 0)
    stored = as_stored(session, fv)
    a, b = session.thermal[0].temperature_c, stored.thermal[0].temperature_c
    assert float(abs(a - b).max()) <= 0.005 + 1e-5  # centikelvin counts: within half a count (float32)
    assert (a != b).any()
    s = session.scans[0]
    assert stored.scans[0].angle_min == pytest.approx(s.angle_min, abs=1e-6)
    assert stored.scans[0].angle_min != s.angle_min  # float32, as a LaserScan message holds it
