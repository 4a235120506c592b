"""``lasertherm simulate``: write simulated recordings with known truth (docs/simulator.md).

``lasertherm simulate {intrinsics,extrinsics,fusion,all} OUT_DIR [--format bag|db3|mcap] [--seed N] ...``
A single kind writes into OUT_DIR; ``all`` writes the default dataset into OUT_DIR/<kind>/ folders
(intrinsics_thermal, intrinsics_noir, extrinsics, fusion_persons, fusion_radiator_only, fusion_multi).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lasertherm.calibration.target import default_target
from lasertherm.errors import InputError
from lasertherm.io.target_yaml import load_target
from lasertherm.sim import (
    Session,
    SessionFiles,
    default_rig,
    simulate_extrinsics,
    simulate_fusion,
    simulate_intrinsics,
    write_session,
)

KINDS = ("intrinsics", "extrinsics", "fusion", "all")


@dataclass
class SimulateResult:
    """One written session: its folder, files, message counts and the seconds it took."""

    name: str
    files: SessionFiles
    n_scans: int
    n_thermal: int
    n_noir: int
    seconds: float
    note: str


def simulate_dataset(args: argparse.Namespace, progress: bool = True) -> list[SimulateResult]:
    """Simulate and write what ``args`` asks for; returns one :class:`SimulateResult` per session."""
    if args.seed < 0:
        raise InputError("--seed must be a non-negative integer")
    if args.poses < 1 or args.views < 1:
        raise InputError("--poses and --views must be at least 1")
    if not (args.range_sigma >= 0 and args.thermal_rate > 0 and args.noir_rate > 0):
        raise InputError("--range-sigma must be >= 0 and the frame rates > 0")
    rig = default_rig(
        range_sigma=args.range_sigma, thermal_rate_hz=args.thermal_rate, noir_rate_hz=args.noir_rate
    )
    out = Path(args.out_dir)
    jobs: list[tuple[str, Any]] = []
    kind = args.kind
    target = load_target(args.target) if args.target else None
    if args.hinge_gap and target is not None:
        raise InputError("--hinge-gap builds the default target; do not combine it with --target")
    if kind in ("intrinsics", "all"):
        cams = ["thermal", "noir"] if args.camera == "both" else [args.camera]
        for cam in cams:
            jobs.append(
                (
                    f"intrinsics_{cam}",
                    lambda cam=cam: simulate_intrinsics(
                        rig, n_views=args.views, seed=args.seed, camera=cam, progress=progress
                    ),
                )
            )
    if kind in ("extrinsics", "all"):
        jobs.append(
            (
                "extrinsics",
                lambda: simulate_extrinsics(
                    rig,
                    target or (default_target(gap=args.hinge_gap) if args.hinge_gap else None),
                    n_poses=args.poses,
                    seed=args.seed,
                    with_noir=not args.no_noir,
                    degenerate=args.degenerate,
                    progress=progress,
                ),
            )
        )
    turn, latency = getattr(args, "turn", None), getattr(args, "thermal_latency", None)
    if turn is not None or latency is not None:
        jobs = _turning_job(args, rig, turn, latency, progress)
    elif getattr(args, "smoke", None) is not None:
        if kind != "fusion":
            raise InputError("--smoke applies to 'simulate fusion'")
        jobs += _smoke_jobs(rig, args, progress)
    elif kind in ("fusion", "all"):
        scenarios = ["persons", "radiator_only", "multi"] if args.scenario == "all" else [args.scenario]
        for sc in scenarios:
            jobs.append(
                (
                    f"fusion_{sc}",
                    lambda sc=sc: simulate_fusion(
                        rig,
                        scenario=sc,
                        seed=args.seed,
                        with_noir=not args.no_noir and kind != "all",
                        progress=progress,
                    ),
                )
            )
    single = len(jobs) == 1
    suffix = ".bag" if args.format == "bag" else ""
    for name, _make in jobs:
        bag = (out if single else out / name) / f"{name}{suffix}"
        if bag.exists():
            raise InputError(f"output {str(bag)!r} exists already; remove it or choose another OUT_DIR")
    results = []
    for name, make in jobs:
        t0 = time.perf_counter()
        session: Session = make()
        folder = out if single else out / name
        files = write_session(session, folder, args.format, name=name, progress=progress)
        results.append(
            SimulateResult(
                name,
                files,
                len(session.scans),
                len(session.thermal),
                len(session.noir),
                time.perf_counter() - t0,
                _note(session),
            )
        )
    return results


def _smoke_jobs(rig: Any, args: argparse.Namespace, progress: bool) -> list[tuple[str, Any]]:
    """Fusion sessions in smoke (``--smoke``): the scenario names map to lasertherm.sim.smoke's."""
    from lasertherm.sim.smoke import parse_smoke, simulate_smoke

    spec = parse_smoke(args.smoke)
    names = {"persons": "walk", "multi": "multi", "radiator_only": "empty", "lying": "lying"}
    wanted = ["walk", "lying", "multi", "empty"] if args.scenario == "all" else [names[args.scenario]]
    return [
        (
            f"smoke_{spec.name}_{sc}",
            lambda sc=sc: simulate_smoke(rig, spec, scenario=sc, seed=args.seed, progress=progress),
        )
        for sc in wanted
    ]


def _turning_job(
    args: argparse.Namespace, rig: Any, turn: float | None, latency: float | None, progress: bool
) -> list[tuple[str, Any]]:
    """``--turn`` / ``--thermal-latency``: one fusion session on a turning rig (lasertherm.sim.turning)."""
    from lasertherm.sim.turning import simulate_turning

    if args.kind != "fusion":
        raise InputError("--turn and --thermal-latency make a fusion recording; use 'simulate fusion'")
    turn_v = 40.0 if turn is None else float(turn)
    lat_v = 0.0 if latency is None else float(latency)
    dur = float(getattr(args, "duration", None) or 10.0)
    if not (np.isfinite(turn_v) and abs(turn_v) <= 360 and np.isfinite(lat_v) and abs(lat_v) < 1 and dur > 0):
        raise InputError("--turn must be within ±360 deg/s, --thermal-latency within ±1 s, --duration > 0")
    return [
        (
            "fusion_turning",
            lambda: simulate_turning(
                rig,
                turn_deg_s=turn_v,
                thermal_latency_s=lat_v,
                seed=args.seed,
                duration_s=dur,
                sweep=not getattr(args, "instant_scans", False),
                progress=progress,
            ),
        )
    ]


def _note(session: Session) -> str:
    if session.kind == "extrinsics":
        return f"{len(session.truth['poses'])} still poses"
    if session.kind == "intrinsics":
        views = session.truth["views"]
        return f"{len(views)} views, {sum(v['fully_visible'] for v in views)} fully visible"
    rows = session.truth_rows
    smoke = session.truth.get("smoke")
    if smoke is not None:
        v = [row["visibility_m"] for row in rows]
        prefix = f"smoke {smoke['name']} (visibility {min(v):.1f}-{max(v):.1f} m), "
        return prefix + _note_persons(rows)
    return _note_persons(rows)


def _note_persons(rows: list[dict[str, Any]]) -> str:
    r = np.array([row["nearest_range_m"] for row in rows], dtype=float)
    if np.all(np.isnan(r)):
        return "no person in view"
    seen = float(np.mean(~np.isnan(r)))
    return f"nearest person {np.nanmin(r):.2f}–{np.nanmax(r):.2f} m, in view in {seen:.0%} of scans"


def run(args: argparse.Namespace) -> int:
    results = simulate_dataset(args, progress=not args.quiet)
    rig = default_rig()
    rvec, tvec = rig.T_camera_laser.as_rvec_tvec()
    print(f"lasertherm simulate {args.kind} -> {args.out_dir} (format {args.format}, seed {args.seed})")
    print(f"{'session':24s} {'scans':>6s} {'thermal':>8s} {'noir':>6s} {'s':>6s}  content")
    for r in results:
        print(f"{r.name:24s} {r.n_scans:6d} {r.n_thermal:8d} {r.n_noir:6d} {r.seconds:6.1f}  {r.note}")
    print(f"true T_camera_laser: rvec {np.round(rvec, 5).tolist()}  tvec {np.round(tvec, 4).tolist()} m")
    for r in results:
        extra = [p.name for p in (r.files.target_yaml, r.files.truth_csv) if p is not None]
        names = ", ".join(["thermal.yaml", "noir.yaml", "truth.yaml", *extra])
        print(f"  {r.files.bag}  (+ {names})")
    return 0


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    p: argparse.ArgumentParser = subparsers.add_parser(
        "simulate",
        help="write simulated recordings with known truth",
        description="Simulate the laser-thermal-NoIR rig and write bags, camera YAMLs and the truth.",
    )
    p.add_argument("kind", choices=KINDS, help="which session(s); 'all' writes the default dataset")
    p.add_argument("out_dir", metavar="OUT_DIR", help="output folder")
    p.add_argument("--format", choices=("bag", "db3", "mcap"), default="bag", help="bag kind (default bag)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--poses", type=int, default=12, help="extrinsics: still poses (default 12)")
    p.add_argument("--views", type=int, default=40, help="intrinsics: board views (default 40)")
    p.add_argument("--camera", choices=("thermal", "noir", "both"), default="both", help="intrinsics camera")
    p.add_argument(
        "--scenario",
        choices=("persons", "radiator_only", "multi", "lying", "all"),
        default="all",
        help="fusion scenario (default all; lying: with --smoke, a person lying on the floor too)",
    )
    p.add_argument(
        "--smoke",
        metavar="DENSITY",
        help="fusion in smoke: light, medium, dense or a visibility in metres (docs/simulator.md)",
    )
    p.add_argument(
        "--range-sigma", type=float, default=0.008, help="laser range noise, metres (default 0.008)"
    )
    p.add_argument("--thermal-rate", type=float, default=10.0, help="thermal frame rate, Hz (default 10)")
    p.add_argument("--noir-rate", type=float, default=5.0, help="NoIR frame rate, Hz (default 5)")
    p.add_argument("--target", help="target YAML (default: the V of two triangles at 150 degrees)")
    p.add_argument(
        "--hinge-gap", type=float, default=0.0, help="slit along the hinge of the default target, m"
    )
    p.add_argument("--degenerate", action="store_true", help="extrinsics: all poses at one orientation")
    p.add_argument("--no-noir", action="store_true", help="no NoIR frames")
    p.add_argument(
        "--turn", type=float, metavar="DEG_PER_S", help="fusion on a rig turning to and fro at this peak rate"
    )
    p.add_argument(
        "--thermal-latency", type=float, metavar="S", help="thermal frames stamped this late (turning rig)"
    )
    p.add_argument("--duration", type=float, help="turning rig: seconds recorded (default 10)")
    p.add_argument(
        "--instant-scans", action="store_true", help="turning rig: time_increment 0 (no per-beam times)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)
    return p
