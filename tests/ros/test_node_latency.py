"""The ROS 1 node's ``~thermal_latency`` (no ROS needed: parameters and the warm-up estimate; simulated data
for the warm-up: a short turning session of the simulator)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fusion"))
from turning_sessions import light_rig, static_session, turning_session

from lasertherm.errors import InputError
from lasertherm.fusion.latency import LatencyUnobservableError, LatencyWarmup
from lasertherm.io.files import dump_yaml, write_text_atomic
from lasertherm.ros.node import NodeParams

# turning_sessions caches its sessions in the process: these tests run on one xdist worker (tests/conftest.py)
pytestmark = pytest.mark.shares("turning_sessions")


def test_thermal_latency_parameter(tmp_path: Path) -> None:
    p = NodeParams.from_getter({"thermal_latency": 0.065, "extrinsics_file": "e"}.get)
    assert float(p.thermal_latency) == 0.065
    assert NodeParams.from_getter({"extrinsics_file": "e"}.get).thermal_latency == ""
    off = tmp_path / "offset.yaml"
    write_text_atomic(off, dump_yaml({"thermal_latency_s": 0.05}))
    assert NodeParams.from_getter({"thermal_latency": str(off), "extrinsics_file": "e"}.get).thermal_latency
    with pytest.raises(InputError, match="neither seconds"):
        NodeParams.from_getter({"thermal_latency": "later", "extrinsics_file": "e"}.get)
    with pytest.raises(InputError, match="auto_latency_s"):
        NodeParams.from_getter({"thermal_latency": "auto", "auto_latency_s": 0, "extrinsics_file": "e"}.get)


def test_warmup_estimates_once_the_window_is_full() -> None:
    rig, s = light_rig(), turning_session()
    wu = LatencyWarmup(rig.thermal, rig.T_camera_laser, window_s=1.0)
    frames = iter(s.thermal)
    for scan in s.scans:
        wu.add_scan(scan)
        for f in frames:
            wu.add_frame(f)
            break
    assert wu.ready
    assert wu.estimate().thermal_latency_s == pytest.approx(0.065, abs=0.004)


def test_warmup_of_a_static_rig_says_so_and_restarts() -> None:
    rig, s = light_rig(), static_session()
    wu = LatencyWarmup(rig.thermal, rig.T_camera_laser, window_s=0.5)
    for scan in s.scans:
        wu.add_scan(scan)
    for f in s.thermal:
        wu.add_frame(f)
    assert wu.ready
    with pytest.raises(LatencyUnobservableError, match="never turns"):
        wu.estimate()
    wu.restart()
    assert not wu.ready and not wu.frames
