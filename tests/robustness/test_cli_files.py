"""The command line's outputs and operating-system errors: an output that is an input (every command),
impossible output paths (a folder, a file as folder, a name over 255 bytes, no write permission, a full
device, --report naming a file, simulate OUT_DIR a file or a foreign folder), unreadable inputs, non-UTF-8
paths, fuse committing its outputs together and owning its overlay folder. Each refusal is one line with
exit status 2 and leaves the input untouched. Simulated sessions (robust_sessions) and small files made
here."""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from robust_sessions import assert_clean_failure, files_in, run_cli

Capsys = pytest.CaptureFixture[str]


def _fuse(sim: Any, out: Path, *extra: object, bag: Path | None = None) -> list[object]:
    return [
        "fuse",
        bag or sim.fusion_bags["bag"],
        "--camera",
        sim.thermal_yaml,
        "--extrinsics",
        sim.truth_extrinsics,
        "-o",
        out,
        *extra,
    ]


def _copies(sim: Any, tmp_path: Path) -> dict[str, Path]:
    """Inputs copied next to the test (an accidental overwrite must not hit the shared session)."""
    d = {
        "bag": tmp_path / "rec.bag",
        "camera": tmp_path / "thermal.yaml",
        "target": tmp_path / "target.yaml",
        "ext": tmp_path / "ext.yaml",
        "pairs": tmp_path / "pairs.csv",
        "csv": tmp_path / "m.csv",
    }
    shutil.copy(sim.fusion_bags["bag"], d["bag"])
    shutil.copy(sim.thermal_yaml, d["camera"])
    shutil.copy(sim.target_yaml, d["target"])
    shutil.copy(sim.truth_extrinsics, d["ext"])
    d["pairs"].write_text("x,y,u,v\n1,0,190,144\n2,0.5,100,140\n2,-0.5,280,140\n3,0.1,170,150\n")
    d["csv"].write_text("ref,mea\n1,1.01\n2,2.02\n3,2.97\n4,4.1\n")
    return d


CASES = {
    "fuse -o BAG": lambda c: [
        "fuse",
        c["bag"],
        "--camera",
        c["camera"],
        "--extrinsics",
        c["ext"],
        "-o",
        c["bag"],
    ],
    "fuse -o CAMERA": lambda c: [
        "fuse",
        c["bag"],
        "--camera",
        c["camera"],
        "--extrinsics",
        c["ext"],
        "-o",
        c["camera"],
    ],
    "fuse --mcap EXTRINSICS": lambda c: [
        "fuse",
        c["bag"],
        "--camera",
        c["camera"],
        "--extrinsics",
        c["ext"],
        "-o",
        c["bag"].parent / "d.jsonl",
        "--mcap",
        c["ext"],
    ],
    "calibrate-extrinsics -o TARGET": lambda c: [
        "calibrate-extrinsics",
        c["bag"],
        "--camera",
        c["camera"],
        "--target",
        c["target"],
        "-o",
        c["target"],
    ],
    "calibrate-intrinsics -o BAG": lambda c: [
        "calibrate-intrinsics",
        c["bag"],
        "--pattern",
        "circles",
        "--rows",
        "4",
        "--cols",
        "5",
        "--spacing",
        "0.04",
        "-o",
        c["bag"],
    ],
    "solve-pnp -o PAIRS": lambda c: ["solve-pnp", c["pairs"], "--camera", c["camera"], "-o", c["pairs"]],
    "agreement --json CSV": lambda c: [
        "agreement",
        c["csv"],
        "--reference",
        "ref",
        "--measured",
        "mea",
        "--json",
        c["csv"],
    ],
    "export-tf -o EXTRINSICS": lambda c: ["export-tf", c["ext"], "-o", c["ext"]],
}


@pytest.mark.parametrize("case", list(CASES))
def test_output_that_is_an_input_is_refused(sim: Any, tmp_path: Path, capsys: Capsys, case: str) -> None:
    c = _copies(sim, tmp_path)
    before = {k: p.read_bytes() for k, p in c.items()}
    listing = files_in(tmp_path)
    argv = CASES[case](c)
    rc, _o, err = run_cli(capsys, *argv)
    assert_clean_failure(rc, err, str(argv[0]), "is the input", tmp_path, listing)
    assert {k: p.read_bytes() for k, p in c.items()} == before


def test_output_that_is_an_input_through_a_symlink(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    c = _copies(sim, tmp_path)
    link = tmp_path / "out.jsonl"
    link.symlink_to(c["bag"])
    data = c["bag"].read_bytes()
    rc, _o, err = run_cli(capsys, *_fuse(sim, link, bag=c["bag"]))
    assert_clean_failure(rc, err, "fuse", "is the input", tmp_path, files_in(tmp_path))
    assert c["bag"].read_bytes() == data


@contextlib.contextmanager
def _unprivileged() -> Iterator[None]:
    """Run the block as user nobody when we are root (root ignores file permissions)."""
    if os.geteuid() != 0:
        yield
        return
    os.setegid(65534)
    os.seteuid(65534)
    try:
        yield
    finally:
        os.seteuid(0)
        os.setegid(0)


@pytest.fixture
def world_dir() -> Iterator[Path]:
    """A folder user nobody can reach (pytest's tmp_path is root-only when we run as root)."""
    d = Path(tempfile.mkdtemp(prefix="lasertherm-robust-"))
    d.chmod(0o777)
    yield d
    shutil.rmtree(d, ignore_errors=True)


def _export_tf_inputs(sim: Any, folder: Path) -> Path:
    ext = folder / "ext.yaml"
    shutil.copy(sim.truth_extrinsics, ext)
    ext.chmod(0o644)
    return ext


def test_no_write_permission_and_unreadable_input(sim: Any, world_dir: Path, capsys: Capsys) -> None:
    ext = _export_tf_inputs(sim, world_dir)
    ro = world_dir / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    secret = world_dir / "secret.yaml"
    shutil.copy(ext, secret)
    secret.chmod(0o000)
    with _unprivileged():
        rc1, _o, err1 = run_cli(capsys, "export-tf", ext, "-o", ro / "tf.txt")
        rc2, _o, err2 = run_cli(capsys, "export-tf", secret)
        rc3, _o, err3 = run_cli(capsys, "export-tf", ext, "-o", ro / "sub" / "tf.txt")
    assert_clean_failure(
        rc1, err1, "export-tf", r"ro/tf.txt.*Permission denied", world_dir, files_in(world_dir)
    )
    listing = files_in(world_dir)
    assert_clean_failure(rc2, err2, "export-tf", r"secret.yaml.*permission denied", world_dir, listing)
    assert_clean_failure(rc3, err3, "export-tf", r"Permission denied", world_dir, listing)


def test_impossible_output_paths(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    ext = _export_tf_inputs(sim, tmp_path)
    (tmp_path / "afile").write_text("x")
    (tmp_path / "adir").mkdir()
    cases = {
        "a folder": (tmp_path / "adir", "is a folder"),
        "a file as folder": (tmp_path / "afile" / "tf.txt", "Not a directory|cannot write"),
        "name over 255 bytes": (tmp_path / ("x" * 300 + ".txt"), "File name too long.*255 bytes"),
        "a full device": (Path("/dev/full"), "'/dev/full'.*No space left"),
    }
    for name, (out, expect) in cases.items():
        before = files_in(tmp_path)
        rc, _o, err = run_cli(capsys, "export-tf", ext, "-o", out)
        assert_clean_failure(rc, err, "export-tf", expect, tmp_path, before), name


def test_non_utf8_paths(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    ext = _export_tf_inputs(sim, tmp_path)
    out = Path(os.fsdecode(bytes(tmp_path) + b"/tf-\xff\xfe.txt"))  # a Latin-1 name on a UTF-8 system
    rc, _stdout, err = run_cli(capsys, "export-tf", ext, "-o", out)
    assert rc == 0, err
    assert os.path.exists(bytes(tmp_path) + b"/tf-\xff\xfe.txt")
    missing = Path(os.fsdecode(bytes(tmp_path) + b"/n\xe4h.yaml"))
    rc, _o, err = run_cli(capsys, "export-tf", missing)
    assert_clean_failure(rc, err, "export-tf", r"does not exist", tmp_path, files_in(tmp_path))
    assert "\\udce4" in err or "\\xe4" in err  # escaped, not a UnicodeEncodeError traceback


def test_report_naming_a_file(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    report = tmp_path / "report.txt"
    report.write_text("mine\n")
    out = tmp_path / "e.yaml"
    before = files_in(tmp_path)
    argv = ["calibrate-extrinsics", sim.ext_bag, "--camera", sim.thermal_yaml, "--target", sim.target_yaml]
    rc, _o, err = run_cli(capsys, *argv, "-o", out, "--report", report)
    assert_clean_failure(rc, err, "calibrate-extrinsics", "exists and is not a folder", tmp_path, before)
    assert report.read_text() == "mine\n"


def test_simulate_out_dir_file_or_foreign_folder(tmp_path: Path, capsys: Capsys) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    rc, _o, err = run_cli(capsys, "simulate", "extrinsics", afile, "--poses", "3", "--quiet")
    assert_clean_failure(rc, err, "simulate", "not a folder", tmp_path, files_in(tmp_path))
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thermal.yaml").write_text("my own camera file\n")
    (mine / "truth.yaml").write_text("my own notes\n")
    before = files_in(tmp_path)
    rc, _o, err = run_cli(capsys, "simulate", "extrinsics", mine, "--poses", "3", "--quiet")
    assert_clean_failure(
        rc, err, "simulate", "not empty and was not made by lasertherm simulate", tmp_path, before
    )
    assert (mine / "thermal.yaml").read_text() == "my own camera file\n"


def test_fuse_commits_all_outputs_or_none(
    sim: Any, tmp_path: Path, capsys: Capsys, monkeypatch: pytest.MonkeyPatch
) -> None:
    out, ov, mcap = tmp_path / "d.jsonl", tmp_path / "ov", tmp_path / "f.mcap"
    rc, _o, err = run_cli(capsys, *_fuse(sim, out, "--overlay-dir", ov, "--mcap", mcap, bag=sim.empty_bag))
    assert rc == 0, err
    first = {p: p.read_bytes() for p in [out, mcap, *sorted(ov.iterdir())]}
    assert len(first) > 3

    from lasertherm.io import mcap_out

    def broken_close(self: Any) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(mcap))

    monkeypatch.setattr(mcap_out.FusionMcapWriter, "close", broken_close)
    before = files_in(tmp_path)
    rc, _o, err = run_cli(
        capsys, *_fuse(sim, out, "--overlay-dir", ov, "--mcap", mcap, "--window", "2", bag=sim.empty_bag)
    )
    assert_clean_failure(rc, err, "fuse", "No space left", tmp_path, before)
    assert files_in(tmp_path) == before
    assert {p: p.read_bytes() for p in first} == first  # the JSONL was not committed alone


def test_fuse_owns_its_overlay_folder(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    out, ov = tmp_path / "d.jsonl", tmp_path / "ov"
    rc, _o, err = run_cli(capsys, *_fuse(sim, out, "--overlay-dir", ov))
    assert rc == 0, err
    n_long = len(list(ov.glob("*.png")))
    short = sim.empty_bag  # a shorter recording: fewer overlays
    rc, _o, err = run_cli(capsys, *_fuse(sim, out, "--overlay-dir", ov, bag=short))
    assert rc == 0, err
    n_short = len(list(ov.glob("*.png")))
    assert 0 < n_short < n_long  # replaced whole: no stale overlays of the first run
    assert len(out.read_text().splitlines()) == n_short
    mine = tmp_path / "photos"
    mine.mkdir()
    (mine / "holiday.png").write_bytes(b"mine")
    before = files_in(tmp_path)
    rc, _o, err = run_cli(capsys, *_fuse(sim, tmp_path / "e.jsonl", "--overlay-dir", mine))
    assert_clean_failure(rc, err, "fuse", "not empty and was not made by lasertherm", tmp_path, before)
    assert (mine / "holiday.png").read_bytes() == b"mine"


def test_output_mode_is_kept_read_only_needs_force(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    ext = _export_tf_inputs(sim, tmp_path)
    out = tmp_path / "tf.txt"
    out.write_text("old\n")
    out.chmod(0o600)
    assert run_cli(capsys, "export-tf", ext, "-o", out)[0] == 0
    assert stat.S_IMODE(out.stat().st_mode) == 0o600 and out.read_text() != "old\n"
    out.chmod(0o444)
    text = out.read_text()
    rc, _o, err = run_cli(capsys, "export-tf", ext, "--decimals", "3", "-o", out)
    assert_clean_failure(rc, err, "export-tf", "read-only.*--force", tmp_path, files_in(tmp_path))
    assert out.read_text() == text
    rc, _o, err = run_cli(capsys, "export-tf", ext, "--decimals", "3", "-o", out, "--force")
    assert rc == 0, err
    assert out.read_text() != text and stat.S_IMODE(out.stat().st_mode) == 0o444
