"""``calibrate-intrinsics`` on a bag cut off at 55 % (issue 17): it calibrates from the frames that were
read, or fails cleanly, and in both cases prints the damage warning the other commands print. Simulated
heated circle-grid recording (lasertherm.sim)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from robust_sessions import copy_bag, files_in, run_cli, truncate

from lasertherm.io.bags import open_bag

Capsys = pytest.CaptureFixture[str]


def _argv(bag: Path, out: Path) -> list[object]:
    return [
        "calibrate-intrinsics", bag, "--pattern", "circles", "--rows", "4", "--cols", "5",
        "--spacing", "0.04", "-q", "-o", out,
    ]  # fmt: skip


def test_cut_bag_prints_the_damage_warning(sim: Any, tmp_path: Path, capsys: Capsys) -> None:
    rc, _o, err = run_cli(capsys, *_argv(sim.intrinsics_bag, tmp_path / "whole.yaml"))
    assert rc == 0, err
    assert "warning" not in err and "damaged" not in err  # an intact bag gives no warning
    bag = copy_bag(sim.intrinsics_bag, tmp_path / "in" / sim.intrinsics_bag.name)
    truncate(bag, 0.55)  # (a cut inside the first chunk leaves nothing to read: a clean refusal)
    with open_bag(bag) as b:
        assert b.damaged  # the cut is one the reader notices (else the test would show nothing)
    before = files_in(tmp_path)
    out = tmp_path / "cut.yaml"
    rc, printed, err = run_cli(capsys, *_argv(bag, out))
    warnings = [ln for ln in err.splitlines() if ln.startswith("warning: ")]
    assert any("damaged" in w for w in warnings), err
    if rc == 0:
        assert out.exists() and "frames read" in printed
    else:  # too few views survived: a one-line error after the warning, no output file
        assert rc == 2 and "Traceback" not in err
        assert err.strip().splitlines()[-1].startswith("lasertherm calibrate-intrinsics: error: ")
        assert files_in(tmp_path) == before
