"""Fixtures for the fusion tests (simulated data: the synthetic rig of fusion_scenes.py)."""

from __future__ import annotations

import pytest
from fusion_scenes import rig_camera, rig_extrinsics

from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform


@pytest.fixture(scope="session")
def camera() -> CameraModel:
    return rig_camera()


@pytest.fixture(scope="session")
def T_camera_laser() -> RigidTransform:
    return rig_extrinsics()
