"""The demo's data: the simulated sessions (lasertherm.sim) written as bags with their truth (``data/``).

Sessions: a heated circle grid seen by the thermal and by the NoIR camera (intrinsics), the V target held at
still poses with NoIR frames (extrinsics), persons walking at 0.5–10 m (fusion) and the empty room with the
radiator. Their files are in ``ctx.files[kind]`` (:class:`lasertherm.io.sessions.SessionFiles`) and their
truth in ``ctx.truth[kind]`` for the later stages.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lasertherm.demo.core import INTRINSICS_KIND, Context, DemoSection, Stage, StageRecord
from lasertherm.io.sessions import write_session
from lasertherm.sim import Session, default_rig, simulate_extrinsics, simulate_fusion, simulate_intrinsics
from lasertherm.sim.sessions import FUSION_SCENARIOS, PersonPath

__all__ = ["SECTION"]


def _rig(ctx: Context) -> Any:
    if ctx.rig is None:
        ctx.rig = default_rig()
    return ctx.rig


def _write(ctx: Context, rec: StageRecord, kind: str, session: Session) -> None:
    files = write_session(session, ctx.fresh(ctx.out / "data" / kind), fmt="bag")
    ctx.files[kind] = files
    ctx.truth[kind] = dict(session.truth)
    rec.result = files
    for name in ("bag", "thermal_yaml", "noir_yaml", "target_yaml", "truth_yaml", "truth_csv"):
        p = getattr(files, name)
        if p is not None:
            rec.outputs[name] = Path(p)
    counts = {
        "scans": len(session.scans),
        "thermal frames": len(session.thermal),
        "NoIR frames": len(session.noir),
    }
    rec.message = ", ".join(f"{v} {k}" for k, v in counts.items() if v) + f" → {Path(files.bag).name}"
    ctx.data.setdefault("sessions", {})[kind] = {
        "scans": len(session.scans),
        "thermal": len(session.thermal),
        "noir": len(session.noir),
        "bag": str(files.bag),
    }


def sim_intrinsics(ctx: Context, rec: StageRecord, camera: str = "thermal") -> None:
    session = simulate_intrinsics(
        _rig(ctx), n_views=ctx.settings.intrinsics_views, seed=ctx.seed, camera=camera
    )
    _write(ctx, rec, INTRINSICS_KIND[camera], session)
    ctx.data.setdefault("board", session.board)


def sim_extrinsics(ctx: Context, rec: StageRecord) -> None:
    s = ctx.settings
    session = simulate_extrinsics(
        _rig(ctx),
        n_poses=s.extrinsics_poses,
        seed=ctx.seed,
        with_noir=True,
        still_s=s.still_s,
        move_s=s.move_s,
    )
    _write(ctx, rec, "extrinsics", session)


def sim_fusion(ctx: Context, rec: StageRecord) -> None:
    kwargs: dict[str, Any] = {"scenario": "persons", "seed": ctx.seed}
    speed = ctx.settings.fusion_walk_speed
    if speed is not None:
        # quick: the same walk from 0.6 to 10 m, faster (fewer frames, every distance still covered)
        kwargs["paths"] = [PersonPath(w, speed=speed, pause_s=0.2) for w in FUSION_SCENARIOS["persons"]]
    _write(ctx, rec, "fusion", simulate_fusion(_rig(ctx), **kwargs))


def sim_radiator(ctx: Context, rec: StageRecord) -> None:
    session = simulate_fusion(
        _rig(ctx), scenario="radiator_only", seed=ctx.seed, duration_s=ctx.settings.radiator_duration_s
    )
    _write(ctx, rec, "radiator", session)


SECTION = DemoSection(
    "data",
    stages=(
        Stage("sim_intrinsics", "simulate: intrinsics session", sim_intrinsics),
        Stage(
            "sim_intrinsics_noir",
            "simulate: NoIR intrinsics session",
            lambda c, r: sim_intrinsics(c, r, "noir"),
        ),
        Stage("sim_extrinsics", "simulate: extrinsics session", sim_extrinsics),
        Stage("sim_fusion", "simulate: fusion session", sim_fusion),
        Stage("sim_radiator", "simulate: radiator-only session", sim_radiator),
    ),
)
