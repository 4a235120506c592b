"""Alternated A/B of ``fuse`` passes: two (or more) checkouts over the same bag, in the same minutes.

This virtual machine's pace moves by ±20 % within minutes and by up to 2x between spells, so two versions
of the code compare only when their passes are interleaved. Each round runs every checkout in its own
Python process (importing that checkout's ``src``): one warm-up pass, then ``--passes`` timed passes of
``lasertherm.fuse_to_files`` over the speed bag of ``benchmarks/fusion_speed.py`` (simulated: *three
persons + radiator*, 50 Hz scans of 3600 beams, 382x288 mono16 frames at ``--frame-hz``). The table gives
per checkout the median wall time of all its passes with their range, × real time, this process's CPU time
and how many frames the worker prepared.

Run: ``.venv/bin/python benchmarks/fusion_ab.py ROOT_A ROOT_B [--rounds 5] [--passes 4] [--workers 1]
[--frame-hz 25] [--bag-seconds 10]`` (a ROOT is a checkout, e.g. ``git worktree add --detach /tmp/base
764cfb3``). Give the benchmark the machine (``nice -n -15`` as root when other jobs run: their CPU share then
stays small; the VM's own pace still moves).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

_PASSES = r"""
import json, sys, time
from pathlib import Path
root, tests, bag, passes, workers = sys.argv[1:6]
sys.path.insert(0, root + "/src")
sys.path.insert(0, tests)
import lasertherm as lt
from fusion_scenes import rig_camera, rig_extrinsics
cam, T = rig_camera(), rig_extrinsics()
bag, out = Path(bag), Path(bag).with_suffix(".jsonl")
lt.fuse_to_files(bag, cam, T, out, workers=int(workers))
rows = []
for _ in range(int(passes)):
    t0, c0 = time.perf_counter(), time.process_time()
    s = lt.fuse_to_files(bag, cam, T, out, workers=int(workers))
    rows.append((time.perf_counter() - t0, time.process_time() - c0, s.worker_frames))
print(json.dumps(rows))
"""


def _describe(root: Path) -> str:
    """``root`` with its commit (short hash, ``+`` when its tree has changes)."""
    try:
        rev = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return str(root)
    return f"{root} ({rev}{'+' if dirty else ''})"


def run(
    roots: list[Path], bag: Path, rounds: int, passes: int, workers: int
) -> dict[Path, list[list[float]]]:
    """Per root, ``[wall_s, cpu_s, worker_frames]`` of every timed pass, the roots alternating per round."""
    tests = str(HERE.parent / "tests" / "fusion")
    got: dict[Path, list[list[float]]] = {r: [] for r in roots}
    for _ in range(rounds):
        for root in roots:
            p = subprocess.run(
                [sys.executable, "-c", _PASSES, str(root), tests, str(bag), str(passes), str(workers)],
                capture_output=True,
                text=True,
                check=False,
            )
            if p.returncode != 0:
                raise SystemExit(f"fusion_ab: {root} failed: {p.stderr.strip().splitlines()[-1:]}")
            got[root] += json.loads(p.stdout.strip().splitlines()[-1])
    return got


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("roots", nargs="+", type=Path, help="checkouts to compare (each with src/lasertherm)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--passes", type=int, default=4, help="timed passes per checkout and round")
    ap.add_argument("--workers", type=int, default=1, choices=(0, 1))
    ap.add_argument("--frame-hz", type=float, default=25.0)
    ap.add_argument("--bag-seconds", type=float, default=10.0)
    args = ap.parse_args()
    for root in args.roots:
        if not (root / "src" / "lasertherm").is_dir():
            raise SystemExit(f"fusion_ab: {root} has no src/lasertherm; give checkouts of this repository")
    from fusion_speed import write_speed_bag

    with tempfile.TemporaryDirectory() as tmp:
        bag = write_speed_bag(Path(tmp) / "speed.bag", args.bag_seconds, args.frame_hz)
        got = run(args.roots, bag, args.rounds, args.passes, args.workers)
    print(
        f"fuse passes over a {args.bag_seconds:g} s bag (50 Hz scans, {args.frame_hz:g} Hz mono16 frames), "
        f"workers={args.workers}, {args.rounds} rounds x {args.passes} passes, alternated"
    )
    print(
        "| checkout | wall s, median (min … max) | × real time | CPU s, this process | frames by the worker |"
    )
    print("|---|---:|---:|---:|---:|")
    for root, rows in got.items():
        wall = [r[0] for r in rows]
        med = statistics.median(wall)
        cpu = statistics.median(r[1] for r in rows)
        by_worker = statistics.median(r[2] for r in rows)
        print(
            f"| {_describe(root)} | {med:.3f} ({min(wall):.3f} … {max(wall):.3f}) "
            f"| {args.bag_seconds / med:.1f} | {cpu:.3f} | {by_worker:.0f} |"
        )


if __name__ == "__main__":
    main()
