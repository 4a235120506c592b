"""``lasertherm simulate``: write simulated recordings with known truth (docs/simulator.md).

A thin wrapper over :func:`lasertherm.simulate_dataset`.

``lasertherm simulate {intrinsics,extrinsics,fusion,all} OUT_DIR [--format bag|db3|mcap] [--seed N] ...``
A single kind writes into OUT_DIR; ``all`` writes the default dataset into OUT_DIR/<kind>/ folders
(intrinsics_thermal, intrinsics_noir, extrinsics, fusion_persons, fusion_radiator_only, fusion_multi).
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from lasertherm.api.datasets import KINDS, MAX_RATE_HZ, simulate_dataset
from lasertherm.cli.main import library_defaults
from lasertherm.cli.options import number
from lasertherm.sim import default_rig

__all__ = ["add_parser", "run"]

#: The options' defaults: the library function's (one source for each default).
_D = library_defaults(simulate_dataset)


def run(args: argparse.Namespace) -> int:
    results = simulate_dataset(
        args.kind,
        args.out_dir,
        fmt=args.format,
        seed=args.seed,
        poses=args.poses,
        views=args.views,
        camera=args.camera,
        scenario=args.scenario,
        range_sigma=args.range_sigma,
        thermal_rate=args.thermal_rate,
        noir_rate=args.noir_rate,
        target=args.target,
        hinge_gap=args.hinge_gap,
        degenerate=args.degenerate,
        no_noir=args.no_noir,
        smoke=args.smoke,
        multi_echo=args.multi_echo,
        turn=args.turn,
        thermal_latency=args.thermal_latency,
        duration=args.duration,
        instant_scans=args.instant_scans,
        progress=not args.quiet,
    )
    rig = default_rig()
    rvec, tvec = rig.T_camera_laser.as_rvec_tvec()
    print(f"lasertherm simulate {args.kind} -> {args.out_dir} (format {args.format}, seed {args.seed})")
    print(f"{'session':24s} {'scans':>6s} {'thermal':>8s} {'noir':>6s} {'s':>6s}  content")
    for r in results:
        print(f"{r.name:24s} {r.n_scans:6d} {r.n_thermal:8d} {r.n_noir:6d} {r.seconds:6.1f}  {r.note}")
    print(f"true T_camera_laser: rvec {np.round(rvec, 5).tolist()}  tvec {np.round(tvec, 4).tolist()} m")
    for r in results:
        extra = [
            p.name for p in (r.files.target_yaml, r.files.truth_csv, r.files.truth_jsonl) if p is not None
        ]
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
    p.add_argument(
        "--format", choices=("bag", "db3", "mcap"), default=_D["fmt"], help="bag kind (default %(default)s)"
    )
    p.add_argument(
        "--seed",
        type=number(int, low=0, high=2**32 - 1),
        default=_D["seed"],
        help="random seed (default %(default)s)",
    )
    p.add_argument(
        "--poses",
        type=number(int, low=1, high=200),
        default=_D["poses"],
        help="extrinsics: still poses (default %(default)s)",
    )
    p.add_argument(
        "--views",
        type=number(int, low=1, high=500),
        default=_D["views"],
        help="intrinsics: board views (default %(default)s)",
    )
    p.add_argument(
        "--camera", choices=("thermal", "noir", "both"), default=_D["camera"], help="intrinsics camera"
    )
    p.add_argument(
        "--scenario",
        choices=("persons", "radiator_only", "multi", "lying", "all"),
        default=_D["scenario"],
        help="fusion scenario (default all; lying: with --smoke, a person lying on the floor too)",
    )
    p.add_argument(
        "--smoke",
        metavar="DENSITY",
        help="fusion in smoke: light, medium, dense or a visibility in metres (docs/simulator.md)",
    )
    p.add_argument(
        "--multi-echo",
        action="store_true",
        help="with --smoke: also write /scan_multi (sensor_msgs/MultiEchoLaserScan)",
    )
    p.add_argument(
        "--range-sigma",
        type=number(low=0.0, high=1.0, unit="m"),
        default=_D["range_sigma"],
        help="laser range noise, metres (default %(default)s)",
    )
    p.add_argument(
        "--thermal-rate",
        type=number(low=0.0, low_open=True, high=MAX_RATE_HZ, unit="Hz"),
        default=_D["thermal_rate"],
        help="thermal frame rate, Hz (default %(default)s)",
    )
    p.add_argument(
        "--noir-rate",
        type=number(low=0.0, low_open=True, high=MAX_RATE_HZ, unit="Hz"),
        default=_D["noir_rate"],
        help="NoIR frame rate, Hz (default %(default)s)",
    )
    p.add_argument("--target", help="target YAML (default: the V of two triangles at 150 degrees)")
    p.add_argument(
        "--hinge-gap",
        type=number(low=0.0, high=0.2, unit="m"),
        default=_D["hinge_gap"],
        help="slit along the hinge of the default target, m",
    )
    p.add_argument("--degenerate", action="store_true", help="extrinsics: all poses at one orientation")
    p.add_argument("--no-noir", action="store_true", help="no NoIR frames")
    p.add_argument(
        "--turn",
        type=number(low=-360.0, high=360.0),
        metavar="DEG_PER_S",
        help="fusion on a rig turning to and fro at this peak rate",
    )
    p.add_argument(
        "--thermal-latency",
        type=number(low=-1.0, high=1.0, unit="s"),
        metavar="S",
        help="thermal frames stamped this late (turning rig)",
    )
    p.add_argument(
        "--duration",
        type=number(low=0.0, low_open=True, high=120.0, unit="s"),
        help="turning rig: seconds recorded (default 10)",
    )
    p.add_argument(
        "--instant-scans", action="store_true", help="turning rig: time_increment 0 (no per-beam times)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)
    return p
