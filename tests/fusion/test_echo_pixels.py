"""lasertherm.fusion.echo_pixels: looked-up pixels equal projecting the echoes bit for bit (simulated)."""

from __future__ import annotations

import numpy as np
from fusion_scenes import Scene, make_scan, make_thermal, rig_camera, rig_extrinsics

from lasertherm.fusion import FusionPipeline
from lasertherm.fusion.echo_pixels import ScanPixels
from lasertherm.fusion.projection import sample_bilinear


def _setup() -> tuple[FusionPipeline, ScanPixels, np.ndarray, np.ndarray]:
    scene = Scene(wall_x=5.0, persons=[(2.5, 0.3, 0.2)])
    rng = np.random.default_rng(4)
    scan = make_scan(scene, rng)
    pipe = FusionPipeline(rig_camera(), rig_extrinsics())
    px = ScanPixels(scan, pipe.projector.candidates(scan), pipe._project)
    idx = np.flatnonzero(scan.valid)
    a = scan.angle_min + scan.angle_increment * idx.astype(np.float64)
    return pipe, px, a, np.asarray(scan.ranges[idx], dtype=np.float64)


def test_rows_of_gives_the_pixels_projecting_gives() -> None:
    pipe, px, a_all, r_all = _setup()
    held = np.isin(a_all, px.angle_rad)
    assert 100 < np.count_nonzero(held) < a_all.size  # the candidates are the beams that can be in view
    rng = np.random.default_rng(5)
    a_in, r_in = a_all[held], r_all[held]
    for _ in range(20):
        k = np.sort(rng.choice(a_in.size, int(rng.integers(1, 200)), replace=True))  # repeats, as a grown run
        rows = px.rows_of(a_in[k], r_in[k])
        assert rows is not None
        uv, in_img = pipe._project(a_in[k], r_in[k])
        assert np.array_equal(px.in_image[rows], in_img)
        assert px.uv[rows][in_img].tobytes() == uv[in_img].tobytes()


def test_rows_of_refuses_echoes_that_are_not_the_scans_beams() -> None:
    _pipe, px, a_all, r_all = _setup()
    held = np.isin(a_all, px.angle_rad)
    a, r = a_all[held][:30], r_all[held][:30].copy()
    assert px.rows_of(a, r) is not None
    r[7] += 0.01  # an echo of another scan of the frame at that bearing
    assert px.rows_of(a, r) is None
    assert px.rows_of(a + 1e-9, r_all[held][:30]) is None  # an angle computed otherwise
    assert px.rows_of(a_all[~held][:5], r_all[~held][:5]) is None  # beams that are never in view
    assert px.rows_of(a[:0], r[:0]) is None


def test_per_pixel_is_computed_once_and_equals_the_function() -> None:
    _pipe, px, _a, _r = _setup()
    image = make_thermal(
        Scene(wall_x=5.0, persons=[(2.5, 0.3, 0.2)]), rig_camera(), rig_extrinsics(), np.random.default_rng(6)
    ).temperature_c
    calls = []

    def fn(uv: np.ndarray) -> np.ndarray:
        calls.append(uv.shape[0])
        return sample_bilinear(image, uv)

    t = px.per_pixel("t", fn)
    assert px.per_pixel("t", fn) is t and len(calls) == 1
    assert t[px.in_image].tobytes() == sample_bilinear(image, px.uv[px.in_image]).tobytes()
    assert np.all(t[~px.in_image] == 0)


def test_echoes_on_a_person_equal_projecting_them_for_any_subset() -> None:
    """ScanPixels.echoes (parts once per frame, the decision per set of echoes) against projecting each set
    and deciding on it, for random sets of a frame's beams, in front of a radiator (the rim rule's gate
    depends on the set: it joins pixels only when the set touches the rim)."""
    from lasertherm.fusion.surface import Surface

    # the radiator between and behind the persons: the rim (as wide as the radiator's flank stays in the
    # band, hot_objects.flank_radius) touches both, so random sets reach the gate
    scene = Scene(wall_x=4.0, persons=[(2.0, 0.25, 0.2), (2.5, -0.3, 0.2)], radiator=(-0.2, 0.4, 0.1))
    rng = np.random.default_rng(8)
    cam, T = rig_camera(), rig_extrinsics()
    scan, frame = make_scan(scene, rng), make_thermal(scene, cam, T, rng)
    pipe = FusionPipeline(cam, T)
    pipe.process(scan, frame)
    found = pipe.thermal_detector.detect(frame.temperature_c)
    assert found.blobs
    idx = pipe.projector.candidates(scan)
    idx = idx[scan.valid[idx]]
    gate_seen = set()
    for blob in found.blobs:
        for i in range(60):
            if i % 2:  # scattered beams
                k = np.sort(rng.choice(idx, int(rng.integers(3, 150)), replace=False))
            else:  # a run of neighbours (often missing the rim)
                s0 = int(rng.integers(0, idx.size - 10))
                k = idx[s0 : s0 + int(rng.integers(3, 60))]
            a = scan.angle_min + scan.angle_increment * k.astype(np.float64)
            surf = Surface(1.0, 0.0, k, 1.0, 0.0, 0.1, a, np.asarray(scan.ranges[k], dtype=np.float64))
            n, on, t = pipe._echoes_on_person(found, blob, surf, t=True)
            uv, in_img = pipe._project(surf.angle_rad, surf.points_range_m)
            parts = pipe._person_pixels(found, blob, uv[in_img])
            want = pipe._on_person_of(parts)
            gate_seen.add(bool(np.any(parts[:, 1])) and bool(np.any(parts[:, 2] & ~parts[:, 0])))
            assert n == int(np.count_nonzero(in_img))
            np.testing.assert_array_equal(on, want)
            assert t is not None
            assert t.tobytes() == sample_bilinear(frame.temperature_c, uv[in_img][want]).tobytes()
    assert gate_seen == {True, False}  # sets that the rim rule joins pixels to, and sets it does not
