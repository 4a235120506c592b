"""ROS adapters: the live ROS 1 node (:mod:`lasertherm.ros.node`, imported only by ``lasertherm ros1-node``).

The TF text exports (URDF joint, ``static_transform_publisher``) are pure and live in
:mod:`lasertherm.io.tf_export`. This package imports no ROS at import time.
"""

__all__ = ["node"]
