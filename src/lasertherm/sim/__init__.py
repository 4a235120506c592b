"""Ground-truth simulator of the laser–thermal–NoIR rig (docs/simulator.md).

Renders by ray casting in world coordinates; camera rays come from OpenCV, not from lasertherm's camera
code. ``default_rig()`` gives the rig, ``simulate_*`` the sessions (in memory), ``write_session`` the files.
"""

from __future__ import annotations

from lasertherm.sim.output import SessionFiles, write_session
from lasertherm.sim.rig import LaserSpec, NoirSpec, SimRig, ThermalSpec, default_rig
from lasertherm.sim.scene import BoardSpec, PersonSpec
from lasertherm.sim.sessions import Session, simulate_extrinsics, simulate_fusion, simulate_intrinsics

__all__ = [
    "BoardSpec",
    "LaserSpec",
    "NoirSpec",
    "PersonSpec",
    "Session",
    "SessionFiles",
    "SimRig",
    "ThermalSpec",
    "default_rig",
    "simulate_extrinsics",
    "simulate_fusion",
    "simulate_intrinsics",
    "write_session",
]
