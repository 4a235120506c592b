"""Ground-truth simulator of the laser–thermal–NoIR rig (docs/simulator.md).

Renders by ray casting in world coordinates; camera rays come from OpenCV, not from lasertherm's camera
code. ``default_rig()`` gives the rig, ``simulate_*`` the sessions (in memory). The simulator makes data in
memory only; writing a session as a bag with its camera, target and truth files is
:func:`lasertherm.io.sessions.write_session` (also ``lasertherm.write_session``).
"""

from __future__ import annotations

import importlib
import warnings
from typing import Any

from lasertherm.sim.rig import LaserSpec, NoirSpec, SimRig, ThermalSpec, default_rig
from lasertherm.sim.scene import BoardSpec, PersonSpec
from lasertherm.sim.sessions import Session, simulate_extrinsics, simulate_fusion, simulate_intrinsics

__all__ = [
    "BoardSpec",
    "LaserSpec",
    "NoirSpec",
    "PersonSpec",
    "Session",
    "SimRig",
    "ThermalSpec",
    "default_rig",
    "simulate_extrinsics",
    "simulate_fusion",
    "simulate_intrinsics",
]

#: Deprecated names that moved out of the simulator (it writes no files): name -> new module.
_MOVED = {"write_session": "lasertherm.io.sessions", "SessionFiles": "lasertherm.io.sessions"}


def __getattr__(name: str) -> Any:
    """``lasertherm.sim.write_session`` / ``SessionFiles``: deprecated aliases (:mod:`lasertherm.io.sessions`)
    (resolved on first use, so that importing the simulator never imports the IO layer)."""
    if name in _MOVED:
        warnings.warn(
            f"lasertherm.sim.{name} moved to {_MOVED[name]}.{name} (or lasertherm.{name})",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module(_MOVED[name]), name)
    raise AttributeError(f"module 'lasertherm.sim' has no attribute {name!r}")
