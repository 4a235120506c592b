"""Property tests: Bland–Altman agreement (evaluation.agreement) and the ``agreement`` command on columns
with NaN, ±Inf, huge values, constant or too few pairs: a finite summary or the documented InputError.
Simulated numbers (drawn here)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from robust_common import PROPERTY, all_finite
from robust_sessions import assert_clean_failure, run_cli

from lasertherm.errors import LaserthermError
from lasertherm.evaluation.agreement import bland_altman

VALUES = st.one_of(
    st.floats(-20.0, 20.0),
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 1e300, -1e300, 1e-300, 5e-324]),
)


@PROPERTY
@given(st.lists(st.tuples(VALUES, VALUES), min_size=0, max_size=40))
def test_bland_altman_is_finite_or_input_error(pairs: list[tuple[float, float]]) -> None:
    ref = [p[0] for p in pairs]
    mea = [p[1] for p in pairs]
    try:
        a = bland_altman(ref, mea)
    except LaserthermError:
        return
    d = a.to_dict()
    scalars = [d[k] for k in ("bias", "sd", "loa_low", "loa_high", "rmse", "max_abs")]
    assert all_finite(*scalars, a.bias_ci, a.loa_low_ci, a.loa_high_ci)
    for b in a.bands:
        assert all_finite(b.bias, b.sd, b.mean_abs, b.max_abs)


def test_constant_differences_have_zero_spread() -> None:
    a = bland_altman([1.0, 2.0, 3.0, 4.0], [1.5, 2.5, 3.5, 4.5])
    assert a.bias == pytest.approx(0.5)
    assert a.sd == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(
    ("csv", "expect"),
    [
        ("ref,mea\n1,1\n", "at least 3"),
        ("ref,mea\n1,x\n2,2\n3,3\n", "not a number"),
        ("a,b\n1,1\n", "not in|columns present"),
        ("ref,mea\nnan,1\ninf,2\n3,-inf\n", "at least 3"),
    ],
)
def test_agreement_command_bad_columns(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], csv: str, expect: str
) -> None:
    p = tmp_path / "m.csv"
    p.write_text(csv)
    before = {"m.csv"}
    rc, _o, err = run_cli(
        capsys, "agreement", p, "--reference", "ref", "--measured", "mea", "--json", tmp_path / "a.json"
    )
    assert_clean_failure(rc, err, "agreement", expect, tmp_path, before)


def test_agreement_json_never_holds_nan(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    rng = np.random.default_rng(1)
    ref = rng.uniform(0.5, 10, 50)
    mea = ref + rng.normal(0, 0.02, 50)
    mea[::7] = np.nan
    lines = ["ref,mea"] + [f"{r},{m}" for r, m in zip(ref, mea, strict=True)]
    p = tmp_path / "m.csv"
    p.write_text("\n".join(lines) + "\n")
    out = tmp_path / "a.json"
    rc, _o, err = run_cli(capsys, "agreement", p, "--reference", "ref", "--measured", "mea", "--json", out)
    assert rc == 0, err
    json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f"{c} in the JSON output"))
