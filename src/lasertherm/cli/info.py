"""``lasertherm info``: what a bag holds (topics, types, counts, time span)."""

from __future__ import annotations

import argparse
from typing import Any

from lasertherm.io.bags import open_bag


def run(args: argparse.Namespace) -> int:
    with open_bag(args.bag) as bag:
        topics = bag.topics()
        kind = "ROS 1" if bag.is_ros1 else "ROS 2"
        span = (bag.end_ns - bag.start_ns) * 1e-9
        print(f"{args.bag}: {kind} bag, {len(topics)} topics, {span:.2f} s")
        width = max((len(t) for t in topics), default=5)
        for topic, msgtype in sorted(topics.items()):
            print(f"  {topic:<{width}}  {bag.message_count(topic):8d}  {msgtype}")
        for note in bag.skipped:
            print(f"  note: {note}")
    return 0


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p: argparse.ArgumentParser = sub.add_parser("info", help="topics, message counts and time span of a bag")
    p.add_argument("bag", metavar="BAG", help="ROS 1 .bag file or ROS 2 bag folder")
    p.set_defaults(func=run)
    return p
