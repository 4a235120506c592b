"""The image person detector on other thermal cameras than the rig's 382×288 at 62° (constructed images of
body_images.py, simulated data): a PI 160-like 160×120 at 90°, where a body 6 m away is 6 px wide and a near
body's blurred edge is a few columns. The rules written in pixels for the 382-px camera broke there
(family members "camera ..." of benchmarks/smoke_family.py, docs/fusion.md "Other thermal cameras")."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from body_images import BodyScene, bearing_deg, body_image, standing_boxes
from fusion_scenes import rig_extrinsics

from lasertherm.fusion.config import FusionConfig
from lasertherm.fusion.hot_objects import flank_radius, hot_objects
from lasertherm.fusion.thermal_persons import ThermalPersonDetector
from lasertherm.geometry.camera import CameraModel
from lasertherm.sim import default_rig
from lasertherm.sim.rig import thermal_camera
from lasertherm.sim.session_fusion import PersonPath
from lasertherm.sim.smoke import SmokeSpec, scenario_persons, simulate_smoke


def _coarse() -> CameraModel:
    return thermal_camera(hfov_deg=90.0, width=160, height=120)


def _found_deg(camera: CameraModel, scene: BodyScene, seed: int = 0, **kw: float) -> list[float]:
    cfg = FusionConfig()
    det = ThermalPersonDetector(camera, rig_extrinsics(), cfg.band_c, cfg.rim_px, cfg.thermal)
    img = body_image(scene, camera, rig_extrinsics(), np.random.default_rng(seed), blur_px=1.0, **kw)
    return [float(np.degrees(b.bearing_rad)) for b in det.detect(img).blobs]


def test_thermal_camera_of_other_sizes_keeps_the_default_one() -> None:
    cam = thermal_camera()
    assert (cam.width, cam.height) == (382, 288)
    assert cam.K[0, 2] == 190.7 and cam.K[1, 2] == 144.2
    small = thermal_camera(hfov_deg=90.0, width=160, height=120)
    assert (small.width, small.height) == (160, 120)
    assert small.K[0, 2] == pytest.approx(79.7) and small.K[1, 2] == pytest.approx(60.2)
    # the image's edge on the principal row sits at 45° (the distortion included)
    edge = small.unproject(np.array([[small.K[0, 2] + small.width / 2.0, small.K[1, 2]]]))[0]
    assert np.degrees(np.arctan2(edge[0], edge[2])) == pytest.approx(45.0, abs=0.3)


@pytest.mark.parametrize(("x", "y", "gap"), [(6.0, 0.0, 0.0), (6.0, -0.6, 0.0), (6.0, -0.6, 0.15)])
def test_a_far_body_beside_a_radiator_is_found_on_a_coarse_camera(x: float, y: float, gap: float) -> None:
    # the radiator's edge touches the body's (gap 0) or is 0.15 m from it, 0.6 m behind: a fixed rim of
    # 8 px around it (4.9° on this camera, 0.5 m at 6 m) took the whole 6-px-wide body away
    scene = BodyScene(
        bodies=[standing_boxes(x, y)], radiator_y=(y - 1.25 - gap, y - 0.25 - gap), wall_x=x + 0.6
    )
    found = _found_deg(_coarse(), scene)
    assert len(found) == 1, found
    assert abs(found[0] - bearing_deg(x, y)) < 2.0, found


@pytest.mark.parametrize(("x", "y"), [(0.9, -0.3), (0.9, 0.0), (0.9, 0.3), (1.5, -0.3)])
def test_a_near_body_is_one_person_on_a_coarse_camera(x: float, y: float) -> None:
    # feet out of view; the blurred, rounded end of the outline (the top falls by several pixels in the
    # last columns) was taken for a farther body's head beside the near one
    found = _found_deg(_coarse(), BodyScene(bodies=[standing_boxes(x, y)], wall_x=6.0))
    assert len(found) == 1, found
    assert abs(found[0] - bearing_deg(x, y)) < 2.0, found


@pytest.mark.parametrize("blur_px", [0.5, 1.0, 2.0, 3.0])
def test_the_rim_follows_the_blur_of_the_hot_objects_edge(blur_px: float) -> None:
    # a 55 °C radiator on a 20 °C wall, blurred: its flank stays above the band's widened lower edge (24 °C)
    # for about 1.2 σ beyond the pixels above 38 °C; the rim reaches that far (and one ring more), no farther
    t = np.full((120, 160), 20.0, dtype=np.float32)
    t[40:70, 50:100] = 55.0
    t = np.asarray(cv2.GaussianBlur(t, (0, 0), blur_px), np.float32)
    hot = hot_objects(t, 38.0, 0.7)
    r = flank_radius(t, hot, 24.0, 8)
    assert 1 <= r <= np.ceil(1.3 * blur_px) + 1, r
    # every pixel still in the band beside the object is inside the rim
    dist = cv2.distanceTransform((hot == 0).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    assert not np.any((t >= 24.0) & (t <= 38.0) & (dist > r)), r
    # walls lifted into the band (hot smoke): the whole rim
    assert flank_radius(t + 8.0, hot_objects(t + 8.0, 38.0, 0.7), 24.0, 8) == 8


@pytest.mark.parametrize("t_s", [10.6, 10.8])
def test_a_body_in_front_of_the_radiator_at_leg_height_is_one_person(t_s: float) -> None:
    # family "leg height" walk seed 1 at 10.6 s, clear air: the scan plane (and the camera) 0.6 m up, the
    # body 5.3-5.4 m away in front of the radiator, whose rim cuts the torso; torso and legs join over the
    # rim, the head above them is as far from the torso's short upper part as that part is tall. With the
    # narrower rim (flank_radius) head and body were two persons at one bearing: the gap is compared with
    # the taller *group* (torso and legs joined), not the taller single part
    path = scenario_persons("walk", 1)[0][0]
    c = path.center_at(t_s)
    r, b = float(np.hypot(c[0], c[1])), float(np.degrees(np.arctan2(c[1], c[0])))
    still = PersonPath(((r - path.spec.torso_b, b), (r - path.spec.torso_b, b)), spec=path.spec)
    rig = default_rig(laser_height=0.6)
    clear = SmokeSpec(1e9, drift=0.0, dropout=0.0, clumps_per_s=0.0, lwir_ratio=0.0)
    s = simulate_smoke(rig, clear, paths=[still], seed=1, duration_s=0.05)
    cfg = FusionConfig()
    det = ThermalPersonDetector(rig.thermal, rig.T_camera_laser, cfg.band_c, cfg.rim_px, cfg.thermal)
    found = det.detect(s.thermal[0].temperature_c).blobs
    assert len(found) == 1, [np.degrees(f.bearing_rad) for f in found]
    assert abs(np.degrees(found[0].bearing_rad) - b) < 1.0
