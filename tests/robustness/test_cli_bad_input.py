"""The command line on bad input: missing files, truncated and corrupted bags of the three kinds, missing
topics, unknown encodings, a camera file of another size, a target never found, too few or degenerate
still poses, real office scans without a target (CARMEN), a thermal stream without a person. Each failure
is one line on stderr and exit status 2, and leaves no output file behind; ``fuse`` on a truncated bag
keeps every frame it can fuse. Simulated sessions (lasertherm.sim) and real CARMEN scans (shared/)."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from robust_sessions import (
    assert_clean_failure,
    assert_no_nan_in,
    carmen_bag,
    copy_bag,
    extrinsics_session,
    files_in,
    run_cli,
    storage_file,
    truncate,
)

from realdata import real_data

Capsys = pytest.CaptureFixture[str]


def _ce(sim: Any, bag: Path, out: Path, *extra: object) -> list[object]:
    return [
        "calibrate-extrinsics",
        bag,
        "--camera",
        sim.thermal_yaml,
        "--target",
        sim.target_yaml,
        "-o",
        out,
        *extra,
    ]


def _fuse(sim: Any, bag: Path, out: Path, *extra: object) -> list[object]:
    return [
        "fuse",
        bag,
        "--camera",
        sim.thermal_yaml,
        "--extrinsics",
        sim.truth_extrinsics,
        "-o",
        out,
        *extra,
    ]


# ---- missing and unreadable files ------------------------------------------------------------------


def test_missing_files(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    none = tmp_path / "none.bag"
    out = tmp_path / "out.yaml"
    cases: list[tuple[str, list[object], str]] = [
        ("calibrate-extrinsics", _ce(sim, none, out), "does not exist"),
        ("fuse", _fuse(sim, none, tmp_path / "d.jsonl"), "does not exist"),
        ("info", ["info", none], "does not exist"),
        (
            "calibrate-intrinsics",
            [
                "calibrate-intrinsics",
                none,
                "--pattern",
                "circles",
                "--rows",
                "4",
                "--cols",
                "5",
                "--spacing",
                "0.04",
                "-o",
                out,
                "-q",
            ],
            "does not exist|no images",
        ),
        (
            "solve-pnp",
            ["solve-pnp", tmp_path / "none.csv", "--camera", sim.thermal_yaml, "-o", out],
            "not exist",
        ),
        (
            "calibrate-extrinsics",
            [
                "calibrate-extrinsics",
                sim.ext_bag,
                "--camera",
                tmp_path / "none.yaml",
                "--target",
                sim.target_yaml,
                "-o",
                out,
            ],
            "does not exist",
        ),
        (
            "calibrate-extrinsics",
            [
                "calibrate-extrinsics",
                sim.ext_bag,
                "--camera",
                sim.thermal_yaml,
                "--target",
                tmp_path / "none.yaml",
                "-o",
                out,
            ],
            "does not exist",
        ),
        (
            "fuse",
            [
                "fuse",
                sim.fusion_bags["bag"],
                "--camera",
                sim.thermal_yaml,
                "--extrinsics",
                tmp_path / "n.yaml",
                "-o",
                tmp_path / "d.jsonl",
            ],
            "does not exist",
        ),
    ]
    for command, argv, expect in cases:
        rc, _out, err = run_cli(capsys, *argv)
        assert_clean_failure(rc, err, command, expect, tmp_path)


@pytest.mark.parametrize("kind", ["bag", "db3", "mcap"])
def test_corrupted_bag_is_one_line(sim: Any, tmp_path: Path, capsys: Capsys, kind: str) -> None:
    """A file of garbage under a bag's name: 'cannot read bag'."""
    bag = copy_bag(sim.fusion_bags[kind], tmp_path / "in" / sim.fusion_bags[kind].name)
    f = storage_file(bag)
    f.write_bytes(bytes((i * 131 + 7) % 256 for i in range(50_000)))
    before = files_in(tmp_path)
    out = tmp_path / "d.jsonl"
    rc, _o, err = run_cli(capsys, *_fuse(sim, bag, out))
    assert_clean_failure(rc, err, "fuse", "cannot read bag", tmp_path, before)
    rc, _o, err = run_cli(capsys, *_ce(sim, bag, tmp_path / "e.yaml"))
    assert_clean_failure(rc, err, "calibrate-extrinsics", "cannot read bag", tmp_path, before)


def test_missing_topic_lists_the_topics_present(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    rc, _o, err = run_cli(capsys, *_ce(sim, sim.ext_bag, tmp_path / "e.yaml", "--scan-topic", "/front/scan"))
    line = assert_clean_failure(rc, err, "calibrate-extrinsics", "/front/scan", tmp_path)
    assert "/scan" in line.split("present", 1)[1]
    assert "/thermal/image_raw" in line
    rc, _o, err = run_cli(
        capsys, *_fuse(sim, sim.fusion_bags["mcap"], tmp_path / "d.jsonl", "--thermal-topic", "/x")
    )
    line = assert_clean_failure(rc, err, "fuse", "topics present", tmp_path)
    assert "/thermal/image_raw" in line
    rc, _o, err = run_cli(
        capsys, *_fuse(sim, sim.fusion_bags["db3"], tmp_path / "d.jsonl", "--thermal-topic", "/scan")
    )
    assert_clean_failure(rc, err, "fuse", "LaserScan", tmp_path)


@pytest.mark.parametrize("encoding", ["yuv422", "bgr8"])
def test_unknown_or_non_thermal_encoding(sim: Any, tmp_path: Path, capsys: Capsys, encoding: str) -> None:
    bag = carmen_bag(
        tmp_path / "in" / "enc.bag",
        real_data("carmen/aces-corrected.log.gz"),
        5,
        np.full((288, 382), 21.0, np.float32),
        encoding,
    )
    before = files_in(tmp_path)
    rc, _o, err = run_cli(capsys, *_fuse(sim, bag, tmp_path / "d.jsonl"))
    assert_clean_failure(rc, err, "fuse", encoding, tmp_path, before)
    rc, _o, err = run_cli(capsys, *_ce(sim, bag, tmp_path / "e.yaml"))
    assert_clean_failure(rc, err, "calibrate-extrinsics", encoding, tmp_path, before)


def test_camera_file_of_another_size(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    argv = _ce(sim, sim.ext_bag, tmp_path / "e.yaml")
    argv[argv.index(sim.thermal_yaml)] = sim.noir_yaml
    rc, _o, err = run_cli(capsys, *argv)
    assert_clean_failure(rc, err, "calibrate-extrinsics", "640x480.*382x288|382x288.*640x480", tmp_path)
    argv = _fuse(sim, sim.fusion_bags["bag"], tmp_path / "d.jsonl")
    argv[argv.index(sim.thermal_yaml)] = sim.noir_yaml
    rc, _o, err = run_cli(capsys, *argv)
    assert_clean_failure(rc, err, "fuse", "640x480.*382x288|382x288.*640x480", tmp_path)


# ---- calibration that cannot be trusted --------------------------------------------------------------


@pytest.mark.parametrize("kind", ["bag", "db3", "mcap"])
def test_calibrate_truncated_bag_fails_cleanly_or_stays_right(
    sim: Any, tmp_path: Path, capsys: Capsys, kind: str
) -> None:
    """Half a recording: either a clean failure, or a calibration from the poses that survived, with the
    damage reported — and then it must still be right (no plausible but wrong matrix)."""
    import yaml

    from lasertherm.geometry.transforms import RigidTransform

    bag = copy_bag(sim.ext_bags[kind], tmp_path / "in" / sim.ext_bags[kind].name)
    truncate(bag, 0.55)
    before = files_in(tmp_path)
    out = tmp_path / "e.yaml"
    rc, _o, err = run_cli(capsys, *_ce(sim, bag, out))
    if rc != 0:
        assert_clean_failure(rc, err, "calibrate-extrinsics", "pose|target|scan|frame", tmp_path, before)
        return
    assert "damaged" in err
    assert_no_nan_in(out)
    got = RigidTransform.from_matrix(yaml.safe_load(out.read_text())["T_camera_laser"])
    truth = RigidTransform.from_matrix(yaml.safe_load(sim.truth_extrinsics.read_text())["T_camera_laser"])
    assert np.degrees(got.rotation_angle_to(truth)) < 0.5
    assert got.translation_distance_to(truth) < 0.02


def test_target_never_found(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    """A recording of persons walking (no V target) given to calibrate-extrinsics."""
    rc, _o, err = run_cli(capsys, *_ce(sim, sim.fusion_bags["bag"], tmp_path / "e.yaml"))
    assert_clean_failure(rc, err, "calibrate-extrinsics", "target|pose|V", tmp_path)


@pytest.mark.parametrize("n_poses", [1, 2])
def test_one_or_two_still_poses(sim: Any, tmp_path: Path, capsys: Capsys, n_poses: int) -> None:
    bag = extrinsics_session(tmp_path / "in", n_poses=n_poses)
    before = files_in(tmp_path)
    rc, _o, err = run_cli(capsys, *_ce(sim, bag, tmp_path / "e.yaml"))
    assert_clean_failure(rc, err, "calibrate-extrinsics", "pose", tmp_path, before)


def test_degenerate_poses(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    """Every pose at the same orientation: the height of the scan plane on the target is ambiguous (a
    plane cutting the V above its mid-height or as far below gives the same wing lengths)."""
    bag = extrinsics_session(tmp_path / "in", n_poses=4, degenerate=True)
    before = files_in(tmp_path)
    rc, _o, err = run_cli(capsys, *_ce(sim, bag, tmp_path / "e.yaml"))
    assert_clean_failure(
        rc, err, "calibrate-extrinsics", "two different extrinsics equally well.*tilt", tmp_path, before
    )


@pytest.mark.parametrize("log", ["intel", "aces"])
def test_real_office_scans_without_target(sim: Any, tmp_path: Path, capsys: Capsys, log: str) -> None:
    """Real CARMEN scans (no target) with an empty warm room in the thermal stream."""
    rng = np.random.default_rng(0)
    room = (21.0 + rng.normal(0, 0.1, (288, 382))).astype(np.float32)
    bag = carmen_bag(tmp_path / "in" / "office.bag", real_data(f"carmen/{log}-corrected.log.gz"), 60, room)
    before = files_in(tmp_path)
    rc, _o, err = run_cli(capsys, *_ce(sim, bag, tmp_path / "e.yaml"))
    assert_clean_failure(rc, err, "calibrate-extrinsics", "target|pose|V", tmp_path, before)


# ---- fusion --------------------------------------------------------------------------------------------


def _jsonl(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines()]


@pytest.mark.parametrize("kind", ["bag", "db3", "mcap"])
def test_fuse_truncated_bag_keeps_every_frame_it_can(
    sim: Any, tmp_path: Path, capsys: Capsys, kind: str
) -> None:
    full_out = tmp_path / "full.jsonl"
    rc, _o, _e = run_cli(capsys, *_fuse(sim, sim.fusion_bags[kind], full_out))
    assert rc == 0
    full = _jsonl(full_out)
    assert len(full) >= 15
    bag = copy_bag(sim.fusion_bags[kind], tmp_path / "cut" / sim.fusion_bags[kind].name)
    truncate(bag, 0.6)
    out = tmp_path / "cut.jsonl"
    rc, stdout, stderr = run_cli(capsys, *_fuse(sim, bag, out))
    assert rc == 0, stderr
    got = _jsonl(out)
    assert_no_nan_in(out)
    # a prefix of the frames, each fused exactly as from the intact bag; only the last frame may be
    # paired with an earlier scan (its nearest scan lies beyond the cut), still within the tolerance
    assert 0.3 * len(full) <= len(got) < len(full)
    assert got[:-1] == full[: len(got) - 1]
    assert (
        abs(got[-1]["stamp"] - full[len(got) - 1]["stamp"]) <= 0.030
    )  # both within the 15 ms tolerance of the frame
    text = stdout + stderr
    assert "skipped" in text
    assert "damaged" in text


def test_fuse_thermal_stream_without_a_person(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    """An empty room (a radiator): not an error — every frame is written with no person, the hottest
    target is the radiator, and the summary says no person was found."""
    out = tmp_path / "d.jsonl"
    rc, stdout, _e = run_cli(capsys, *_fuse(sim, sim.empty_bag, out))
    assert rc == 0
    rows = _jsonl(out)
    assert len(rows) >= 8
    assert all(r["persons"] == [] for r in rows)
    assert all(r["hottest"] is not None and r["hottest"]["temperature_c"] > 40 for r in rows)
    assert "persons: 0 track(s)" in stdout


@pytest.mark.parametrize("where", ["dir", "file_as_dir"])
def test_unwritable_output_is_one_line(sim: Any, tmp_path: Path, capsys: Capsys, where: str) -> None:
    if where == "dir":
        out = tmp_path / "adir"
        out.mkdir()
    else:
        (tmp_path / "afile").write_text("x")
        out = tmp_path / "afile" / "d.jsonl"
    before = files_in(tmp_path)
    rc, _o, err = run_cli(capsys, *_fuse(sim, sim.fusion_bags["bag"], out))
    assert_clean_failure(rc, err, "fuse", "cannot write|directory|folder", tmp_path, before)


def test_existing_output_survives_a_failed_run(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    out = tmp_path / "e.yaml"
    out.write_text("old: result\n")
    rc, _o, _err = run_cli(capsys, *_ce(sim, sim.fusion_bags["bag"], out))
    assert rc == 2
    assert out.read_text() == "old: result\n"
    assert files_in(tmp_path) == {"e.yaml"}


# ---- intrinsics and solve-pnp ------------------------------------------------------------------------


def test_intrinsics_pattern_never_found(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    rc, _o, err = run_cli(
        capsys,
        "calibrate-intrinsics",
        sim.empty_bag,
        "--pattern",
        "circles",
        "--rows",
        "4",
        "--cols",
        "5",
        "--spacing",
        "0.05",
        "-o",
        tmp_path / "c.yaml",
        "-q",
    )
    assert_clean_failure(rc, err, "calibrate-intrinsics", "not found", tmp_path)


@pytest.mark.parametrize(
    ("csv", "expect"),
    [
        ("a,b\n1,2\n", "column|x"),
        ("x,y,u,v\n", "pairs|point|at least"),
        ("x,y,u,v\n1,0,10,10\n2,0,20,10\n3,0,30,10\n", "pairs|point|at least"),
        ("x,y,u,v\n1,0,10,10\nnan,0,20,10\n3,0,30,10\n4,1,40,12\n5,2,50,9\n", "nan|number|finite|pairs"),
        pytest.param(
            "x,y,u,v\n1,0,10,10\n2,0,20,10\n3,0,30,10\n4,0,40,10\n5,0,50,10\n6,0,60,10\n",
            "collinear|degenerate|line|solvePnP failed",
            id="collinear",
        ),
        ("x,y,u,v\n1,0,ten,10\n", "number"),
        ("x,y,u,v\n" + "1,0,10,10\n" * 5, "NaN|degenerate|same|distinct"),  # one pair five times
        ("x,y,u,v\n1,0,-5000,10\n2,1,9000,10\n3,-1,30,-7000\n4,2,40,10\n5,0,1e9,10\n", "agree"),
    ],
)
def test_solve_pnp_bad_pairs(sim: Any, tmp_path: Path, capsys: Capsys, csv: str, expect: str) -> None:
    p = tmp_path / "pairs.csv"
    p.write_text(csv)
    before = files_in(tmp_path)
    rc, _o, err = run_cli(capsys, "solve-pnp", p, "--camera", sim.thermal_yaml, "-o", tmp_path / "e.yaml")
    assert_clean_failure(rc, err, "solve-pnp", expect, tmp_path, before)


def _ci(source: Path, out: Path, *extra: object) -> list[object]:
    return [
        "calibrate-intrinsics",
        source,
        "--pattern",
        "chessboard",
        "--rows",
        "6",
        "--cols",
        "9",
        "--spacing",
        "0.025",
        "-o",
        out,
        "-q",
        *extra,
    ]


def test_intrinsics_image_folder_faults(tmp_path: Path, capsys: Capsys) -> None:
    """Real chessboard photos (shared/) mixed with a damaged file, an image of another size, an empty
    folder."""
    import cv2

    src = real_data("opencv-chessboard-left")
    imgs = tmp_path / "in" / "imgs"
    imgs.mkdir(parents=True)
    for name in ("left01.jpg", "left02.jpg", "left03.jpg"):
        (imgs / name).write_bytes((src / name).read_bytes())
    (imgs / "left04.jpg").write_bytes((src / "left04.jpg").read_bytes()[:2000])  # cut-off JPEG
    before = files_in(tmp_path)
    out = tmp_path / "c.yaml"
    rc, _o, err = run_cli(capsys, *_ci(imgs, out))
    assert_clean_failure(rc, err, "calibrate-intrinsics", "left04.jpg", tmp_path, before)
    (imgs / "left04.jpg").unlink()
    small = cv2.resize(cv2.imread(str(src / "left05.jpg")), (320, 240))
    cv2.imwrite(str(imgs / "left05.png"), small)
    before = files_in(tmp_path)
    rc, _o, err = run_cli(capsys, *_ci(imgs, out))
    assert_clean_failure(rc, err, "calibrate-intrinsics", "320x240", tmp_path, before)
    empty = tmp_path / "in" / "empty"
    empty.mkdir()
    before = files_in(tmp_path)
    rc, _o, err = run_cli(capsys, *_ci(empty, out))
    assert_clean_failure(rc, err, "calibrate-intrinsics", "no image|image", tmp_path, before)


@pytest.mark.parametrize(
    ("option", "value", "expect"),
    [
        ("--band", "40,30", "band"),
        ("--band", "warm", "band|LOW,HIGH"),
        ("--window", "-1", "window|negative"),
        ("--tolerance-ms", "-5", "tolerance|negative"),
        ("--thermal-encoding", "kelvin", "encoding"),
        ("--thermal-encoding", "0,-100", "scale"),
    ],
)
def test_fuse_bad_options(
    sim: Any, tmp_path: Path, capsys: Capsys, option: str, value: str, expect: str
) -> None:
    rc, _o, err = run_cli(capsys, *_fuse(sim, sim.fusion_bags["bag"], tmp_path / "d.jsonl", option, value))
    assert_clean_failure(rc, err, "fuse", expect, tmp_path)


def test_calibrate_extrinsics_bad_encoding_option(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    rc, _o, err = run_cli(capsys, *_ce(sim, sim.ext_bag, tmp_path / "e.yaml", "--thermal-encoding", "1,2,3"))
    assert_clean_failure(rc, err, "calibrate-extrinsics", "encoding", tmp_path)


@pytest.mark.parametrize("kind", ["bag", "db3", "mcap"])
def test_info_on_truncated_bag_reports_the_damage(
    sim: Any, tmp_path: Path, capsys: Capsys, kind: str
) -> None:
    bag = copy_bag(sim.fusion_bags[kind], tmp_path / "cut" / sim.fusion_bags[kind].name)
    truncate(bag, 0.5)
    rc, out, err = run_cli(capsys, "info", bag)
    assert rc == 0, err
    assert "/scan" in out
    assert "note: bag is damaged" in out


def test_noir_method_without_its_inputs(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    rc, _o, err = run_cli(capsys, *_ce(sim, sim.ext_bag, tmp_path / "e.yaml", "--method", "noir"))
    assert_clean_failure(rc, err, "calibrate-extrinsics", "noir", tmp_path)
    argv = _ce(sim, sim.ext_bag, tmp_path / "e.yaml", "--method", "noir", "--noir-camera", sim.noir_yaml)
    rc, _o, err = run_cli(capsys, *argv)  # the session was recorded without the NoIR camera
    line = assert_clean_failure(rc, err, "calibrate-extrinsics", "/noir/image_raw", tmp_path)
    assert "topics present" in line


def test_fuse_without_camera_file_or_camera_info(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    room = np.full((288, 382), 21.0, np.float32)
    bag = carmen_bag(tmp_path / "in" / "nocam.bag", real_data("carmen/aces-corrected.log.gz"), 5, room)
    before = files_in(tmp_path)
    out = tmp_path / "d.jsonl"
    rc, _o, err = run_cli(capsys, "fuse", bag, "--extrinsics", sim.truth_extrinsics, "-o", out)
    assert_clean_failure(rc, err, "fuse", "--camera", tmp_path, before)


def test_fuse_clocks_an_hour_apart(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    """Thermal header stamps one hour after the scans': nothing can be paired."""
    from robust_sessions import restamped_bag

    tmp_in = tmp_path / "in"
    tmp_in.mkdir()
    bag = restamped_bag(
        sim.fusion_bags["bag"], tmp_in / "off.bag", lambda t: t, lambda t: t + 3_600_000_000_000
    )
    before = files_in(tmp_path)
    rc, _o, err = run_cli(capsys, *_fuse(sim, bag, tmp_path / "d.jsonl"))
    assert_clean_failure(rc, err, "fuse", "paired|tolerance|clock", tmp_path, before)


def test_fuse_header_stamps_all_zero(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    """A driver that leaves header stamps at zero: pairing by header stamp is meaningless."""
    from robust_sessions import restamped_bag

    tmp_in = tmp_path / "in"
    tmp_in.mkdir()
    bag = restamped_bag(sim.fusion_bags["bag"], tmp_in / "zero.bag", lambda t: 0, lambda t: 0)
    before = files_in(tmp_path)
    rc, _o, err = run_cli(capsys, *_fuse(sim, bag, tmp_path / "d.jsonl"))
    assert_clean_failure(rc, err, "fuse", "stamp", tmp_path, before)


def test_intrinsics_too_few_views(tmp_path: Path, capsys: Capsys) -> None:
    """Two board views, three frames each (the duplicates collapse into one view each)."""
    from lasertherm.io.sessions import write_session
    from lasertherm.sim import default_rig, simulate_intrinsics

    s = simulate_intrinsics(default_rig(), n_views=2, frames_per_view=3, seed=4)
    bag = write_session(s, tmp_path / "in").bag
    before = files_in(tmp_path)
    argv = ["calibrate-intrinsics", bag, "--pattern", "circles", "--rows", "4", "--cols", "5"]
    rc, _o, err = run_cli(capsys, *argv, "--spacing", "0.04", "-o", tmp_path / "c.yaml", "-q")
    assert_clean_failure(rc, err, "calibrate-intrinsics", "good views.*need at least", tmp_path, before)


def test_fuse_keeps_the_frames_before_undecodable_ones(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    """The thermal stream turns into an unknown encoding after 8 frames: those 8 are fused and kept, the
    rest are reported as skipped (an unusable stream from its first frame is an error, see above)."""
    from robust_sessions import bag_with_bad_frames

    tmp_in = tmp_path / "in"
    tmp_in.mkdir()
    bag = bag_with_bad_frames(sim.fusion_bags["bag"], tmp_in / "mid.bag", 8)
    full_out = tmp_path / "full.jsonl"
    rc, _o, _e = run_cli(capsys, *_fuse(sim, sim.fusion_bags["bag"], full_out))
    assert rc == 0
    out = tmp_path / "d.jsonl"
    rc, stdout, err = run_cli(capsys, *_fuse(sim, bag, out))
    assert rc == 0, err
    got = _jsonl(out)
    assert got == _jsonl(full_out)[:8]
    assert "frame 9 skipped (image encoding 'yuv422' is not supported" in stdout


@pytest.mark.parametrize(
    ("argv", "command", "expect"),
    [
        (["simulate", "extrinsics", "{out}", "--poses", "0", "--quiet"], "simulate", "--poses: must be >= 1"),
        (["simulate", "fusion", "{out}", "--range-sigma", "-1", "--quiet"], "simulate", "range-sigma"),
        (
            ["simulate", "fusion", "{out}", "--thermal-rate", "0", "--quiet"],
            "simulate",
            "--thermal-rate: must be > 0",
        ),
        (["export-tf", "{bad}"], "export-tf", "not a rigid transform"),
        (["export-tf", "{none}"], "export-tf", "does not exist"),
    ],
)
def test_other_commands_on_bad_input(
    tmp_path: Path, capsys: Capsys, argv: list[str], command: str, expect: str
) -> None:
    (tmp_path / "bad.yaml").write_text("T_camera_laser: [[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\n")
    before = files_in(tmp_path)
    names = {"out": tmp_path / "sim", "bad": tmp_path / "bad.yaml", "none": tmp_path / "none.yaml"}
    rc, _o, err = run_cli(capsys, *(a.format(**names) for a in argv))
    assert_clean_failure(rc, err, command, expect, tmp_path, before)


def test_fuse_wrong_thermal_encoding_is_not_silent(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    """Temperatures far outside anything a thermal camera sees indoors point to a wrong --thermal-encoding;
    the tool must say so (a warning or an error), not report an empty room."""
    out = tmp_path / "d.jsonl"
    rc, _stdout, err = run_cli(
        capsys, *_fuse(sim, sim.fusion_bags["bag"], out, "--thermal-encoding", "lepton-centikelvin")
    )
    assert rc == 0
    assert re.search(
        r"warning: the first thermal frame reads -26\d\.\d °C \(median\); is --thermal-encoding right", err
    )


def test_calibrate_with_wrong_intrinsics_refuses(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    """A camera file of the right size but wrong focal length (+15 %) and no distortion: the residuals do
    not fit together, so no calibration is written."""
    import yaml

    d = yaml.safe_load(sim.thermal_yaml.read_text())
    d["camera_matrix"]["data"][0] *= 1.15
    d["camera_matrix"]["data"][4] *= 1.15
    d["distortion_coefficients"]["data"] = [0.0] * 5
    cam = tmp_path / "in" / "wrong.yaml"
    cam.parent.mkdir()
    cam.write_text(yaml.safe_dump(d))
    argv = _ce(sim, sim.ext_bag, tmp_path / "e.yaml")
    argv[argv.index(sim.thermal_yaml)] = cam
    before = files_in(tmp_path)
    rc, _o, err = run_cli(capsys, *argv)
    assert_clean_failure(
        rc, err, "calibrate-extrinsics", "poorly determined|residual|intrinsic", tmp_path, before
    )


def test_fuse_frame_of_another_size_mid_stream(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    """Frame 9 of 20 is 300x200: the camera file no longer fits, the run stops with the reason and leaves
    neither detections nor overlay pictures."""
    from robust_sessions import bag_with_odd_frame

    tmp_in = tmp_path / "in"
    tmp_in.mkdir()
    bag = bag_with_odd_frame(sim.fusion_bags["bag"], tmp_in / "odd.bag", 9)
    before = files_in(tmp_path)
    argv = _fuse(
        sim, bag, tmp_path / "d.jsonl", "--overlay-dir", tmp_path / "ov", "--mcap", tmp_path / "f.mcap"
    )
    rc, _o, err = run_cli(capsys, *argv)
    left = files_in(tmp_path) - before
    assert left <= {"ov"}, left  # at most the (empty) overlay folder
    assert_clean_failure(rc, err, "fuse", "382x288.*300x200", tmp_path, before | left)


def test_calibrate_with_dead_pixels(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    """A 32FC1 thermal stream with 1 % of its pixels NaN (dead pixels): the calibration works and is right."""
    import yaml
    from robust_sessions import bag_with_dead_pixels

    from lasertherm.geometry.transforms import RigidTransform

    tmp_in = tmp_path / "in"
    tmp_in.mkdir()
    bag = bag_with_dead_pixels(sim.ext_bag, tmp_in / "dead.bag", 0.01)
    out = tmp_path / "e.yaml"
    rc, _o, err = run_cli(capsys, *_ce(sim, bag, out))
    assert rc == 0, err
    got = RigidTransform.from_matrix(yaml.safe_load(out.read_text())["T_camera_laser"])
    truth = RigidTransform.from_matrix(yaml.safe_load(sim.truth_extrinsics.read_text())["T_camera_laser"])
    assert np.degrees(got.rotation_angle_to(truth)) < 0.5
    assert got.translation_distance_to(truth) < 0.02


def test_calibrate_when_only_the_laser_sees_the_target(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    """The laser sees the V at its still poses but the thermal stream shows an empty room (target not
    heated, or a camera looking elsewhere): no calibration."""
    from robust_sessions import bag_with_empty_thermal

    tmp_in = tmp_path / "in"
    tmp_in.mkdir()
    bag = bag_with_empty_thermal(sim.ext_bag, tmp_in / "cold.bag")
    before = files_in(tmp_path)
    rc, _o, err = run_cli(capsys, *_ce(sim, bag, tmp_path / "e.yaml"))
    assert_clean_failure(rc, err, "calibrate-extrinsics", "target|pose", tmp_path, before)
