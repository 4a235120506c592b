"""Benchmark: reading damaged bags record by record (lasertherm.io.ros1_salvage / ros2_salvage).

Writes one synthetic recording (3600-beam scans at 50 Hz and 382x288 mono16 thermal frames at 10 Hz) as a
ROS 1 ``.bag``, a ROS 2 sqlite ``.db3`` and a ROS 2 ``.mcap`` bag, then for each kind reads

- the intact bag (the indexed reader of rosbags),
- the bag cut off at half its size (the index is lost: record-by-record salvage),
- for ROS 2, the intact storage file without ``metadata.yaml`` (salvage of a killed recorder's output),

and prints a markdown table: size, scans and frames recovered, time to open and to stream all scans and
frames, and the read rate. Synthetic data (no simulator: constant scenes, the point is the IO).

Usage: ``.venv/bin/python benchmarks/salvage.py [--seconds 60]``
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from lasertherm.io.bags import BagWriter, open_bag
from lasertherm.sensors import LaserScan, ThermalFrame

T0 = 1_700_000_000_000_000_000


def write(path: Path, fmt: str, seconds: float) -> None:
    rng = np.random.default_rng(0)
    ranges = rng.uniform(0.5, 10.0, 3600)
    frame = rng.normal(21.0, 0.1, (288, 382)).astype(np.float32)
    with BagWriter(path, fmt) as w:
        for i in range(int(seconds * 50)):
            stamp = T0 + i * 20_000_000
            w.write_scan("/scan", LaserScan(stamp, -np.pi, 2 * np.pi / 3600, ranges, range_max=30.0))
            if i % 5 == 0:
                w.write_thermal("/thermal/image_raw", ThermalFrame(stamp + 1, frame))


def storage(bag: Path) -> Path:
    return bag if bag.is_file() else next(f for f in bag.iterdir() if f.suffix in (".db3", ".mcap"))


def size_mb(bag: Path) -> float:
    files = [bag] if bag.is_file() else list(bag.iterdir())
    return sum(f.stat().st_size for f in files) / 1e6


def measure(bag: Path) -> tuple[int, int, float, float, bool]:
    t0 = time.perf_counter()
    with open_bag(bag) as b:
        t1 = time.perf_counter()
        n_scans = sum(1 for _ in b.scans("/scan"))
        n_frames = sum(1 for _ in b.thermal("/thermal/image_raw"))
        damaged = b.damaged or bool(b.skipped)
    t2 = time.perf_counter()
    return n_scans, n_frames, t1 - t0, t2 - t1, damaged


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="length of the recording (default 60 s)")
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="salvage-bench-"))
    try:
        print(
            f"recording: {args.seconds:g} s, {int(args.seconds * 50)} scans of 3600 beams, "
            f"{int(args.seconds * 10)} thermal frames 382x288 mono16\n"
        )
        print("| kind | case | size MB | scans | frames | open s | stream s | MB/s |")
        print("|---|---|---:|---:|---:|---:|---:|---:|")
        for fmt in ("bag", "db3", "mcap"):
            full = root / ("full.bag" if fmt == "bag" else f"full_{fmt}")
            write(full, fmt, args.seconds)
            cases = [("intact", full)]
            cut = root / ("cut.bag" if fmt == "bag" else f"cut_{fmt}")
            shutil.copytree(full, cut) if full.is_dir() else shutil.copy(full, cut)
            data = storage(cut).read_bytes()
            storage(cut).write_bytes(data[: len(data) // 2])
            cases.append(("cut at 50 %", cut))
            if fmt != "bag":
                nometa = root / f"nometa_{fmt}"
                shutil.copytree(full, nometa)
                (nometa / "metadata.yaml").unlink()
                cases.append(("no metadata.yaml", nometa))
            for name, bag in cases:
                mb = size_mb(bag)
                n_scans, n_frames, t_open, t_stream, _ = measure(bag)
                rate = mb / max(t_open + t_stream, 1e-9)
                print(
                    f"| {fmt} | {name} | {mb:.0f} | {n_scans} | {n_frames} | {t_open:.2f} | {t_stream:.2f} "
                    f"| {rate:.0f} |"
                )
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
