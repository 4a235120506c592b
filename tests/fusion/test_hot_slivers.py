"""A hot object's sliver peeking over furniture is no person; bodies as low in the image still are
(constructed images of body_images.py: simulated data made here).

A radiator (55 °C) 10.3 m away behind a crate 2 m in front of the rig whose top hides all but its upper
3-5 cm: the blur spreads that sub-pixel line over ~3 px at 26-36 °C, inside the body band, 30 px wide
(benchmarks/smoke_scenes.py's ``box`` scene, family medium and dense smoke: a false person in every frame of
seed 2 before the silhouette's height was checked)."""

from __future__ import annotations

import numpy as np
import pytest
from body_images import FLOOR_Z, BodyScene, body_image, lying_boxes, standing_boxes
from fusion_scenes import rig_camera, rig_extrinsics

from lasertherm.fusion.config import FusionConfig
from lasertherm.fusion.thermal_persons import ThermalPersonDetector


def _found(scene: BodyScene, **kw: float) -> list[float]:
    cfg = FusionConfig()
    det = ThermalPersonDetector(rig_camera(), rig_extrinsics(), cfg.band_c, cfg.rim_px, cfg.thermal)
    img = body_image(scene, rig_camera(), rig_extrinsics(), np.random.default_rng(0), **kw)
    return [float(np.degrees(b.bearing_rad)) for b in det.detect(img).blobs]


@pytest.mark.parametrize("blur_px", [1.0, 1.5])
@pytest.mark.parametrize("tau", [1.0, 0.85, 0.7])
@pytest.mark.parametrize("crate_top", [0.208, 0.214, 0.22, 0.226])  # laser frame: 1.21-1.23 m above the floor
def test_a_radiators_top_over_a_crate_is_no_person(blur_px: float, tau: float, crate_top: float) -> None:
    crate = (2.0, 2.45, -0.2, 0.6, FLOOR_Z, crate_top)
    scene = BodyScene(wall_x=10.3, radiator_y=(0.8, 1.8), crates=[crate])
    assert _found(scene, tau=tau, blur_px=blur_px) == []


@pytest.mark.parametrize("tau", [1.0, 0.7])
def test_low_bodies_far_away_are_still_persons(tau: float) -> None:
    # a body lying on the floor 9.5 m away (0.25 m high: 1.5 deg) and a standing one behind a crate that
    # hides it below the chest (head and shoulders, 0.47 m, over the crate 1.2 m high at 2 m)
    lying = lying_boxes(9.5, -1.6, 0.1)
    standing = standing_boxes(6.0, 1.2)
    crate = (2.0, 2.45, 0.2, 0.7, FLOOR_Z, 0.2)
    scene = BodyScene(wall_x=11.0, bodies=[lying, standing], crates=[crate])
    found = _found(scene, tau=tau)
    assert any(abs(b - np.degrees(np.arctan2(-0.75, 9.5))) < 3.0 for b in found)
    assert any(abs(b - np.degrees(np.arctan2(1.2, 6.0))) < 3.0 for b in found)
