"""Simulated datasets on disk: :func:`simulate_dataset` (what ``lasertherm simulate`` writes).

The simulator (:mod:`lasertherm.sim`) makes sessions in memory; this writes them as bags with their camera,
target and truth files (:func:`lasertherm.io.sessions.write_session`).
"""

from __future__ import annotations

import inspect
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lasertherm.calibration.target import Target, default_target
from lasertherm.errors import InputError
from lasertherm.io.files import claim_folder
from lasertherm.io.sessions import SessionFiles, write_session
from lasertherm.io.target_yaml import load_target
from lasertherm.sim import Session, default_rig, simulate_extrinsics, simulate_fusion, simulate_intrinsics

__all__ = ["KINDS", "MAX_RATE_HZ", "SIMULATE_MARKER", "SimulateResult", "simulate_dataset"]


#: The simulated rig's defaults (:func:`lasertherm.sim.default_rig`): one source for the noise and rates.
_RIG: dict[str, Any] = {
    k: p.default for k, p in inspect.signature(default_rig).parameters.items() if p.default is not p.empty
}

KINDS = ("intrinsics", "extrinsics", "fusion", "all")

#: Marker of a folder simulate wrote (a later simulate may add sessions to it; its files are never replaced;
#: a non-empty folder without it is the user's and is refused).
SIMULATE_MARKER = ".lasertherm-simulate"
#: Highest frame rates (Hz): a session holds its frames in memory (docs/bad-input.md: 60 Hz, 868 MB).
MAX_RATE_HZ = 60.0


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


def simulate_dataset(
    kind: str,
    out_dir: str | os.PathLike[str],
    *,
    fmt: str = "bag",
    seed: int = 0,
    poses: int = 12,
    views: int = 40,
    camera: str = "both",
    scenario: str = "all",
    range_sigma: float = _RIG["range_sigma"],
    thermal_rate: float = _RIG["thermal_rate_hz"],
    noir_rate: float = _RIG["noir_rate_hz"],
    target: str | os.PathLike[str] | Target | None = None,
    hinge_gap: float = 0.0,
    degenerate: bool = False,
    no_noir: bool = False,
    smoke: str | None = None,
    multi_echo: bool = False,
    turn: float | None = None,
    thermal_latency: float | None = None,
    duration: float | None = None,
    instant_scans: bool = False,
    progress: bool = True,
) -> list[SimulateResult]:
    """Simulate and write sessions (``lasertherm simulate``); returns one :class:`SimulateResult` each.

    Args:
        kind: ``intrinsics``, ``extrinsics``, ``fusion`` (written into ``out_dir``) or ``all`` (the
            default dataset, one folder per session in ``out_dir``).
        fmt: bag kind, ``bag`` (ROS 1), ``db3`` or ``mcap`` (ROS 2). seed: random seed.
        poses: extrinsics still poses. views: intrinsics board views. camera: intrinsics camera
            (``thermal``, ``noir`` or ``both``). scenario: fusion scenario (``persons``, ``radiator_only``,
            ``multi`` or ``all``).
        range_sigma: laser range noise, m. thermal_rate, noir_rate: frame rates, Hz.
        target: target YAML or :class:`Target` (default the V of two triangles at 150°); hinge_gap: slit
            along the default target's hinge, m. degenerate: every pose at one orientation.
        no_noir: no NoIR frames. smoke: fusion in smoke (``light``, ``medium``, ``dense`` or a visibility
            in metres; :mod:`lasertherm.sim.smoke`). multi_echo: smoke sessions also write
            ``/scan_multi`` (``sensor_msgs/MultiEchoLaserScan``: the smoke echo and the surface echo).
        turn, thermal_latency, duration, instant_scans: one fusion session on a rig turning to and fro at
            ``turn`` deg/s peak (default 40) with thermal frames stamped ``thermal_latency`` s late (default
            0), ``duration`` s long (default 10), without per-beam times if ``instant_scans``
            (:mod:`lasertherm.sim.turning`).
        progress: tqdm bars on stderr.
    """
    _check(kind, seed, poses, views, range_sigma, thermal_rate, noir_rate)
    rig = default_rig(range_sigma=range_sigma, thermal_rate_hz=thermal_rate, noir_rate_hz=noir_rate)
    target_v = target if isinstance(target, Target) else load_target(target) if target else None
    if hinge_gap and target_v is not None:
        raise InputError("--hinge-gap builds the default target; do not combine it with --target")
    jobs: list[tuple[str, Any]] = []
    if kind in ("intrinsics", "all"):
        for cam in ["thermal", "noir"] if camera == "both" else [camera]:
            jobs.append(
                (
                    f"intrinsics_{cam}",
                    lambda cam=cam: simulate_intrinsics(
                        rig, n_views=views, seed=seed, camera=cam, progress=progress
                    ),
                )
            )
    if kind in ("extrinsics", "all"):
        v_target = target_v or (default_target(gap=hinge_gap) if hinge_gap else None)
        jobs.append(
            (
                "extrinsics",
                lambda: simulate_extrinsics(
                    rig,
                    v_target,
                    n_poses=poses,
                    seed=seed,
                    with_noir=not no_noir,
                    degenerate=degenerate,
                    progress=progress,
                ),
            )
        )
    if turn is not None or thermal_latency is not None:
        jobs = _turning_job(kind, rig, turn, thermal_latency, duration, instant_scans, seed, progress)
    elif smoke is not None:
        if kind != "fusion":
            raise InputError("--smoke applies to 'simulate fusion'")
        jobs += _smoke_jobs(rig, smoke, scenario, seed, progress, multi_echo)
    elif kind in ("fusion", "all"):
        jobs += _fusion_jobs(rig, scenario, seed, with_noir=not no_noir and kind != "all", progress=progress)
    return _write_jobs(jobs, claim_folder(out_dir, SIMULATE_MARKER, "simulate"), fmt, progress)


def _check(
    kind: str, seed: int, poses: int, views: int, range_sigma: float, thermal_rate: float, noir_rate: float
) -> None:
    if kind not in KINDS:
        raise InputError(f"unknown kind {kind!r}; use one of {', '.join(KINDS)}")
    if seed < 0:
        raise InputError("--seed must be a non-negative integer")
    if poses < 1 or views < 1:
        raise InputError("--poses and --views must be at least 1")
    if not (range_sigma >= 0 and thermal_rate > 0 and noir_rate > 0):
        raise InputError("--range-sigma must be >= 0 and the frame rates > 0")
    if not (range_sigma <= 1.0 and thermal_rate <= MAX_RATE_HZ and noir_rate <= MAX_RATE_HZ):
        raise InputError(f"--range-sigma must be <= 1 m and the frame rates <= {MAX_RATE_HZ:g} Hz")


def _fusion_jobs(
    rig: Any, scenario: str, seed: int, *, with_noir: bool, progress: bool
) -> list[tuple[str, Any]]:
    """The fusion scenarios asked for (``all``: persons, radiator only, three persons)."""
    scenarios = ["persons", "radiator_only", "multi"] if scenario == "all" else [scenario]
    return [
        (
            f"fusion_{sc}",
            lambda sc=sc: simulate_fusion(
                rig, scenario=sc, seed=seed, with_noir=with_noir, progress=progress
            ),
        )
        for sc in scenarios
    ]


def _write_jobs(jobs: list[tuple[str, Any]], out: Path, fmt: str, progress: bool) -> list[SimulateResult]:
    """Simulate and write each job (one session in ``out``, several in ``out/<name>/``); an existing bag
    is refused before anything is simulated."""
    single = len(jobs) == 1
    suffix = ".bag" if fmt == "bag" else ""
    for name, _make in jobs:
        bag = (out if single else out / name) / f"{name}{suffix}"
        if bag.exists():
            raise InputError(f"output {str(bag)!r} exists already; remove it or choose another OUT_DIR")
    results = []
    for name, make in jobs:
        t0 = time.perf_counter()
        session: Session = make()
        files = write_session(session, out if single else out / name, fmt, name=name, progress=progress)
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


def _smoke_jobs(
    rig: Any, smoke: str, scenario: str, seed: int, progress: bool, multi_echo: bool = False
) -> list[tuple[str, Any]]:
    """Fusion sessions in smoke (``--smoke``): the scenario names map to lasertherm.sim.smoke's."""
    from lasertherm.sim.smoke import parse_smoke, simulate_smoke

    spec = parse_smoke(smoke)
    names = {"persons": "walk", "multi": "multi", "radiator_only": "empty", "lying": "lying"}
    wanted = ["walk", "lying", "multi", "empty"] if scenario == "all" else [names[scenario]]
    return [
        (
            f"smoke_{spec.name}_{sc}",
            lambda sc=sc: simulate_smoke(
                rig, spec, scenario=sc, seed=seed, progress=progress, write_multi_echo=multi_echo
            ),
        )
        for sc in wanted
    ]


def _turning_job(
    kind: str,
    rig: Any,
    turn: float | None,
    latency: float | None,
    duration: float | None,
    instant_scans: bool,
    seed: int,
    progress: bool,
) -> list[tuple[str, Any]]:
    """``--turn`` / ``--thermal-latency``: one fusion session on a turning rig (lasertherm.sim.turning)."""
    from lasertherm.sim.turning import simulate_turning

    if kind != "fusion":
        raise InputError("--turn and --thermal-latency make a fusion recording; use 'simulate fusion'")
    turn_v = 40.0 if turn is None else float(turn)
    lat_v = 0.0 if latency is None else float(latency)
    dur = float(duration or 10.0)
    if not (np.isfinite(turn_v) and abs(turn_v) <= 360 and np.isfinite(lat_v) and abs(lat_v) < 1 and dur > 0):
        raise InputError("--turn must be within ±360 deg/s, --thermal-latency within ±1 s, --duration > 0")
    return [
        (
            "fusion_turning",
            lambda: simulate_turning(
                rig,
                turn_deg_s=turn_v,
                thermal_latency_s=lat_v,
                seed=seed,
                duration_s=dur,
                sweep=not instant_scans,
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
