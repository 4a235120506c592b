#!/usr/bin/python3
"""Regenerate src/lasertherm/data/ros1_message_definitions.json from Debian's ROS 1 message packages.

`rosbag record` stores, per connection, the publisher's full message definition (genpy's ``_full_text``: the
.msg text with its comments, then every dependent type after a line of 80 '=' and ``MSG: <type>``) and its
md5sum; `rosbag check` compares the stored text with the installed one (``_full_text.strip()``) and lists a
migration when they differ. lasertherm's ROS 1 bag writer stores these texts so that ``rosbag check`` trusts
its bags. The definitions are ROS's message interfaces (common_msgs / std_msgs, BSD-3-Clause).

Run with Debian's python (`/usr/bin/python3 scripts/ros1-message-definitions.py`) after
`scripts/install-ros1.sh`.
"""

import importlib
import json
import pathlib

TYPES = [
    "sensor_msgs/LaserScan",
    "sensor_msgs/MultiEchoLaserScan",
    "sensor_msgs/Image",
    "sensor_msgs/CameraInfo",
    "std_msgs/String",
]

out = {}
for name in TYPES:
    pkg, msg = name.split("/")
    cls = getattr(importlib.import_module(f"{pkg}.msg"), msg)
    out[name] = {"md5sum": cls._md5sum, "definition": cls._full_text}
path = (
    pathlib.Path(__file__).resolve().parents[1]
    / "src"
    / "lasertherm"
    / "data"
    / "ros1_message_definitions.json"
)
path.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n", encoding="utf-8")
print(f"wrote {path} ({len(out)} types)")
