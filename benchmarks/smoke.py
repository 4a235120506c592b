"""Persons in smoke: seen, right range, wrong range, false persons, per density (docs/fusion.md).

    .venv/bin/python benchmarks/smoke.py [--seeds 2] [--densities light,medium,dense] [--hot-smoke 35]
        [--scenarios walk,lying,multi,empty] [--duration 8] [--variants]

Simulated recordings (lasertherm.sim.smoke) with the true calibration, fused frame by frame as
``lasertherm fuse`` does (each thermal frame paired with the nearest scan by fuse's rule, make_pairer;
a frame it cannot pair is reported below the table). Per fused frame
(the definitions are :mod:`lasertherm.evaluation.smoke`'s, shared with the demo):

- *seen*: of the persons in the thermal view (standing ones with their nearest point in view, lying ones on
  the floor), the share with a reported person within 3° of bearing;
- *right range*: of the frames whose nearest standing person is in view, the share where the person reported
  at that bearing has a range within 0.3 m of the truth;
- *wrong range*: the share of frames with any reported range more than 0.3 m from the truth of the person at
  its bearing (or a range for a person that is not there);
- *false persons*: frames with a reported person more than 5° from every true person (scenario ``empty``: any
  person at all).

``--generator family`` (default ``both``) also measures on recordings of benchmarks/smoke_family.py, a
differently made smoke model (per-beam exponential echoes, pile-up sheets, other attenuation, scanners of
0.25-1 deg at 10-40 Hz and the R2000's fine modes, 0.014-0.071 deg at 10-50 Hz, multi-echo); ``--variants``
runs every variation of both models the detector must not depend on (hot smoke, weaker echoes, more
clumps/pile-ups, coarser and finer scanners, stronger LWIR extinction).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from smoke_family import VARIANTS, family_session

from lasertherm.evaluation.smoke import SmokeTally, score_smoke_frame
from lasertherm.fusion.exposure import make_pairer
from lasertherm.fusion.pairing import Paired
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.sim import default_rig
from lasertherm.sim.smoke import SMOKE_DENSITIES, SmokeSpec, simulate_smoke

#: frames no scan was paired with (fuse does not fuse them), over the whole run
UNPAIRED = [0]


def evaluate(session: Any, on_frame: Any = None) -> SmokeTally:
    """The tally of one recording fused as ``fuse`` does. ``on_frame(scan, frame, result, truth_row,
    frame_tally)``, if given, is called per fused frame (benchmarks/smoke_scenes.py's ``--dump``)."""
    rig = session.rig
    pipe = FusionPipeline(rig.thermal, rig.T_camera_laser)
    truth = {r["stamp_ns"]: r for r in session.truth_rows}
    tally = SmokeTally()
    # the pairing of lasertherm fuse (its tolerance, widened for a slow scanner; the frame's other scans
    # within surface.context_ms), the streams fed in stamp order
    pairer = make_pairer(
        round(pipe.config.tolerance_ms * 1e6), None, context_ns=round(pipe.config.surface.context_ms * 1e6)
    )
    stream = sorted(
        [(s.stamp_ns, 0, i) for i, s in enumerate(session.scans)]
        + [(f.stamp_ns, 1, i) for i, f in enumerate(session.thermal)]
    )
    events = []
    for _t, kind, i in stream:
        events += pairer.add_scan(session.scans[i]) if kind == 0 else pairer.add_frame(session.thermal[i])
    for ev in [*events, *pairer.flush()]:
        if not isinstance(ev, Paired) or ev.scan is None:
            UNPAIRED[0] += ev.scan is None  # not fused, as in fuse (reported after the table)
            continue
        scan, frame = ev.scan, ev.frame
        res = pipe.process(scan, frame, list(ev.context))
        # the definitions (seen within 3 deg, right within 0.3 m, ...) are lasertherm.evaluation.smoke's
        row = truth[scan.stamp_ns]
        ft = score_smoke_frame([(p.bearing_deg, p.range_m) for p in res.persons], row)
        tally.add(ft)
        if on_frame is not None:
            on_frame(scan, frame, res, row, ft)
    return tally


def _pct(a: int, b: int) -> str:
    return f"{100.0 * a / b:.1f} %" if b else "–"


def _row(name: str, dens: str, total: SmokeTally, dt: float) -> str:
    return (
        f"| {name} | {dens} | {total.frames} | {_pct(total.seen, total.persons)} | "
        f"{_pct(total.right, total.range_frames)} | {_pct(total.wrong, total.frames)} | "
        f"{_pct(total.false, total.frames)} | {dt:.0f} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--densities", default="light,medium,dense")
    ap.add_argument("--scenarios", default="walk,lying,multi,empty")
    ap.add_argument("--duration", type=float, default=None, help="seconds per session (default: the path's)")
    ap.add_argument("--hot-smoke", type=float, default=None, help="smoke radiance temperature, °C")
    ap.add_argument("--variants", action="store_true", help="also run variations of both smoke models")
    ap.add_argument(
        "--generator",
        default="both",
        choices=("ours", "family", "both"),
        help="lasertherm.sim.smoke, benchmarks/smoke_family.py, or both",
    )
    ap.add_argument("--only", default=None, help="variants (both models) whose name contains this text")
    ap.add_argument("--cache", default=None, help="directory caching the family's clear-air recordings")
    args = ap.parse_args()
    rig = default_rig()
    cache = Path(args.cache) if args.cache else None
    print("| generator / variant | density | frames | seen | right range | wrong range | false persons | s |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    if args.generator in ("ours", "both"):
        _run_ours(args, rig)
    if args.generator in ("family", "both"):
        _run_family(args, cache)


def _run_ours(args: argparse.Namespace, rig: Any) -> None:
    variants: list[tuple[str, dict[str, Any]]] = [("default", {})]
    if args.variants or args.only:
        variants += [
            ("hot smoke 38 °C", {"smoke_temp_c": 38.0}),
            ("weak echoes (sensitivity ×5 worse)", {"min_intensity": 0.025}),
            ("many clumps (6/s, 1-10°)", {"clumps_per_s": 6.0, "clump_width_deg": (1.0, 10.0)}),
            ("echoes nearer (mean 0.6 V)", {"echo_length": 0.6}),
            ("LWIR extinction 5 % of laser", {"lwir_ratio": 0.05}),
            ("mild laser attenuation (σ = 1/V)", {"laser_extinction": 1.0}),
        ]
    variants = [v for v in variants if args.only is None or args.only in v[0]]
    for vname, changes in variants:
        for dens in args.densities.split(","):
            spec = SmokeSpec(SMOKE_DENSITIES.get(dens, 0.0) or float(dens))
            if args.hot_smoke is not None:
                spec = replace(spec, smoke_temp_c=args.hot_smoke)
            spec = replace(spec, **changes)
            total = SmokeTally()
            t0 = time.perf_counter()
            for sc in args.scenarios.split(","):
                for seed in range(args.seeds):
                    s = simulate_smoke(rig, spec, scenario=sc, seed=seed, duration_s=args.duration)
                    total.add(evaluate(s))
            print(_row(f"sim.smoke {vname}", dens, total, time.perf_counter() - t0), flush=True)


def _run_family(args: argparse.Namespace, cache: Path | None) -> None:
    fam = VARIANTS if args.variants or args.only else VARIANTS[:1]
    fam = [v for v in fam if args.only is None or args.only in v[0]]
    for vname, smoke, scanner in fam:
        for dens in args.densities.split(","):
            total = SmokeTally()
            t0 = time.perf_counter()
            for sc in args.scenarios.split(","):
                for seed in range(args.seeds):
                    fs = family_session(dens, smoke, scanner, sc, seed, args.duration, cache)
                    total.add(evaluate(fs))
            print(_row(f"family {vname}", dens, total, time.perf_counter() - t0), flush=True)
    if UNPAIRED[0]:
        print(f"\n{UNPAIRED[0]} thermal frame(s) had no scan to pair with (not fused, not in the table)")


if __name__ == "__main__":
    main()
