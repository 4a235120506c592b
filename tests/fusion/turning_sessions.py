"""Short turning-rig sessions of the project simulator (simulated data), made once per test process.

1800 beams (0.2°) and 2x2 edge supersampling keep them cheap (about 5 s each on one core)."""

from __future__ import annotations

import functools
from dataclasses import replace

from lasertherm.sim import Session, SimRig, default_rig
from lasertherm.sim.turning import simulate_turning


@functools.cache
def light_rig() -> SimRig:
    rig = default_rig()
    return replace(rig, laser=replace(rig.laser, n_beams=1800, footprint=rig.laser.footprint * 2))


@functools.cache
def turning_session(
    turn_deg_s: float = 63.0,
    latency_s: float = 0.065,
    sweep: bool = True,
    duration_s: float = 1.2,
    pivot: tuple[float, float] | None = None,
) -> Session:
    return simulate_turning(
        light_rig(),
        turn_deg_s=turn_deg_s,
        thermal_latency_s=latency_s,
        duration_s=duration_s,
        sweep=sweep,
        thermal_supersample=2,
        pivot_laser=pivot,
    )


@functools.cache
def static_session() -> Session:
    """A static rig in a static room (nobody in it): nothing tells the delay."""
    return simulate_turning(
        light_rig(), turn_deg_s=0.0, thermal_latency_s=0.05, duration_s=0.8, thermal_supersample=2, paths=[]
    )
