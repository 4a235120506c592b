"""The image person detector (simulated data made here): ThermalPersons lookups read the detection grid (the
same answers as on the full-resolution label and rim images; synthetic scenes of fusion_scenes.py, frames of
several sizes); persons from the image alone over a family of smokes (transmittance, radiance), separations
and distances (constructed images of body_images.py): two bodies in one region, hot smoke, radiator, halo."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from body_images import BodyScene, bearing_deg, body_image, lying_boxes, standing_boxes
from fusion_scenes import Scene, make_thermal, rig_camera, rig_extrinsics

from lasertherm.fusion.config import FusionConfig
from lasertherm.fusion.hot_objects import hot_objects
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
        # the margin and dilated by a square of side 2 m + 1 (margins 0, 2, 4 are looked up on the grid,
        # 1 and 3 on the repeated box)
        for m in (0, 1, 2, 3, 4):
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


# ---- persons from the image alone: merged regions, hot smoke, radiator and halo (constructed images:
# tests/fusion/body_images.py, boxes ray-cast from the camera, blurred, seen through smoke) ----------


def _detector() -> ThermalPersonDetector:
    cfg = FusionConfig()
    return ThermalPersonDetector(rig_camera(), rig_extrinsics(), cfg.band_c, cfg.rim_px, cfg.thermal)


def _found_deg(img: np.ndarray) -> list[tuple[float, float, float]]:
    """(bearing, low, high) of every person found, degrees."""
    found = _detector().detect(img)
    return [
        (float(np.degrees(b.bearing_rad)), *(float(np.degrees(e)) for e in b.extent_rad)) for b in found.blobs
    ]


def _image(scene: BodyScene, seed: int = 0, **kw: float) -> np.ndarray:
    return body_image(scene, rig_camera(), rig_extrinsics(), np.random.default_rng(seed), **kw)


#: (transmittance, smoke radiance °C): clear air, smoke at room temperature, hot smoke.
SMOKES = [(1.0, 20.0), (0.75, 20.0), (0.6, 36.0), (0.3, 36.0), (0.4, 38.0)]


@pytest.mark.parametrize(("tau", "smoke_c"), SMOKES)
@pytest.mark.parametrize(
    ("near_m", "far_m", "gap_deg"),
    [(2.0, 5.0, 3.0), (2.6, 4.5, 3.0), (1.5, 4.0, 3.0), (2.0, 3.5, 4.0), (2.6, 4.5, 2.5)],
)
def test_a_far_body_beside_a_near_one_is_a_second_person(
    tau: float, smoke_c: float, near_m: float, far_m: float, gap_deg: float
) -> None:
    # the far body pokes out beside the near one by gap_deg (its visible part); one region in the image
    near_half = np.degrees(np.arctan(0.25 / near_m))
    far_half = np.degrees(np.arctan(0.25 / far_m))
    far_deg = near_half + gap_deg - far_half
    scene = BodyScene(
        bodies=[standing_boxes(near_m, 0.0), standing_boxes(far_m, far_m * np.tan(np.radians(far_deg)))],
        radiator_y=(-1.8, -0.8),
    )
    found = _found_deg(_image(scene, tau=tau, smoke_c=smoke_c))
    assert len(found) == 2, found
    # within 2.5° of the far body's middle (the smoke benchmark's 'seen' asks 3°): the split may give it the
    # near body's arm, which the image cannot tell from a far body's side
    assert min(abs(b - far_deg) for b, _, _ in found) < 2.5, found
    assert all(lo < far_deg + far_half and hi > near_half - 1.0 for b, lo, hi in found if b > near_half - 1.0)
    assert min(abs(b) for b, _, _ in found) < 2.0, found


@pytest.mark.parametrize(("tau", "smoke_c"), SMOKES)
@pytest.mark.parametrize("side", [1.0, -1.0])
def test_a_body_lying_beside_a_standing_one_is_a_second_person(
    tau: float, smoke_c: float, side: float
) -> None:
    lying = lying_boxes(3.0, 0.1, 1.8) if side > 0 else lying_boxes(3.0, -1.8, -0.1)
    scene = BodyScene(bodies=[standing_boxes(2.5, 0.0), lying], radiator_y=(1.5, 2.5))
    found = _found_deg(_image(scene, tau=tau, smoke_c=smoke_c))
    assert len(found) == 2, found
    lying_mid = side * np.degrees(np.arctan2(0.95, 3.0))
    assert min(abs(b - lying_mid) for b, _, _ in found) < 3.0, found
    assert min(abs(b) for b, _, _ in found) < 2.0, found


@pytest.mark.parametrize(("tau", "smoke_c"), [*SMOKES, (0.3, 30.0), (0.5, 37.0)])
@pytest.mark.parametrize(("x", "y"), [(1.0, 0.1), (1.8, -0.3), (3.0, 0.6), (5.5, -0.8), (8.0, 1.5)])
def test_one_standing_body_is_one_person_in_clear_air_and_smoke(
    tau: float, smoke_c: float, x: float, y: float
) -> None:
    # beside the radiator or not, near (feet out of view) or far: never split into two
    scene = BodyScene(bodies=[standing_boxes(x, y)], radiator_y=(y - 1.4, y - 0.4), wall_x=9.0)
    found = _found_deg(_image(scene, tau=tau, smoke_c=smoke_c, seed=int(10 * x)))
    assert len(found) == 1, found
    assert abs(found[0][0] - bearing_deg(x, y)) < 2.0, found


def test_a_body_under_hot_smoke_radiance_is_found() -> None:
    # T_apparent = tau T + (1 - tau) T_s: at tau = 0.3 and T_s = 36 °C the 20 °C walls look 31.2 °C (inside
    # the band), the 33 °C body 35.1 °C; its contrast shrinks to 3.9 °C but keeps its sign and shape
    scene = BodyScene(bodies=[standing_boxes(3.0, 0.3)], radiator_y=(-1.5, -0.5))
    img = _image(scene, tau=0.3, smoke_c=36.0)
    assert float(np.median(img)) > 28.0  # the background is in the human band
    found = _found_deg(img)
    assert len(found) == 1 and abs(found[0][0] - bearing_deg(3.0, 0.3)) < 1.0, found


@pytest.mark.parametrize(("tau", "smoke_c"), [*SMOKES, (0.3, 30.0), (0.6, 20.0)])
def test_the_radiator_alone_is_never_a_person(tau: float, smoke_c: float) -> None:
    for seed, (y0, y1) in enumerate([(-1.5, -0.5), (0.2, 1.2), (1.0, 2.5)]):
        assert _found_deg(_image(BodyScene(radiator_y=(y0, y1)), seed, tau=tau, smoke_c=smoke_c)) == []


@pytest.mark.parametrize("blur_px", [1.0, 2.0, 3.0])
@pytest.mark.parametrize(("tau", "smoke_c"), [(1.0, 20.0), (0.4, 36.0)])
def test_the_halo_of_a_blurred_body_is_not_its_extent(blur_px: float, tau: float, smoke_c: float) -> None:
    # the blur spreads the body onto the wall beside it; the extent is where the body's edge is
    x, y = 2.5, 0.2
    scene = BodyScene(bodies=[standing_boxes(x, y)], wall_x=4.0)
    found = _found_deg(_image(scene, tau=tau, smoke_c=smoke_c, blur_px=blur_px))
    assert len(found) == 1, found
    lo, hi = bearing_deg(x, y - 0.25), bearing_deg(x, y + 0.25)
    _, f_lo, f_hi = found[0]
    assert abs(f_lo - lo) < 1.0 and abs(f_hi - hi) < 1.0, (found, lo, hi)


@pytest.mark.parametrize("face_c", [37.8, 37.9, 37.95, 37.98])
def test_a_radiator_dimmed_to_the_band_top_leaves_no_flank(face_c: float) -> None:
    # dense smoke at room temperature dims the 55 °C radiator until its face sits just below the band's top
    # (38 °C): only its noise pokes above it, scattered over the face, and the rim around those pixels left
    # the blurred flank beside the face (20 -> 38 °C over a few pixels, in the band) as a strip of its own —
    # a false person in sim.smoke dense (three recordings, 0.5 % of the frames)
    tau = (face_c - 20.0) / (55.0 - 20.0)
    for seed, (y0, y1) in enumerate([(-1.5, -0.5), (0.2, 1.2), (1.0, 2.5)]):
        img = _image(BodyScene(radiator_y=(y0, y1)), seed, tau=tau, smoke_c=20.0)
        assert _found_deg(img) == [], (face_c, y0, y1)


def test_a_body_beside_a_radiator_dimmed_to_the_band_top_is_found() -> None:
    tau = (37.9 - 20.0) / (55.0 - 20.0)
    scene = BodyScene(bodies=[standing_boxes(3.0, 0.0)], radiator_y=(-1.4, -0.4))
    found = _found_deg(_image(scene, tau=tau, smoke_c=20.0))
    assert len(found) == 1 and abs(found[0][0] - bearing_deg(3.0, 0.0)) < 2.0, found


def test_hot_objects_take_the_face_connected_to_pixels_above_the_top() -> None:
    t = np.full((20, 30), 20.0, dtype=np.float32)
    t[2:10, 2:12] = 37.9  # a dimmed radiator's face, two noise pixels above the band's top
    t[4, 5] = t[7, 9] = 38.1
    t[12:18, 20:26] = 37.6  # as warm, but nothing above the top: no hot object
    hot = hot_objects(t, 38.0, 0.7)
    assert hot[2:10, 2:12].all() and np.count_nonzero(hot) == 80
    assert not hot_objects(np.full((5, 5), 37.9, dtype=np.float32), 38.0, 0.7).any()


@pytest.mark.parametrize(("tau", "smoke_c"), SMOKES)
@pytest.mark.parametrize(("x", "y0", "y1"), [(2.0, -0.6, 1.1), (2.5, -0.5, 1.2)])
def test_a_body_lying_across_the_view_close_by_is_one_person(
    tau: float, smoke_c: float, x: float, y0: float, y1: float
) -> None:
    # the lying body spans more than half the image's width: the hot-smoke row opening (a line half the image
    # wide) took its rows for a row of the floor and only its narrower parts were left, as persons of their
    # own (family smoke model 'hot smoke' lying seed 1: the lying body's head, and the walker's side whose leg
    # it hides cut off as a farther body), or none of it; a walker at 1.5 m beside it, its legs before it
    scene = BodyScene(bodies=[standing_boxes(1.5, -0.6), lying_boxes(x, y0, y1)], radiator_y=(1.5, 2.5))
    found = _found_deg(_image(scene, tau=tau, smoke_c=smoke_c))
    assert len(found) == 2, found
    assert min(abs(b - bearing_deg(1.5, -0.6)) for b, _, _ in found) < 2.0, found
    assert min(abs(b - bearing_deg(x, 0.5 * (y0 + y1))) for b, _, _ in found) < 3.0, found


@pytest.mark.parametrize(("tau", "smoke_c"), SMOKES)
@pytest.mark.parametrize(
    ("near_deg", "far_m", "lying_x", "lying_y"),
    [(-20.0, 5.0, 2.0, (-0.25, 1.1)), (-21.0, 4.0, 1.9, (-0.3, 1.0))],
)
def test_a_far_body_beside_a_near_one_and_a_body_lying_across_the_view_are_three_persons(
    tau: float, smoke_c: float, near_deg: float, far_m: float, lying_x: float, lying_y: tuple[float, float]
) -> None:
    # the lying body's rows wider than half the image are given back in hot smoke (above); the far body
    # beside the near one (3° of it in view) is still cut off, and nothing joins it to the lying body
    near_m = 2.0
    far_deg = near_deg + np.degrees(np.arctan(0.25 / near_m)) + 3.0 - np.degrees(np.arctan(0.25 / far_m))
    scene = BodyScene(
        bodies=[
            standing_boxes(near_m, near_m * np.tan(np.radians(near_deg))),
            standing_boxes(far_m, far_m * np.tan(np.radians(far_deg))),
            lying_boxes(lying_x, *lying_y),
        ],
        radiator_y=(1.5, 2.5),
    )
    found = _found_deg(_image(scene, tau=tau, smoke_c=smoke_c))
    assert len(found) == 3, found
    lying_mid = bearing_deg(lying_x, 0.5 * sum(lying_y))
    for want, tol in ((near_deg, 2.0), (far_deg, 2.5), (lying_mid, 3.0)):
        assert min(abs(b - want) for b, _, _ in found) < tol, (found, want)
