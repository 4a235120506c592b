#!/bin/sh
# Install the Debian ROS 1 packages that `lasertherm ros1-node` and tests/ros/test_ros1_node.py need.
# Idempotent: does nothing when every package is already installed; otherwise runs `apt-get update` once
# and `apt-get install`. Needs root (or sudo) and apt-get. Exit status 0 when the packages are installed
# afterwards, 1 otherwise (the ROS 1 integration test then skips with a message).
# The packages install for Debian's /usr/bin/python3; docs/ros.md tells how the venv python uses them.
set -eu
# The node needs the first line; the tests check interop with ROS's own tools from the second line:
# tf2_ros (lookupTransform), rosbag (check, play), check_urdf, camera_calibration_parsers.
PACKAGES="ros-core python3-rospy python3-sensor-msgs python3-std-msgs python3-geometry-msgs \
python3-visualization-msgs python3-tf2-msgs \
python3-tf2-ros python3-rosbag liburdfdom-tools python3-camera-calibration-parsers"

missing=""
for p in $PACKAGES; do
    if [ "$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)" != "install ok installed" ]; then
        missing="$missing $p"
    fi
done
if [ -z "$missing" ]; then
    echo "install-ros1: ROS 1 packages already installed" >&2
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "install-ros1: apt-get not found; install ROS 1 Noetic (rospy, sensor_msgs, visualization_msgs, tf2_msgs, tf2_ros, rosbag, urdfdom tools, camera_calibration_parsers) by hand:$missing" >&2
    exit 1
fi
SUDO=""
if [ "$(id -u)" != 0 ]; then
    if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
        SUDO="sudo -n"
    else
        echo "install-ros1: not root; run: sudo apt-get install -y --no-install-recommends$missing" >&2
        exit 1
    fi
fi
echo "install-ros1: installing$missing (apt-get, about 40 s)" >&2
export DEBIAN_FRONTEND=noninteractive
if ! $SUDO apt-get update -qq >/dev/null; then
    echo "install-ros1: apt-get update failed; no ROS 1 packages installed" >&2
    exit 1
fi
# shellcheck disable=SC2086
if ! $SUDO apt-get install -y -qq --no-install-recommends $missing >/dev/null; then
    echo "install-ros1: apt-get install failed for:$missing" >&2
    exit 1
fi
echo "install-ros1: done" >&2
