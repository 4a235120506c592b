"""Number options and the agreement command's inputs: every number option refuses NaN, ±Inf and values out
of its range with one argparse line (lasertherm.cli.options.number, the one shared type); agreement
refuses band edges that are not finite, reads CSVs with a byte-order mark or in Latin-1, writes strict JSON
and the plot in the format its name asks for. Small files made here (no shared data)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from robust_sessions import assert_clean_failure, files_in, run_cli

from lasertherm.cli.main import build_parser

Capsys = pytest.CaptureFixture[str]

FUSE = ["fuse", "b.bag", "--extrinsics", "e.yaml", "-o", "d.jsonl"]
SIM = ["simulate", "fusion", "{out}", "--quiet"]
INTR = ["calibrate-intrinsics", "b.bag", "--pattern", "circles", "--rows", "4", "--cols", "5", "--spacing"]

BAD_NUMBERS = [
    ([*FUSE, "--tolerance-ms", "nan"], "fuse", "--tolerance-ms: must be a finite number"),
    ([*FUSE, "--tolerance-ms", "inf"], "fuse", "--tolerance-ms: must be a finite number"),
    ([*FUSE, "--tolerance-ms", "-5"], "fuse", "--tolerance-ms: must be >= 0"),
    ([*FUSE, "--window", "nan"], "fuse", "--window: must be a finite number"),
    ([*FUSE, "--window", "-1"], "fuse", "--window: must be >= 0"),
    ([*FUSE, "--band", "28,nan"], "fuse", "--band must be finite numbers"),
    ([*FUSE, "--band=-inf,38"], "fuse", "--band must be finite numbers"),
    ([*SIM, "--range-sigma", "inf"], "simulate", "--range-sigma: must be a finite number"),
    ([*SIM, "--range-sigma", "-1"], "simulate", "--range-sigma: must be >= 0"),
    ([*SIM, "--hinge-gap", "-1"], "simulate", "--hinge-gap: must be >= 0"),
    ([*SIM, "--noir-rate", "nan"], "simulate", "--noir-rate: must be a finite number"),
    ([*SIM, "--thermal-rate", "1e5"], "simulate", "--thermal-rate: must be > 0 Hz and <= 60 Hz"),
    ([*SIM, "--seed", "-1"], "simulate", "--seed: must be >= 0"),
    ([*SIM, "--seed", "1.5"], "simulate", "--seed: must be a whole number"),
    (
        ["simulate", "extrinsics", "{out}", "--poses", "1000000"],
        "simulate",
        "--poses: must be >= 1 and <= 200",
    ),
    (
        ["solve-pnp", "p.csv", "--camera", "c.yaml", "-o", "e.yaml", "--ransac-px", "nan"],
        "solve-pnp",
        "finite",
    ),
    (
        ["solve-pnp", "p.csv", "--camera", "c.yaml", "-o", "e.yaml", "--ransac-px", "0"],
        "solve-pnp",
        "positive finite",
    ),
    ([*INTR, "nan", "-o", "c.yaml"], "calibrate-intrinsics", "--spacing: must be a finite number"),
    ([*INTR, "0", "-o", "c.yaml"], "calibrate-intrinsics", "--spacing: must be > 0"),
    (
        [*INTR, "0.04", "-o", "c.yaml", "--max-views", "0"],
        "calibrate-intrinsics",
        "--max-views: must be >= 1",
    ),
    (["export-tf", "e.yaml", "--decimals", "100"], "export-tf", "--decimals: must be >= 0 and <= 17"),
    (["demo", "{out}", "--seed", "nan"], "demo", "--seed: must be a whole number"),
]


@pytest.mark.parametrize(
    ("argv", "command", "expect"), BAD_NUMBERS, ids=[" ".join(c[0][-2:]) for c in BAD_NUMBERS]
)
def test_bad_number_is_one_argparse_line(
    tmp_path: Path, capsys: Capsys, argv: list[str], command: str, expect: str
) -> None:
    rc, _o, err = run_cli(capsys, *(a.format(out=tmp_path / "out") for a in argv))
    assert rc == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err  # no usage block: one line that says where the usage is
    assert lines[0].startswith(f"lasertherm {command}: error: argument "), err
    assert expect in lines[0], err
    assert not (tmp_path / "out").exists()


def test_every_number_option_uses_the_shared_check() -> None:
    parser = build_parser()
    seen = 0
    for action in parser._actions:
        for sub in getattr(action, "choices", None) or {}:
            for a in action.choices[sub]._actions:
                assert a.type not in (float, int), f"{sub} {a.option_strings}: plain {a.type}"
                if getattr(a.type, "_lasertherm_number", False):
                    seen += 1
                    for bad in ("nan", "inf", "-inf", "1e999"):
                        with pytest.raises(Exception, match=r"finite|whole number"):
                            a.type(bad)
    assert seen >= 15


def _csv(tmp_path: Path, name: str, data: bytes) -> Path:
    p = tmp_path / name
    p.write_bytes(data)
    return p


ROWS = "1,1.01\n2,2.02\n3,2.97\n4,4.1\n5,4.96\n"


@pytest.mark.parametrize(
    ("name", "data", "ref"),
    [
        ("bom.csv", b"\xef\xbb\xbfref,mea\n" + ROWS.encode(), "ref"),  # UTF-8 with BOM (Excel)
        ("latin1.csv", "réf,mea\n".encode("latin-1") + ROWS.encode(), "réf"),  # Latin-1 header
        ("crlf.csv", ("ref,mea\n" + ROWS).replace("\n", "\r\n").encode(), "ref"),
    ],
)
def test_agreement_reads_bom_latin1_crlf(
    tmp_path: Path, capsys: Capsys, name: str, data: bytes, ref: str
) -> None:
    csv = _csv(tmp_path, name, data)
    out = tmp_path / "a.json"
    rc, _o, err = run_cli(capsys, "agreement", csv, "--reference", ref, "--measured", "mea", "--json", out)
    assert rc == 0, err
    summary = json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    assert summary["n"] == 5


def test_agreement_utf16_is_one_line(tmp_path: Path, capsys: Capsys) -> None:
    csv = _csv(tmp_path, "u16.csv", ("ref,mea\n" + ROWS).encode("utf-16"))
    rc, _o, err = run_cli(capsys, "agreement", csv, "--reference", "ref", "--measured", "mea")
    assert_clean_failure(rc, err, "agreement", "NUL bytes.*UTF-8", tmp_path, files_in(tmp_path))


@pytest.mark.parametrize("bands", ["0,inf", "0,nan,5", "0,1e999", "nan"])
def test_agreement_bands_must_be_finite(tmp_path: Path, capsys: Capsys, bands: str) -> None:
    csv = _csv(tmp_path, "m.csv", ("ref,mea\n" + ROWS).encode())
    before = files_in(tmp_path)
    rc, _o, err = run_cli(
        capsys,
        "agreement",
        csv,
        "--reference",
        "ref",
        "--measured",
        "mea",
        "--bands",
        bands,
        "--json",
        tmp_path / "a.json",
    )
    assert_clean_failure(rc, err, "agreement", "--bands must be finite numbers", tmp_path, before)


@pytest.mark.parametrize(("suffix", "magic"), [(".pdf", b"%PDF"), (".svg", b"<?xml"), (".png", b"\x89PNG")])
def test_agreement_plot_format_follows_the_name(
    tmp_path: Path, capsys: Capsys, suffix: str, magic: bytes
) -> None:
    csv = _csv(tmp_path, "m.csv", ("ref,mea\n" + ROWS).encode())
    plot = tmp_path / f"ba{suffix}"
    rc, _o, err = run_cli(capsys, "agreement", csv, "--reference", "ref", "--measured", "mea", "--plot", plot)
    assert rc == 0, err
    assert plot.read_bytes().startswith(magic)


def test_agreement_plot_unknown_format_refused_before_work(tmp_path: Path, capsys: Capsys) -> None:
    csv = _csv(tmp_path, "m.csv", ("ref,mea\n" + ROWS).encode())
    before = files_in(tmp_path)
    rc, _o, err = run_cli(
        capsys, "agreement", csv, "--reference", "ref", "--measured", "mea", "--plot", tmp_path / "ba.docx"
    )
    assert_clean_failure(rc, err, "agreement", r"\.docx is not a picture format", tmp_path, before)
