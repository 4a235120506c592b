"""Instructions of a ``fuse`` pass: what the pass costs this process, counted, not timed.

Wall-clock and CPU-time rates (``benchmarks/fusion_speed.py``) move by 10–20 % on a shared virtual machine
and by 1.6–2x between quiet spells; a speed change of a few per cent cannot be seen in them. This counts the
instructions the process executes (``valgrind --tool=callgrind``, Debian's ``valgrind``; about 50x slower
than running) for one ``lasertherm.fuse_to_files`` pass over the speed bag of ``fusion_speed.py`` (10 s:
50 Hz scans, 25 Hz mono16 frames, three persons + radiator), minus a run that only starts, imports and opens
the bag. With the frame worker (``--workers 1``) the count is this process's share when the worker
prepares every frame (each paired frame is handed to it, waiting until it is free, and its results are
waited for), so that the count does not depend on how the two processes were scheduled; in a real pass
this process prepares about half of the frames itself (:mod:`lasertherm.api.frame_worker`). Counts are
deterministic to ≈ 0.01 % run to run (``PYTHONHASHSEED=0``).

Run: ``.venv/bin/python benchmarks/fusion_instructions.py [--workers 1,0] [--bag-seconds 10]
[--root OTHER_CHECKOUT]`` (``--root``: count another checkout's ``src`` with the same bag, for an A/B).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[0] / "tests" / "fusion"))
sys.path.insert(0, str(HERE))

_PASS = r"""
import sys
sys.path.insert(0, sys.argv[1])
sys.path.insert(0, sys.argv[2])
from pathlib import Path
from fusion_scenes import rig_camera, rig_extrinsics
import lasertherm as lt
import lasertherm.api.frame_worker as fw
import lasertherm.api.fusion_run  # what a pass imports, in the start-up run too (lasertherm.api is lazy)

bag, n_pass, workers = Path(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
lt.open_recording(bag)
fw.WAIT_S = 600.0
_free = fw.FrameWorker.free.fget


def free(self):  # every frame to the worker (wait until it is free): the count does not depend on scheduling
    if self._conn is not None and not self._ready:
        self._conn.poll(600.0)
        self._receive()
    if len(self._flight) >= fw.IN_FLIGHT:
        self._receive(600.0)
    return _free(self)


fw.FrameWorker.free = property(free)
for _ in range(n_pass):
    s = lt.fuse_to_files(bag, rig_camera(), rig_extrinsics(), bag.with_suffix(".jsonl"), workers=workers)
    if workers and s.worker_frames != s.frames_fused:
        raise SystemExit(f"only {s.worker_frames} of {s.frames_fused} frames went to the worker")
"""


def count(src: Path, bag: Path, n_pass: int, workers: int) -> int:
    """Instructions of the parent process of one run (``n_pass`` passes after the start)."""
    env = dict(os.environ, PYTHONHASHSEED="0", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    cmd = [
        "valgrind",
        "--tool=callgrind",
        "--callgrind-out-file=/dev/null",
        sys.executable,
        "-c",
        _PASS,
        str(src),
        str(HERE.parents[0] / "tests" / "fusion"),
        str(bag),
        str(n_pass),
        str(workers),
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    pid_refs = re.findall(r"==(\d+)== I\s+refs:\s+([\d,]+)", out.stderr)
    if out.returncode != 0 or not pid_refs:
        raise SystemExit(f"the counted run failed: {out.stderr.strip().splitlines()[-1:]}")
    # the parent's summary (the worker, a fork, prints its own with another pid)
    parent = min(int(p) for p, _ in pid_refs)
    return next(int(r.replace(",", "")) for p, r in pid_refs if int(p) == parent)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", default="1,0", help="frame worker off (0) / on (1), comma-separated")
    ap.add_argument("--bag-seconds", type=float, default=10.0)
    ap.add_argument("--root", action="append", default=[], help="another checkout to count (repeatable)")
    args = ap.parse_args()
    if shutil.which("valgrind") is None:
        raise SystemExit("valgrind is not installed; apt-get install valgrind")
    from fusion_speed import write_speed_bag

    roots = [HERE.parents[0], *(Path(r).resolve() for r in args.root)]
    with tempfile.TemporaryDirectory() as d:
        bag = write_speed_bag(Path(d) / "speed.bag", args.bag_seconds)
        n_frames = round(args.bag_seconds * 25)
        print(f"instructions of one fuse pass ({args.bag_seconds:g} s bag, {n_frames} frames), this process")
        print("| checkout | frame worker | G instructions per pass | M per frame |")
        print("|---|---|---:|---:|")
        for root in roots:
            for w in (int(x) for x in args.workers.split(",")):
                start = count(root / "src", bag, 0, w)
                one = count(root / "src", bag, 1, w)
                per_pass = one - start
                worker = "yes" if w else "no"
                g, m = per_pass / 1e9, per_pass / n_frames / 1e6
                print(f"| {root.name} | {worker} | {g:.3f} | {m:.2f} |")


if __name__ == "__main__":
    main()
