"""ROS adapters: the live ROS 1 node (:mod:`lasertherm.ros.node`, imported only by ``lasertherm ros1-node``).

The node's parts: :mod:`.ros1_import` (finding rospy), :mod:`.params` (``~name`` parameters),
:mod:`.messages` (ROS 1 messages in, the ``~detections`` line out), :mod:`.live` (Foxglove live view),
:mod:`.launch_package` (the roslaunch launcher package) and :mod:`.node` (the node itself; re-exports all).
The TF text exports (URDF joint, ``static_transform_publisher``) are pure and live in
:mod:`lasertherm.io.tf_export`. This package imports no ROS at import time.
"""

__all__ = ["launch_package", "live", "messages", "node", "params", "ros1_import"]
