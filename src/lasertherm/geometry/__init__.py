"""Geometry: rigid transforms (``T_<to>_<from>``) and camera models (plumb_bob, rational_polynomial,
equidistant). Pure numpy / OpenCV; imports nothing else of lasertherm but :mod:`lasertherm.errors`.
"""

from lasertherm.geometry.camera import CameraModel, camera_from_camera_info
from lasertherm.geometry.transforms import RigidTransform, is_rotation

__all__ = ["CameraModel", "RigidTransform", "camera_from_camera_info", "is_rotation"]
