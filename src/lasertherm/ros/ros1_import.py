"""Finding and importing ROS 1's Python packages (rospy, genpy and the message packages) for the node.

:func:`import_ros1` is the only place lasertherm imports ROS, and only when called (``lasertherm ros1-node``),
so ``import lasertherm`` and everything else work without ROS. Debian's ``python3-rospy`` & co. install
pure-Python packages into ``/usr/lib/python3/dist-packages`` for the system Python (3.11 on Debian 12): when
``rospy`` is not importable, that folder (and ``/opt/ros/*/lib/python3/dist-packages``) is appended at the
*end* of ``sys.path``, so the venv's python (same ABI) finds rospy there while numpy, OpenCV and PyYAML still
come from the venv. Re-exported by :mod:`lasertherm.ros.node`.
"""

from __future__ import annotations

import glob
import importlib
import os
import sys
from dataclasses import dataclass
from types import ModuleType

from lasertherm.errors import LaserthermError

INSTALL_HINT = (
    "ROS 1 (rospy) is not installed; on Debian/Ubuntu run `sudo scripts/install-ros1.sh` (apt-get install "
    "ros-core python3-rospy python3-sensor-msgs python3-visualization-msgs "
    "python3-tf2-msgs) or source a ROS Noetic setup.bash"
)

#: Where Debian (``/usr/lib/python3/dist-packages``) and ROS Noetic binaries (``/opt/ros/noetic``) put rospy.
ROS1_PYTHON_DIRS: tuple[str, ...] = ("/usr/lib/python3/dist-packages", "/opt/ros/*/lib/python3/dist-packages")

#: The ROS 1 modules the node uses, as attribute names of :class:`Ros1Modules`.
_ROS_MODULES: dict[str, str] = {
    "rospy": "rospy",
    "genpy": "genpy",
    "sensor_msgs": "sensor_msgs.msg",
    "std_msgs": "std_msgs.msg",
    "geometry_msgs": "geometry_msgs.msg",
    "visualization_msgs": "visualization_msgs.msg",
    "tf2_msgs": "tf2_msgs.msg",
}


class RosUnavailableError(LaserthermError):
    """ROS 1 Python packages are missing."""


@dataclass(frozen=True)
class Ros1Modules:
    """The imported ROS 1 modules (rospy and the message packages' ``.msg`` modules)."""

    rospy: ModuleType
    genpy: ModuleType
    sensor_msgs: ModuleType
    std_msgs: ModuleType
    geometry_msgs: ModuleType
    visualization_msgs: ModuleType
    tf2_msgs: ModuleType


def ros1_python_dirs() -> list[str]:
    """Existing folders that may hold ROS 1's Python packages (see :data:`ROS1_PYTHON_DIRS`)."""
    found: list[str] = []
    for pattern in ROS1_PYTHON_DIRS:
        found += sorted(d for d in glob.glob(pattern) if os.path.isdir(d))
    return found


def import_ros1() -> Ros1Modules:
    """Import rospy & co.; if missing, append :func:`ros1_python_dirs` to the end of ``sys.path`` and retry.

    Raises :class:`RosUnavailableError` (one line telling how to install ROS 1) when they cannot be found.
    """
    try:
        return _import_all()
    except ImportError:
        pass
    for d in ros1_python_dirs():
        if d not in sys.path:
            sys.path.append(d)
    try:
        return _import_all()
    except ImportError as err:
        raise RosUnavailableError(f"{INSTALL_HINT} (import failed: {err})") from err


def _import_all() -> Ros1Modules:
    return Ros1Modules(**{k: importlib.import_module(v) for k, v in _ROS_MODULES.items()})
