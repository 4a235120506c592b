"""ThermalPersons lookups read the detection grid: the same answers as on the full-resolution label and rim
images (simulated data: synthetic scenes of fusion_scenes.py, frames of several sizes)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from fusion_scenes import Scene, make_thermal, rig_extrinsics

from lasertherm.fusion.config import FusionConfig
from lasertherm.fusion.thermal_persons import ThermalPersonDetector
from lasertherm.geometry.camera import CameraModel


@pytest.mark.parametrize("size", [(382, 288), (401, 301), (160, 120)])
def test_grid_lookups_equal_full_resolution(size: tuple[int, int]) -> None:
    w, h = size
    cam = CameraModel.from_fov(w, h, np.radians(62.0), np.radians(49.0))
    T = rig_extrinsics()
    scene = Scene(wall_x=6.0, persons=[(2.0, -0.3, 0.2), (3.5, 0.6, 0.2)], radiator=(1.0, 2.0, 0.1))
    frame = make_thermal(scene, cam, T, np.random.default_rng(0))
    cfg = FusionConfig()
    found = ThermalPersonDetector(cam, T, cfg.band_c, cfg.rim_px, cfg.thermal).detect(frame.temperature_c)
    assert found.blobs, "the scene's persons are found"
    labels, rim = found.labels, found.rim
    assert labels.shape == (h, w) and rim is not None and rim.shape == (h, w)
    assert found.scale == (2 if min(w, h) >= 200 else 1)
    rng = np.random.default_rng(1)
    uv = np.column_stack([rng.uniform(-3, w + 3, 4000), rng.uniform(-3, h + 3, 4000)])
    u = np.clip(np.rint(uv[:, 0]).astype(np.intp), 0, w - 1)
    v = np.clip(np.rint(uv[:, 1]).astype(np.intp), 0, h - 1)
    np.testing.assert_array_equal(found.on_rim(uv), rim[v, u])
    for blob in found.blobs:
        u0, v0, u1, v1 = blob.bbox
        # the full-resolution formula (as before the grid): the blob's box of the label image, widened by
        # the margin and dilated by a square of side 2 m + 1
        for m in (0, 2):
            b0, c0 = max(v0 - m, 0), max(u0 - m, 0)
            sub = (labels[b0 : v1 + m + 1, c0 : u1 + m + 1] == blob.label).astype(np.uint8)
            if m:
                sub = cv2.dilate(sub, np.ones((2 * m + 1, 2 * m + 1), np.uint8))
            dv, du = v - b0, u - c0
            inside = (du >= 0) & (dv >= 0) & (du < sub.shape[1]) & (dv < sub.shape[0])
            want = np.zeros(uv.shape[0], dtype=bool)
            want[inside] = sub[dv[inside], du[inside]] > 0
            np.testing.assert_array_equal(found.contains(blob, uv, margin_px=m), want)
        boxes = [
            (v0 - 5, v1 + 5, u0 - 5, u1 + 5),
            (0, h - 1, 0, w - 1),
            (h - 3, h + 4, w - 3, w + 4),
            (h - 1, h, 1, 2),
        ]
        for box in boxes:
            a, b, c, d = box
            np.testing.assert_array_equal(
                found.label_box(a, b, c, d), labels[max(a, 0) : b + 1, max(c, 0) : d + 1]
            )
