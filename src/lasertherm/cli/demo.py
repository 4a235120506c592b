"""``lasertherm demo [OUT_DIR]``: the whole chain on simulated data, with a self-contained HTML report.

Thin wrapper over :func:`lasertherm.demo.run_demo`: prints the report's path, the headline numbers and the
stages that are missing or failed. Exit status 0 when every stage that exists ran, 1 when a stage failed.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from lasertherm.cli.options import number
from lasertherm.demo import check_inputs, headline, run_demo


def run(args: argparse.Namespace) -> int:
    out = check_inputs(args.out_dir)
    result = run_demo(out, seed=args.seed, quick=args.quick, progress=not args.quiet and sys.stderr.isatty())
    for rec in result.stages:
        if rec.status != "ok":
            print(f"{rec.status:>8}: {rec.title} — {rec.message}")
    for line in headline(result):
        print(line)
    print(f"total time {result.total_seconds:.1f} s")
    if result.report is not None:
        print(f"report: {result.report}")
    else:
        print("report: not written (see the messages above)")
    return 0 if result.ok else 1


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p: argparse.ArgumentParser = sub.add_parser(
        "demo",
        help="simulate a session, calibrate, fuse, evaluate, and write an HTML report",
        description="Simulate an intrinsics, an extrinsics (with NoIR) and a fusion recording, run "
        "calibrate-intrinsics, calibrate-extrinsics (target and noir), fuse and agreement on the written "
        "bags, and write OUT_DIR/report.html (self-contained).",
    )
    p.add_argument(
        "out_dir",
        metavar="OUT_DIR",
        nargs="?",
        default="lasertherm-demo",
        help="output folder (default %(default)s)",
    )
    p.add_argument(
        "--seed",
        type=number(int, low=0, high=2**32 - 1),
        default=0,
        help="seed of the simulated sessions (default %(default)s)",
    )
    p.add_argument(
        "--quick", action="store_true", help="small sessions (a first look in well under a minute)"
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p
