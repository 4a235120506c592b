"""Persons in smoke when the scans are recorded another way: the same beams, other conventions of the driver.

    nice .venv/bin/python -W ignore benchmarks/scan_conventions.py [--seeds 1] [--densities light,medium]
        [--cache DIR]

The smoke family's base member (benchmarks/smoke_family.py: 0.25° scanner at 25 Hz, its own smoke model;
simulated data, the true calibration), each scan re-written as another driver would write the same
measurement, fused as benchmarks/smoke.py fuses it (``evaluate``: fuse's pairing, the frame's other scans):

- *as recorded*: ``angle_min = -π``, counter-clockwise, no return = ``+inf`` (REP-117);
- *from 0°*: the beam straight ahead first, angles 0 … 2π (RPLidar-style drivers, many simulators);
- *clockwise*: from ``π`` down (a negative ``angle_increment``);
- *no return = range_max*, *= NaN*, *= 0*: what Gazebo's ray sensor and several drivers write instead of
  ``+inf`` for a beam that smoke swallowed (range_max 30 m).

Per convention and density: seen, right range, wrong range, false persons (the definitions of
:mod:`lasertherm.evaluation.smoke`). Every row should equal *as recorded*; docs/fusion.md quotes the table.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from smoke import evaluate
from smoke_family import VARIANTS, family_session

from lasertherm.evaluation.smoke import SmokeTally
from lasertherm.sensors import LaserScan


def _from_zero(scan: LaserScan) -> LaserScan:
    a = scan.angle_min + scan.angle_increment * np.arange(scan.n_beams)
    k = int(np.argmin(np.abs(np.mod(a + np.pi, 2 * np.pi) - np.pi)))
    inten = np.roll(scan.intensities, -k) if scan.intensities.size else scan.intensities
    a0 = float(np.mod(a[k], 2 * np.pi))
    return dataclasses.replace(scan, angle_min=a0, ranges=np.roll(scan.ranges, -k), intensities=inten)


def _clockwise(scan: LaserScan) -> LaserScan:
    a_last = scan.angle_min + scan.angle_increment * (scan.n_beams - 1)
    inten = scan.intensities[::-1] if scan.intensities.size else scan.intensities
    return dataclasses.replace(
        scan,
        angle_min=a_last,
        angle_increment=-scan.angle_increment,
        ranges=scan.ranges[::-1],
        intensities=inten,
        time_increment=0.0,
    )


def _no_return_as(value: str) -> Callable[[LaserScan], LaserScan]:
    def rewrite(scan: LaserScan) -> LaserScan:
        r = scan.ranges.copy()
        gone = np.isposinf(r)
        r[gone] = {"range_max": scan.range_max, "NaN": np.nan, "0": 0.0}[value]
        return dataclasses.replace(scan, ranges=r)

    return rewrite


CONVENTIONS: dict[str, Callable[[LaserScan], LaserScan]] = {
    "as recorded": lambda s: s,
    "from 0°": _from_zero,
    "clockwise": _clockwise,
    "no return = range_max": _no_return_as("range_max"),
    "no return = NaN": _no_return_as("NaN"),
    "no return = 0": _no_return_as("0"),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--densities", default="light,medium,dense")
    ap.add_argument("--scenarios", default="walk,lying,multi,empty")
    ap.add_argument("--cache", default=None, help="folder for the family's clear-air recordings")
    args = ap.parse_args()
    cache = Path(args.cache) if args.cache else None
    _name, smoke, scanner = VARIANTS[0]
    print("| convention | density | frames | seen | right range | wrong range | false persons | s |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for conv, rewrite in CONVENTIONS.items():
        for dens in args.densities.split(","):
            t0 = time.perf_counter()
            total = SmokeTally()
            for sc in args.scenarios.split(","):
                for seed in range(args.seeds):
                    fs = family_session(dens, smoke, scanner, sc, seed, None, cache)
                    fs.scans = [rewrite(s) for s in fs.scans]
                    total.add(evaluate(fs))
            pct = [100.0 * a / b if b else float("nan") for a, b in (
                (total.seen, total.persons), (total.right, total.range_frames),
                (total.wrong, total.frames), (total.false, total.frames))]  # fmt: skip
            print(
                f"| {conv} | {dens} | {total.frames} | {pct[0]:.1f} % | {pct[1]:.1f} % | {pct[2]:.1f} % | "
                f"{pct[3]:.1f} % | {time.perf_counter() - t0:.0f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
