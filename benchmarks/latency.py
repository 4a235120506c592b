"""Thermal delay on a turning rig: estimate error, and fusion with and without the delay.

Simulated data (lasertherm.sim.turning.simulate_turning, default rig unless the row says otherwise): the rig
turns to and fro (sine, 4 s period) at the peak rate of the row, thermal frames stamped ``delay`` after their
exposure, 8 ms integration smear, scans sweeping 20 ms (``time_increment`` set) unless "instant"; a standing
and a walking person, the radiator, a hot pipe in front of a wall, a door frame and a pillar.

Per session:

- **estimate**: ``estimate_thermal_latency`` on the whole session (scan-to-scan ICP yaw); error = estimate -
  truth, and the bootstrap σ it reports (does the truth lie within 3 σ?).
- **fusion** per mode, each frame fused by ``FusionPipeline``:
  ``ignored`` — paired with the scan nearest to its stamp (what ``fuse`` did before ``--thermal-latency``);
  ``picked`` — the scan nearest to the estimated exposure instant, not turned;
  ``turned`` — that scan turned to the exposure instant (``ExposureAligner``, ``fuse --thermal-latency``).
  Truth at the instant the result describes (the scan's mid-sweep for ``ignored``, the exposure for the
  others): ``found`` = persons in the thermal view with a detection within 0.3 m of their nearest point, over
  all (frame, person in view), a detection needing a laser range; ``bias`` = mean (reported nearest range -
  true nearest range) where the nearest person was found; ``false`` = detections farther than 0.5 m from
  every person (persons from the image alone, without a range: bearing farther from every person's nearest
  point than its half-width, 0.25 m, plus 1°).

Run: ``nice .venv/bin/python benchmarks/latency.py [--seeds 2] [--quick]``.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from lasertherm.fusion.exposure import ExposureAligner
from lasertherm.fusion.latency import estimate_thermal_latency
from lasertherm.fusion.pipeline import FusionPipeline, FusionResult
from lasertherm.sensors import LaserScan
from lasertherm.sim import SimRig, default_rig
from lasertherm.sim.sessions import Session
from lasertherm.sim.turning import simulate_turning

TOL_NS = 15_000_000


@dataclass(frozen=True)
class Case:
    name: str
    turn_deg_s: float
    delay_s: float
    sweep: bool = True
    scan_hz: float = 50.0
    n_beams: int = 3600
    thermal_hz: float = 10.0


CASES = [
    Case("63 deg/s, 65 ms", 63.0, 0.065),
    Case("63 deg/s, 100 ms", 63.0, 0.100),
    Case("40 deg/s, 30 ms", 40.0, 0.030),
    Case("20 deg/s, 65 ms", 20.0, 0.065),
    Case("63 deg/s, 65 ms, instant scans", 63.0, 0.065, sweep=False),
    Case("63 deg/s, 45 ms, 25 Hz scans (40 ms sweep), 1440 beams", 63.0, 0.045, scan_hz=25.0, n_beams=1440),
    Case("50 deg/s, 80 ms, thermal 27 Hz", 50.0, 0.080, thermal_hz=27.0),
]


def make_rig(case: Case) -> SimRig:
    rig = default_rig()
    laser = replace(rig.laser, rate_hz=case.scan_hz, n_beams=case.n_beams, footprint=2 * np.pi / case.n_beams)
    return replace(rig, laser=laser, thermal_spec=replace(rig.thermal_spec, rate_hz=case.thermal_hz))


def nearest_scan(scans: list[LaserScan], stamps: np.ndarray, t_ns: int) -> LaserScan | None:
    k = int(np.searchsorted(stamps, t_ns))
    cand = [j for j in (k - 1, k) if 0 <= j < len(scans)]
    if not cand:
        return None
    j = min(cand, key=lambda j: abs(int(stamps[j]) - t_ns))
    return scans[j] if abs(int(stamps[j]) - t_ns) <= TOL_NS else None


def _xy(r: float, b_deg: float) -> np.ndarray:
    b = np.radians(b_deg)
    return np.array([r * np.cos(b), r * np.sin(b)])


def score(results: list[tuple[FusionResult, dict[str, Any]]]) -> dict[str, float]:
    n_truth = n_found = n_false = 0
    bias = []
    for res, truth in results:
        tps = [_xy(r, b) for r, b in truth["persons"]]
        ranged = [p for p in res.persons if p.range_m is not None]
        dets = [_xy(p.range_m, p.bearing_deg) for p in ranged if p.range_m is not None]
        for tp in tps:
            n_truth += 1
            n_found += any(np.linalg.norm(d - tp) < 0.3 for d in dets)
        for d in dets:
            # a detection of a person partly out of view is not false: compare with every person (all_persons)
            if all(np.linalg.norm(d - _xy(r, b)) > 0.5 for r, b in truth["all_persons"]):
                n_false += 1
        for p in res.persons:  # from the image alone (no range): false if its bearing is near no person
            if p.range_m is None and all(
                abs(p.bearing_deg - b) > np.degrees(np.arctan2(0.25, r)) + 1.0
                for r, b in truth["all_persons"]
            ):
                n_false += 1
        if tps and ranged:
            k = int(np.argmin([r for r, _ in truth["persons"]]))
            near = min(ranged, key=lambda p: float(p.range_m or np.inf))
            if (
                near.range_m is not None
                and np.linalg.norm(_xy(near.range_m, near.bearing_deg) - tps[k]) < 0.3
            ):
                bias.append(near.range_m - truth["persons"][k][0])
    return {
        "found": n_found / max(n_truth, 1),
        "n_truth": float(n_truth),
        "bias_cm": 100 * float(np.mean(bias)) if bias else float("nan"),
        "mae_cm": 100 * float(np.mean(np.abs(bias))) if bias else float("nan"),
        "false": float(n_false),
    }


def fuse_modes(session: Session, rig: SimRig, tau: float) -> dict[str, dict[str, float]]:
    scans = session.scans
    stamps = np.array([s.stamp_ns for s in scans], dtype=np.int64)
    frames_truth = session.truth["frames"]
    rows_by_stamp = {r["stamp_ns"]: r for r in session.truth_rows}
    out = {}
    for mode in ("ignored", "picked", "turned"):
        pipe = FusionPipeline(rig.thermal, rig.T_camera_laser)
        aligner = ExposureAligner(tau)
        for s in scans:
            aligner.add_scan(s)
        results = []
        for frame, ft in zip(session.thermal, frames_truth, strict=True):
            if mode == "ignored":
                scan = nearest_scan(scans, stamps, frame.stamp_ns)
                if scan is None:
                    continue
                truth = dict(rows_by_stamp[scan.stamp_ns])
                res = pipe.process(scan, frame)
            else:
                t_exp = aligner.exposure_ns(frame.stamp_ns)
                scan = nearest_scan(scans, stamps, t_exp)
                if scan is None:
                    continue
                truth = dict(ft)
                if mode == "turned":
                    scan = aligner.at_exposure(scan, frame.stamp_ns)
                res = pipe.process(scan, frame)
            results.append((res, truth))
        out[mode] = score(results)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--duration", type=float, default=5.0, help="seconds per session (default 5)")
    ap.add_argument("--quick", action="store_true", help="the first two cases only")
    args = ap.parse_args()
    cases = CASES[:2] if args.quick else CASES
    print(f"{args.seeds} seed(s) per case, {args.duration:g} s sessions\n")
    print(
        "| case | seed | estimate ms | error ms | σ ms | ignored: found / bias cm / false | "
        "picked: found / bias cm / false | turned: found / bias cm / MAE cm / false | s |"
    )
    print("|---|---:|---:|---:|---:|---|---|---|---:|")
    errs: dict[str, list[float]] = {}
    for case in cases:
        rig = make_rig(case)
        for seed in range(args.seeds):
            t0 = time.perf_counter()
            s = simulate_turning(
                rig,
                turn_deg_s=case.turn_deg_s,
                thermal_latency_s=case.delay_s,
                seed=seed,
                duration_s=args.duration,
                sweep=case.sweep,
            )
            est = estimate_thermal_latency(rig.thermal, rig.T_camera_laser, s.scans, s.thermal)
            err = est.thermal_latency_s - case.delay_s
            errs.setdefault(case.name, []).append(err)
            m = fuse_modes(s, rig, est.thermal_latency_s)
            ig, pk, tu = m["ignored"], m["picked"], m["turned"]
            print(
                f"| {case.name} | {seed} | {est.thermal_latency_s * 1e3:.1f} | {err * 1e3:+.2f} | "
                f"{est.sigma_s * 1e3:.2f} | {ig['found']:.0%} / {ig['bias_cm']:+.1f} / {ig['false']:.0f} | "
                f"{pk['found']:.0%} / {pk['bias_cm']:+.1f} / {pk['false']:.0f} | "
                f"{tu['found']:.0%} / {tu['bias_cm']:+.2f} / {tu['mae_cm']:.2f} / {tu['false']:.0f} | "
                f"{time.perf_counter() - t0:.0f} |",
                flush=True,
            )
    allerr = np.abs(np.concatenate([np.asarray(v) for v in errs.values()])) * 1e3
    print(
        f"\nestimate |error|: max {allerr.max():.2f} ms, mean {allerr.mean():.2f} ms, {allerr.size} sessions"
    )


if __name__ == "__main__":
    main()
