"""Fusion speed: fused frames per second on one core, and a whole-bag pass against real time.

Simulated data: the synthetic rig of tests/fusion/fusion_scenes.py (3600 beams over 360°, 382x288 thermal
frames). Run: ``.venv/bin/python benchmarks/fusion_speed.py [--frames 2000] [--bag-seconds 10]``.

1. ``FusionPipeline.process`` alone (projection, bilinear sampling, hottest, persons, tracking) for three
   scenes, single-threaded (BLAS/OpenCV threads pinned to 1; OpenCV's default is restored for step 2, as
   ``lasertherm fuse`` runs: with a frame worker the pass itself runs OpenCV on one thread).
2. ``lasertherm fuse``'s library function on a ROS 1 bag with 50 Hz scans and 25 Hz frames (``--frame-hz``
   sets other rates): opening the bag, building the pipeline, reading, decoding mono16, pairing, fusing, JSONL
   writing, without and with overlays: bag seconds per second of the whole call (wall clock and CPU time over
   the same span; the rosbags import is done before). JSONL only, without and with the frame worker
   (``workers=0`` / ``1``, :mod:`lasertherm.api.frame_worker`: a second process prepares paired frames too);
   with it, the wall clock is what counts (the CPU-time column is this process's alone; the last column
   adds the worker's, start-up included).

Both wall-clock and CPU-time (``time.process_time``, all threads; the run has one working thread, tqdm's
monitor thread sleeps) rates are printed: on a machine shared with other jobs the wall-clock rate
understates what one core does. (Until this version the wall-clock column started after the bag was opened
and the pipeline built while the CPU column included them, so CPU time looked larger than wall time.)
"""

# ruff: noqa: E402  (thread limits must be set before numpy and OpenCV are imported)
from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "fusion"))
from fusion_scenes import Scene, make_scan, make_thermal, rig_camera, rig_extrinsics

import lasertherm as lt
from lasertherm.fusion import FusionPipeline
from lasertherm.io.bags import BagWriter
from lasertherm.sensors import ThermalFrame

SCENES = {
    "one person 3 m": Scene(wall_x=6.0, persons=[(3.0, 0.2, 0.2)]),
    "three persons + radiator": Scene(
        wall_x=7.0, persons=[(1.5, -0.4, 0.2), (3.0, 0.5, 0.2), (5.0, -1.2, 0.2)], radiator=(1.5, 2.4, 0.1)
    ),
    "radiator only": Scene(wall_x=4.0, radiator=(-0.5, 0.5, 0.1)),
}


def bench_process(n_frames: int) -> list[tuple[str, float, float, float]]:
    cam, T = rig_camera(), rig_extrinsics()
    rows = []
    for name, scene in SCENES.items():
        rng = np.random.default_rng(0)
        scans = [make_scan(scene, rng, stamp_ns=k * 20_000_000) for k in range(20)]
        frame = make_thermal(scene, cam, T, rng)
        pipe = FusionPipeline(cam, T)
        pipe.process(scans[0], frame)  # warm-up (caches the in-view beams)
        best, best_cpu = np.inf, np.inf
        for _ in range(3):
            t0, c0 = time.perf_counter(), time.process_time()
            for k in range(n_frames):
                pipe.process(scans[k % len(scans)], frame)
            best = min(best, time.perf_counter() - t0)
            best_cpu = min(best_cpu, time.process_time() - c0)
        rows.append((name, n_frames / best, n_frames / best_cpu, 1e6 * best_cpu / n_frames))
    return rows


def write_speed_bag(bag: Path, seconds: float, frame_hz: float = 25.0) -> Path:
    """The bag of the pass: *three persons + radiator*, 50 Hz scans, ``frame_hz`` mono16 frames (noisy)."""
    cam, T = rig_camera(), rig_extrinsics()
    rng = np.random.default_rng(1)
    scene = SCENES["three persons + radiator"]
    base = make_thermal(scene, cam, T, rng).temperature_c
    t0 = 1_700_000_000_000_000_000
    n_scans, n_frames = int(seconds * 50), int(seconds * frame_hz)
    frame_period_ns = round(1e9 / frame_hz)
    with BagWriter(bag, "bag") as w:
        for k in range(n_scans):
            w.write_scan("/scan", make_scan(scene, rng, stamp_ns=t0 + k * 20_000_000))
        for k in range(n_frames):
            noisy = base + rng.normal(0, 0.05, base.shape).astype(np.float32)
            w.write_thermal("/thermal/image_raw", ThermalFrame(t0 + k * frame_period_ns + 2_000_000, noisy))
    return bag


def bench_bag(
    seconds: float, tmp: Path, frame_hz: float = 25.0, repeats: int = 3
) -> list[tuple[str, float, float, float, float, float, float]]:
    """Rows (outputs, fused frames/s wall, × real time wall: median, min, max, × real time CPU of this
    process (median), CPU s per bag second of both processes (median)) over ``repeats`` passes each, the
    variants alternating (so that a slow spell of a shared machine hits them alike)."""
    cam, T = rig_camera(), rig_extrinsics()
    bag = write_speed_bag(tmp / "speed.bag", seconds, frame_hz)
    lt.open_recording(bag)  # the one-time import of rosbags is not part of a pass
    variants = (
        ("JSONL only, no frame worker", None, 0),
        ("JSONL only, frame worker", None, 1),
        ("JSONL + overlay PNGs, no frame worker", str(tmp / "ov"), 0),
    )
    walls: dict[str, list[float]] = {v[0]: [] for v in variants}
    cpus: dict[str, list[float]] = {v[0]: [] for v in variants}
    alls: dict[str, list[float]] = {v[0]: [] for v in variants}
    fused = 0
    for _ in range(repeats):
        for label, overlay, workers in variants:
            w0, c0, k0 = time.perf_counter(), time.process_time(), _children_cpu_s()
            s = lt.fuse_to_files(bag, cam, T, tmp / "det.jsonl", overlay_dir=overlay, workers=workers)
            cpus[label].append(time.process_time() - c0)
            alls[label].append(time.process_time() - c0 + _children_cpu_s() - k0)
            walls[label].append(time.perf_counter() - w0)
            fused = s.frames_fused
    rows = []
    for label, _o, _w in variants:
        wall = np.asarray(walls[label])
        rows.append(
            (
                label,
                fused / float(np.median(wall)),
                seconds / float(np.median(wall)),
                seconds / float(wall.max()),
                seconds / float(wall.min()),
                seconds / float(np.median(cpus[label])),
                float(np.median(alls[label])) / seconds,
            )
        )
    return rows


def _children_cpu_s() -> float:
    """CPU time of the finished child processes (the frame worker, once joined), seconds."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=2000)
    ap.add_argument("--bag-seconds", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=5, help="passes per bag-pass variant (medians, range)")
    ap.add_argument(
        "--frame-hz",
        default="25",
        help="thermal frame rates of the bag pass, comma-separated (25: the strict case; 10: lasertherm "
        "simulate's default and a 9 Hz export-class camera's order)",
    )
    args = ap.parse_args()
    cv_default = cv2.getNumThreads()
    cv2.setNumThreads(1)
    print("FusionPipeline.process, 3600 beams, 382x288 frame, one core")
    print("| scene | frames/s (wall) | frames/s (CPU time) | CPU µs/frame |\n|---|---:|---:|---:|")
    for name, fps, fps_cpu, us in bench_process(args.frames):
        print(f"| {name} | {fps:.0f} | {fps_cpu:.0f} | {us:.0f} |")
    cv2.setNumThreads(cv_default)  # the bag pass as `lasertherm fuse` runs it (OpenCV's own thread count)
    for frame_hz in (float(f) for f in args.frame_hz.split(",")):
        with tempfile.TemporaryDirectory() as tmp:
            print(
                f"\nbag pass ({args.bag_seconds:.0f} s recording: 50 Hz scans, "
                f"{frame_hz:g} Hz mono16 frames, ROS 1 .bag)"
            )
            print(
                f"| outputs ({args.repeats} passes each, medians) | fused frames/s (wall) "
                "| × real time (wall) | min … max | × real time (CPU time, this process) "
                "| CPU s per bag second, both processes |"
            )
            print("|---|---:|---:|---:|---:|---:|")
            for label, fps, rt, lo, hi, rt_cpu, cpu_all in bench_bag(
                args.bag_seconds, Path(tmp), frame_hz, args.repeats
            ):
                print(
                    f"| {label} | {fps:.0f} | {rt:.1f} | {lo:.1f} … {hi:.1f} | {rt_cpu:.1f} | {cpu_all:.3f} |"
                )


if __name__ == "__main__":
    main()
