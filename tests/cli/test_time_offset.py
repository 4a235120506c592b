"""``lasertherm time-offset`` end to end (simulated data: short turning-rig sessions of the simulator)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fusion"))
from turning_sessions import static_session, turning_session

from lasertherm.cli.main import main
from lasertherm.io.files import dump_yaml, load_yaml, write_text_atomic
from lasertherm.io.sessions import write_session
from lasertherm.sim import Session

# turning_sessions caches its sessions in the process: these tests run on one xdist worker (tests/conftest.py)
pytestmark = pytest.mark.shares("turning_sessions")


def _write(session: Session, folder: Path) -> tuple[Path, Path, Path]:
    files = write_session(session, folder)
    extr = folder / "extrinsics.yaml"
    write_text_atomic(extr, dump_yaml({"T_camera_laser": session.truth["T_camera_laser"]}))
    return files.bag, files.thermal_yaml, extr


def test_time_offset_writes_the_delay(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag, cam, extr = _write(turning_session(), tmp_path)
    out = tmp_path / "offset.yaml"
    rc = main(["time-offset", str(bag), "--camera", str(cam), "--extrinsics", str(extr), "-o", str(out)])
    assert rc == 0
    data = load_yaml(out)
    assert data["thermal_latency_s"] == pytest.approx(0.065, abs=0.003)
    assert 0 < data["thermal_latency_sigma_s"] < 0.005
    assert "thermal latency:" in capsys.readouterr().out
    assert np.isfinite(data["peak_turn_deg_s"])


def test_time_offset_refuses_a_static_recording(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag, cam, extr = _write(static_session(), tmp_path)
    out = tmp_path / "offset.yaml"
    rc = main(["time-offset", str(bag), "--camera", str(cam), "--extrinsics", str(extr), "-o", str(out)])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "cannot tell the thermal delay" in err and "turning on the spot" in err
    assert not out.exists()
