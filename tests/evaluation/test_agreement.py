"""Bland–Altman statistics and the `agreement` command (synthetic data with known statistics)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lasertherm.cli.main import main
from lasertherm.errors import InputError
from lasertherm.evaluation.agreement import bland_altman


def test_known_values() -> None:
    ref = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    mea = ref + np.array([0.01, -0.01, 0.02, 0.0, 0.03])
    a = bland_altman(ref, mea, bands=(0.0, 2.5, 6.0))
    d = mea - ref
    assert a.bias == pytest.approx(d.mean())
    assert a.sd == pytest.approx(d.std(ddof=1))
    assert a.loa_high == pytest.approx(d.mean() + 1.959964 * d.std(ddof=1), rel=1e-6)
    # t(0.975, 4) = 2.776
    assert a.bias_ci[1] - a.bias == pytest.approx(2.776445 * d.std(ddof=1) / np.sqrt(5), rel=1e-5)
    assert [b.n for b in a.bands] == [2, 3]


def test_coverage_of_limits_on_large_sample() -> None:
    rng = np.random.default_rng(3)
    ref = rng.uniform(0.5, 10, 20000)
    mea = ref + 0.004 + rng.normal(0, 0.01, ref.size)
    a = bland_altman(ref, mea)
    assert a.bias == pytest.approx(0.004, abs=3e-4)
    assert a.sd == pytest.approx(0.01, rel=0.03)
    inside = np.mean((mea - ref >= a.loa_low) & (mea - ref <= a.loa_high))
    assert inside == pytest.approx(0.95, abs=0.01)


def test_nan_pairs_dropped_and_too_few_rejected() -> None:
    a = bland_altman([1, 2, np.nan, 4], [1.1, 2.1, 3.0, 4.1])
    assert a.n == 3
    with pytest.raises(InputError, match="at least 3"):
        bland_altman([1, 2], [1, 2])
    with pytest.raises(InputError, match="values"):
        bland_altman([1, 2, 3], [1, 2])


def test_cli_writes_json_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rng = np.random.default_rng(0)
    ref = rng.uniform(0.6, 10, 50)
    csv = tmp_path / "m.csv"
    lines = ["truth,fused"] + [f"{r:.4f},{r + rng.normal(0, 0.01):.4f}" for r in ref]
    csv.write_text("\n".join(lines) + "\n")
    rc = main(
        [
            "agreement",
            str(csv),
            "--reference",
            "truth",
            "--measured",
            "fused",
            "--plot",
            str(tmp_path / "ba.png"),
            "--json",
            str(tmp_path / "ba.json"),
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    summary = json.loads((tmp_path / "ba.json").read_text())
    assert f"{summary['bias'] * 100:+.2f}" in out
    assert summary["n"] == 50
    assert (tmp_path / "ba.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_missing_column_is_one_line_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv = tmp_path / "m.csv"
    csv.write_text("a,b\n1,2\n")
    assert main(["agreement", str(csv), "--reference", "truth", "--measured", "b"]) == 2
    err = capsys.readouterr().err.strip()
    assert "columns present: a, b" in err
    assert len(err.splitlines()) == 1


@pytest.mark.parametrize(
    ("extra", "content", "match"),
    [
        (["--bands", "1,x"], b"truth,fused\n1,1\n2,2\n3,3\n", "--bands takes comma-separated numbers"),
        (["--bands", "3,1"], b"truth,fused\n1,1\n2,2\n3,3\n", "increasing"),
        ([], b"truth,fused\n1,1\n2,\xff\n3,3\n", "holds 'ÿ', not a number"),  # read as Latin-1
        ([], b"truth,fused\n1,1\n2,abc\n3,3\n", "not a number"),
    ],
)
def test_cli_bad_csv_and_bands(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], content: bytes, match: str
) -> None:
    csv = tmp_path / "m.csv"
    csv.write_bytes(content)
    assert main(["agreement", str(csv), "--reference", "truth", "--measured", "fused", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err
    assert len(err.splitlines()) == 1


def test_limit_confidence_interval_matches_bland_altman_1999() -> None:
    # n = 10, s = 1, bias 0: each limit's CI half width is t(0.975, 9) * sqrt(1/10 + 1.96^2/18)
    d = np.array([-1.5, -1.0, -0.5, -0.2, 0.0, 0.0, 0.2, 0.5, 1.0, 1.5])
    d = d / d.std(ddof=1)
    a = bland_altman(np.zeros(10), d)
    half = a.loa_high_ci[1] - a.loa_high
    assert half == pytest.approx(2.262157 * np.sqrt(0.1 + 1.959964**2 / 18), rel=1e-5)
    assert a.loa_low - a.loa_low_ci[0] == pytest.approx(half)
