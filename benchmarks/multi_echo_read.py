"""Reading sensor_msgs/MultiEchoLaserScan: milliseconds per scan, rosbags' deserialiser + ``scan_from_msg``
(what ``fuse`` did before) against the wire-bytes reader ``lasertherm.io.multi_echo_wire`` (what ``fuse`` and
the ROS 1 node use), for ROS 1 and ROS 2 (CDR) bytes.

Messages: generated (simulated data), 3600 beams with 1-3 echoes each and intensities, serialised by
rosbags. With ``--bag PATH --topic T`` also the whole bag read path (``BagReader.scans``, what ``fuse`` reads)
with and without the wire reader. Run: ``.venv/bin/python benchmarks/multi_echo_read.py [--repeat 20]
[--bag smoke_medium_walk.bag --topic /scan_multi --max-scans 200]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore

from lasertherm.io.bags import BagReader, open_bag, scan_from_msg
from lasertherm.io.multi_echo_wire import multi_echo_scan_from_cdr_bytes, multi_echo_scan_from_ros1_bytes

MSGTYPE = "sensor_msgs/msg/MultiEchoLaserScan"


def message(ts: Any, n: int, seed: int) -> Any:
    rng = np.random.default_rng(seed)
    echo = ts.types["sensor_msgs/msg/LaserEcho"]
    counts = rng.integers(1, 4, n)
    ranges = [echo(echoes=np.sort(rng.uniform(0.05, 12, c)).astype(np.float32)) for c in counts]
    intens = [echo(echoes=rng.uniform(0, 1000, c).astype(np.float32)) for c in counts]
    stamp = ts.types["builtin_interfaces/msg/Time"](sec=1_700_000_000, nanosec=0)
    header_type = ts.types["std_msgs/msg/Header"]
    extra = {"seq": 1} if "seq" in header_type.__dataclass_fields__ else {}
    header = header_type(stamp=stamp, frame_id="laser", **extra)
    return ts.types[MSGTYPE](
        header=header, angle_min=-np.pi, angle_max=np.pi, angle_increment=2 * np.pi / n, time_increment=1e-5,
        scan_time=0.02, range_min=0.1, range_max=30.0, ranges=ranges, intensities=intens,
    )  # fmt: skip


def ms_per_call(f: Callable[[], Any], repeat: int) -> float:
    f()
    t0 = time.perf_counter()
    for _ in range(repeat):
        f()
    return (time.perf_counter() - t0) / repeat * 1e3


def bag_ms_per_scan(path: str, topic: str, wire: bool, max_scans: int) -> tuple[float, int]:
    original = BagReader._multi_echo_wire
    if not wire:
        BagReader._multi_echo_wire = lambda self, topic: None  # type: ignore[method-assign]
    try:
        with open_bag(path) as bag:
            t0 = time.perf_counter()
            n = 0
            for _ in bag.scans(topic):
                n += 1
                if n == max_scans:
                    break
            return (time.perf_counter() - t0) / max(n, 1) * 1e3, n
    finally:
        BagReader._multi_echo_wire = original  # type: ignore[method-assign]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--beams", type=int, default=3600)
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--bag", help="also time BagReader.scans on this bag")
    ap.add_argument("--topic", default="/scan_multi")
    ap.add_argument("--max-scans", type=int, default=200, help="scans read from --bag")
    args = ap.parse_args()
    print(f"ms per sensor_msgs/MultiEchoLaserScan of {args.beams} beams (1-3 echoes, intensities)")
    print(f"{'bytes':<8} {'deserialise':>12} {'+ convert':>10} {'= rosbags':>10} {'wire reader':>12}")
    rows = [
        ("ROS 1", get_typestore(Stores.ROS1_NOETIC), "ros1", multi_echo_scan_from_ros1_bytes),
        ("CDR", get_typestore(Stores.ROS2_HUMBLE), "cdr", multi_echo_scan_from_cdr_bytes),
    ]
    for name, ts, kind, wire in rows:
        msg = message(ts, args.beams, 0)
        raw = bytes(getattr(ts, f"serialize_{kind}")(msg, MSGTYPE))
        deser = getattr(ts, f"deserialize_{kind}")
        d = ms_per_call(lambda: deser(raw, MSGTYPE), args.repeat)  # noqa: B023
        c = ms_per_call(lambda: scan_from_msg(msg), args.repeat)  # noqa: B023
        w = ms_per_call(lambda: wire(raw), args.repeat)  # noqa: B023
        print(f"{name:<8} {d:>12.1f} {c:>10.1f} {d + c:>10.1f} {w:>12.1f}")
    if args.bag:
        for wire_on in (False, True):
            ms, n = bag_ms_per_scan(args.bag, args.topic, wire_on, args.max_scans)
            how = "wire reader" if wire_on else "rosbags deserialiser"
            print(f"BagReader.scans({args.topic}) of {args.bag}, {how}: {ms:.1f} ms per scan ({n} scans)")


if __name__ == "__main__":
    main()
