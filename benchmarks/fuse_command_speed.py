"""``lasertherm fuse`` as a user runs it: a fresh interpreter per pass, start-up included, against real time.

``benchmarks/fusion_speed.py`` and ``benchmarks/fusion_ab.py`` time passes inside one warm process; a user's
``time lasertherm fuse run.bag ...`` also pays the interpreter's start and every import (numpy, OpenCV, SciPy,
rosbags, ours), once per command — on a 10 s bag as much as a third of the whole. This runs the command
(``python -m lasertherm.cli.main fuse BAG --camera --extrinsics -o``) in a new process for each pass, over the
speed bag of ``fusion_speed.py`` (simulated: three persons + radiator, 50 Hz scans of 3600 beams, 382×288
mono16 frames) of each length and frame rate asked for, and prints per checkout the median wall time, the
CPU time of the command and its children (the frame worker), the start-up alone (``import
lasertherm.cli.fuse`` in a new interpreter, CPU) and the real-time factor (bag seconds / wall seconds).

Checkouts (``--root``, each with ``src/lasertherm``; default: this one) are run alternately, round by round,
so that each sees the same spells of a shared machine's pace.

    .venv/bin/python benchmarks/fuse_command_speed.py [--root A --root B] [--rounds 5] \\
        [--bag-seconds 10,30] [--frame-hz 25,10] [--workers auto]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parents[0] / "tests" / "fusion"))

from fusion_scenes import rig_camera, rig_extrinsics  # noqa: E402
from fusion_speed import write_speed_bag  # noqa: E402

from lasertherm.io.camera_yaml import save_camera_yaml  # noqa: E402
from lasertherm.io.files import dump_yaml, write_text_atomic  # noqa: E402


def _children_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """(wall s, CPU s of the process and its children) of one command."""
    c0, t0 = _children_cpu_s(), time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0, _children_cpu_s() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--root", action="append", type=Path, help="checkout to run (repeatable; default: this)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--bag-seconds", default="10,30")
    ap.add_argument("--frame-hz", default="25,10")
    ap.add_argument("--workers", default="auto", choices=("auto", "0", "1"))
    args = ap.parse_args()
    roots = [r.resolve() for r in (args.root or [HERE.parent])]
    for r in roots:
        if not (r / "src" / "lasertherm").is_dir():
            raise SystemExit(f"{r}: no src/lasertherm there; give checkouts of lasertherm with --root")
    lengths = [float(v) for v in args.bag_seconds.split(",")]
    rates = [float(v) for v in args.frame_hz.split(",")]
    with tempfile.TemporaryDirectory(prefix="lt-fuse-cmd-") as tmp_s:
        tmp = Path(tmp_s)
        cam_yaml, ext_yaml = tmp / "thermal.yaml", tmp / "extrinsics.yaml"
        save_camera_yaml(rig_camera(), cam_yaml)
        write_text_atomic(ext_yaml, dump_yaml({"T_camera_laser": rig_extrinsics().matrix.tolist()}))
        bags = {
            (s, hz): write_speed_bag(tmp / f"speed_{s:g}s_{hz:g}hz.bag", s, hz)
            for s in lengths
            for hz in rates
        }
        out = tmp / "out.jsonl"
        walls: dict[tuple[Path, float, float], list[float]] = {}
        cpus: dict[tuple[Path, float, float], list[float]] = {}
        starts: dict[Path, list[float]] = {}
        for _ in range(args.rounds):
            for root in roots:
                env = {**os.environ, "PYTHONPATH": str(root / "src")}
                _, cpu = _timed([sys.executable, "-c", "import lasertherm.cli.fuse"], env)
                starts.setdefault(root, []).append(cpu)
                for (s, hz), bag in bags.items():
                    cmd = [
                        sys.executable,
                        "-m",
                        "lasertherm.cli.main",
                        "fuse",
                        str(bag),
                        "--camera",
                        str(cam_yaml),
                    ]
                    cmd += [
                        "--extrinsics",
                        str(ext_yaml),
                        "-o",
                        str(out),
                        "--force",
                        "--workers",
                        args.workers,
                    ]
                    wall, cpu = _timed(cmd, env)
                    walls.setdefault((root, s, hz), []).append(wall)
                    cpus.setdefault((root, s, hz), []).append(cpu)
    print(f"lasertherm fuse, a new process per pass, --workers {args.workers}, {args.rounds} rounds; load "
          f"{os.getloadavg()[0]:.1f} at the end")  # fmt: skip
    print("| checkout | start-up CPU s | bag | frames | wall s (median, range) | CPU s | real-time factor |")
    print("|---|---:|---|---:|---:|---:|---:|")
    for root in roots:
        st = statistics.median(starts[root])
        for s in lengths:
            for hz in rates:
                w, c = walls[(root, s, hz)], cpus[(root, s, hz)]
                wm = statistics.median(w)
                print(
                    f"| {root.name} | {st:.2f} | {s:g} s | {hz:g} Hz | {wm:.2f} ({min(w):.2f}–{max(w):.2f})"
                    f" | {statistics.median(c):.2f} | {s / wm:.1f}× |"
                )


if __name__ == "__main__":
    main()
