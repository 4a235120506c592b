"""A person's echoes gathered over frames (fusion/frame_history.py, the tracker's history): a 1° scanner at
10 Hz in smoke. Simulated data: the synthetic rig of fusion_scenes.py, its 0.1° scan taken at every 10th
beam, with smoke echoes drawn here."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import numpy.typing as npt
import pytest
from fusion_scenes import Scene, make_scan, make_thermal, person_truth
from test_coarse_scanners import coarse

from lasertherm.fusion.config import FusionConfig, SurfaceConfig
from lasertherm.fusion.frame_history import FrameHistory, echoes_needed, front_now, moved_to
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.fusion.surface import Surface
from lasertherm.fusion.tracking import Track
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

FRAME_NS = 100_000_000  # 10 Hz scans, one per 10 Hz frame


def coarse_body_setup(
    camera: CameraModel, T_camera_laser: RigidTransform, x: float, y: float, rng: np.random.Generator
) -> tuple[float, LaserScan, npt.NDArray[np.float32], npt.NDArray[np.intp], npt.NDArray[np.bool_]]:
    """A standing body ``x, y`` before a wall at 8 m, seen by a 1° scanner (simulated, the synthetic rig):
    its true range, the clear scan, the thermal image (°C), the beams on the body and the beams within ±35°
    of straight ahead (the camera's view)."""
    scene = Scene(wall_x=8.0, persons=[(x, y, 0.2)])
    truth = person_truth(x, y, 0.2)
    clear = coarse(make_scan(scene, rng, sigma=0.015), 10)
    img = make_thermal(scene, camera, T_camera_laser, rng).temperature_c
    body = np.flatnonzero(np.abs(clear.ranges - truth) < 0.2)
    view = np.abs(clear.angles) < np.radians(35.0)
    return truth, clear, img, body, view


def test_track_history_bearing_and_range_rate() -> None:
    tr = Track(1, np.array([3.0, 0.0]), 0)
    for k in range(5):
        tr.remember(FRAME_NS * k, 0.01 * k, 3.0 + 0.08 * k if k != 2 else None)
    assert tr.bearing_at(FRAME_NS * 3 + 20_000_000) == pytest.approx(0.03)
    assert tr.bearing_at(FRAME_NS * 9) is None  # nothing within 60 ms
    assert tr.range_rate(FRAME_NS * 5, 2.5) == pytest.approx(0.8)  # m/s, the frame without a range left out
    tr.remember(FRAME_NS * 30, 0.0, 5.0)  # 2.6 s later: the old entries are dropped
    assert len(tr.history) == 1
    assert tr.range_rate(FRAME_NS * 31, 2.5) is None


def test_frame_history_and_moved_scans() -> None:
    n = 360
    inc = np.radians(1.0)
    r = np.full(n, 8.0)
    r[10:14] = 3.0
    scans = [LaserScan(FRAME_NS * k, -np.pi, inc, r) for k in range(8)]
    hist = FrameHistory(keep_s=0.5)
    for s in scans:
        hist.add([s])
    assert [s.stamp_ns for s in hist.before(FRAME_NS * 7, 0.3, exclude=[scans[7]])] == [
        FRAME_NS * 6,
        FRAME_NS * 5,
        FRAME_NS * 4,
    ]
    moved = moved_to(scans[0], 2, 0.1, 123)
    assert moved.stamp_ns == 123
    assert np.all(moved.ranges[12:16] == pytest.approx(3.1))  # two beams on, 10 cm farther
    part = LaserScan(0, 0.0, inc, r[:40])
    assert np.all(np.isinf(moved_to(part, -3, 0.0, 0).ranges[-3:]))  # nothing moves in at the edge


def _smoky_frames(
    scene: Scene, camera: CameraModel, T_camera_laser: RigidTransform, seed: int, frames: int
) -> list[tuple[LaserScan, ThermalFrame, np.ndarray]]:
    """1° scans of ``scene`` in smoke: on the person only two beams per scan return the body (a different
    pair each scan: one scan never holds the three a surface needs), every other beam in view gives a smoke
    echo in front of its surface or nothing."""
    rng = np.random.default_rng(seed)
    clear = coarse(make_scan(scene, rng, sigma=0.015), 10)
    img = make_thermal(scene, camera, T_camera_laser, rng).temperature_c
    px, py, rad = scene.persons[0]
    body = np.flatnonzero(np.abs(clear.ranges - person_truth(px, py, rad)) < rad)
    view = np.abs(clear.angles) < np.radians(35.0)
    out = []
    for k in range(frames):
        r = clear.ranges + rng.normal(0.0, 0.015, clear.n_beams)
        d = rng.uniform(0.4, 0.9, clear.n_beams) * r
        r = np.where(
            view & (rng.random(clear.n_beams) < 0.7), np.where(rng.random(clear.n_beams) < 0.85, d, np.inf), r
        )
        keep = body[[k % body.size, (k + 2) % body.size]]
        others = np.setdiff1d(body, keep)
        r[others] = np.where(rng.random(others.size) < 0.7, d[others], np.inf)
        r[keep] = clear.ranges[keep] + rng.normal(0.0, 0.015, keep.size)
        scan = LaserScan(
            FRAME_NS * k, clear.angle_min, clear.angle_increment, r, range_min=0.05, range_max=30.0
        )
        out.append((scan, ThermalFrame(FRAME_NS * k, img), body))
    return out


@pytest.mark.parametrize(("x", "y", "seed"), [(3.0, 0.3, 1), (4.0, -0.5, 2), (2.0, 0.0, 3)])
def test_a_one_degree_scanner_in_smoke_gets_a_range_over_five_frames(
    camera: CameraModel, T_camera_laser: RigidTransform, x: float, y: float, seed: int
) -> None:
    scene = Scene(wall_x=8.0, persons=[(x, y, 0.2)])
    truth = person_truth(x, y, 0.2)
    frames = _smoky_frames(scene, camera, T_camera_laser, seed, 5)
    ranged = {}
    for history_s in (0.0, 0.3):
        pipe = FusionPipeline(camera, T_camera_laser, FusionConfig(history_s=history_s))
        got = []
        for scan, frame, _ in frames:
            res = pipe.process(scan, frame, [scan])
            assert res.smoke_detected
            assert len(res.persons) == 1
            r = res.persons[0].range_m
            assert r is None or r == pytest.approx(truth, abs=0.1)  # never a smoke echo
            got.append(r is not None)
        ranged[history_s] = got
    assert not any(ranged[0.0])  # one scan never holds a surface
    assert any(ranged[0.3][2:])  # three scans do


def test_a_clump_persisting_in_front_of_the_body_gives_no_range(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    """Medium smoke (first echo exponential, mean 4 m) and a pile-up sheet 1.3 m in front of a body 3.3 m
    away, 8° wide, for ten frames: a beam that gets to the sheet echoes from it with probability 0.6 (±3 cm),
    else goes on to the body or a smoke echo behind the sheet. The sheet is as consistent over frames as
    the body; the ranges the frames' echoes give beyond those of the single-frame rule are the body's."""
    scene = Scene(wall_x=8.0, persons=[(3.5, 0.0, 0.2)])
    truth = person_truth(3.5, 0.0, 0.2)
    extra = 0
    for seed in range(5, 10):
        rng = np.random.default_rng(seed)
        clear = coarse(make_scan(scene, rng, sigma=0.015), 10)
        img = make_thermal(scene, camera, T_camera_laser, rng).temperature_c
        n = clear.n_beams
        scans = []
        for k in range(10):
            d = rng.exponential(4.0, n)
            on_sheet = (np.abs(clear.angles) < np.radians(4.0)) & (rng.random(n) < 0.6)
            d = np.where(on_sheet, np.minimum(d, 2.0 + rng.normal(0.0, 0.03, n)), d)
            r0 = clear.ranges + rng.normal(0.0, 0.015, n)
            r = np.where(d < r0, d, r0)
            scans.append(
                LaserScan(
                    FRAME_NS * k, clear.angle_min, clear.angle_increment, r, range_min=0.05, range_max=30.0
                )
            )
        got: dict[float, list[float | None]] = {}
        for history_s in (0.0, 0.3):
            pipe = FusionPipeline(camera, T_camera_laser, FusionConfig(history_s=history_s))
            got[history_s] = [
                pipe.process(s, ThermalFrame(s.stamp_ns, img), [s]).persons[0].range_m for s in scans
            ]
        for single, over_frames in zip(got[0.0], got[0.3], strict=True):
            if single is None and over_frames is not None:
                extra += 1
                assert over_frames == pytest.approx(truth, abs=0.15), seed
    assert extra >= 1  # the frames' echoes do give the body's range now and then


def test_history_off_is_the_single_frame_rule(camera: CameraModel, T_camera_laser: RigidTransform) -> None:
    assert FusionConfig().history_s > 0
    cfg = replace(FusionConfig(), history_s=0.0)
    pipe = FusionPipeline(camera, T_camera_laser, cfg)
    scene = Scene(wall_x=8.0, persons=[(3.0, 0.0, 0.2)])
    for scan, frame, _ in _smoky_frames(scene, camera, T_camera_laser, 7, 4):
        assert pipe.process(scan, frame, [scan]).persons[0].range_m is None


def test_moved_scan_keeps_no_return_beams_invalid() -> None:
    """No return written as range_max (or 0, NaN) stays no return when the scan is moved nearer (or
    farther): before, range_max - 5 cm became an echo at 29.95 m."""
    from lasertherm.sensors import LaserScan

    r = np.array([2.0, 30.0, 0.0, np.nan, np.inf, 3.0])
    scan = LaserScan(0, -0.1, 0.04, r, range_min=0.05, range_max=30.0)
    for dr in (-0.05, 0.08):
        moved = moved_to(scan, 0, dr, 1)
        assert moved.valid.tolist() == [True, False, False, False, False, True]
        assert moved.ranges[[0, 5]].tolist() == pytest.approx([2.0 + dr, 3.0 + dr])


def test_a_smoke_echo_in_front_of_the_body_is_left_out_of_the_front_over_frames() -> None:
    """The surface found over four frames of a 1° scanner in the pile-up sheet scene above (seed 5, the
    fifth frame), with the small-window rules of issue 16: seven echoes of a standing body 3.3 m away, one of
    them (3.135 m, the newest scan) a smoke echo 17 cm in front of it. A fit of bearing, curvature and range
    rate bends to it (range rate 0.6 m/s towards the rig) and left it inside 2.5 times the profile RMS:
    the front's nearest point was 3.195 m. Fitted to the others it lies 18 cm in front of theirs: left out."""
    inc = np.radians(1.0)
    echoes = [  # (age in frames, beam, range m)
        (0, 179, 3.287),
        (0, 182, 3.135),
        (1, 181, 3.284),
        (2, 178, 3.350),
        (2, 181, 3.306),
        (2, 182, 3.351),
        (3, 180, 3.347),
    ]
    scans = []
    for age in range(4):
        r = np.full(360, np.inf)
        for a, i, v in echoes:
            if a == age:
                r[i] = v
        scans.append(LaserScan(-FRAME_NS * age, -np.pi, inc, r, range_min=0.05, range_max=30.0))
    idx = np.arange(178, 183)
    pts = np.array(sorted(v for _, _, v in echoes))
    surf = Surface(3.2, 0.0, idx, 0.35, 0.02, 0.2, np.zeros(pts.size), pts)
    sc = replace(SurfaceConfig(), agreeing_echoes=5)  # (the window's 5 beams: echoes_needed)
    r_now = front_now(surf, scans, sc)
    assert r_now == pytest.approx(3.3, abs=0.05)
    # the echo alone decides: without it the same front
    i_smoke = scans[0].ranges == 3.135
    clean = replace(scans[0], ranges=np.where(i_smoke, np.inf, scans[0].ranges))
    assert front_now(surf, [clean, *scans[1:]], sc) == pytest.approx(r_now, abs=0.005)
    # where the surface needs every echo, leaving one out would refuse it: judged with it, as before
    assert front_now(surf, scans, replace(sc, agreeing_echoes=7)) is not None


def test_echoes_needed_over_frames_follow_the_windows_beams() -> None:
    """A surface found over frames needs ``agreeing_echoes`` (6) echoes, but no more than the window has
    beams (at least 4): a body 5-6.5 m from a 1° scanner is 2-4 beams after the edge margin."""
    sc = SurfaceConfig()
    scan = LaserScan(0, -np.pi, np.radians(1.0), np.full(360, np.inf))
    assert echoes_needed(scan, (np.radians(-1.2), np.radians(1.2)), sc) == 4  # 2 beams after the margin
    assert echoes_needed(scan, (np.radians(-2.6), np.radians(2.6)), sc) == 5  # 5 beams
    assert echoes_needed(scan, (np.radians(-6.0), np.radians(6.0)), sc) == sc.agreeing_echoes


def _far_frames(
    camera: CameraModel, T_camera_laser: RigidTransform, x: float, y: float, seed: int, per_scan: int
) -> list[tuple[LaserScan, ThermalFrame, float]]:
    """Ten 1° scans of a standing body ``x, y`` (4.5-6 m away: 4-5 beams, 2-4 after the edge margin) in
    smoke: ``per_scan`` of its beams return the body in each scan (a different one each time), every other
    beam in view a smoke echo 10-60 % of the way or nothing. Returns (scan, frame, true range)."""
    rng = np.random.default_rng(seed)
    truth, clear, img, body, view = coarse_body_setup(camera, T_camera_laser, x, y, rng)
    out = []
    for k in range(10):
        r = clear.ranges + rng.normal(0.0, 0.015, clear.n_beams)
        d = rng.uniform(0.4, 0.9, clear.n_beams) * r
        rr = np.where(view, np.where(rng.random(clear.n_beams) < 0.85, d, np.inf), r)
        keep = rng.choice(body, size=per_scan, replace=False)
        rr[keep] = r[keep]
        scan = LaserScan(
            FRAME_NS * k, clear.angle_min, clear.angle_increment, rr, range_min=0.05, range_max=30.0
        )
        out.append((scan, ThermalFrame(FRAME_NS * k, img), truth))
    return out


def test_a_far_body_a_one_degree_scanner_sees_with_one_beam_a_scan_gets_a_range_over_frames(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    """Issue 16, the family's 1° 10 Hz member: a body 4.5-6 m away whose window holds 2-4 beams, one (or two)
    of them reaching the body in each scan. Over the frame's scan and three past ones that is 4-8 echoes:
    before, a surface found over frames needed 6 (``agreeing_echoes``: two or three scans reaching the body
    with every beam) and no frame got a range; now it needs no more than the window has beams (at least 4,
    :func:`echoes_needed`), and its range rate is fitted over the scans (:data:`.surface.SMALL_WINDOW`).
    Every range given is the body's."""
    ranged = 0
    for x, y, seed, per_scan in [
        (5.5, 0.0, 1, 1),
        (5.0, 0.3, 2, 1),
        (6.0, -0.2, 3, 1),
        (4.5, 0.0, 5, 1),
        (5.5, 0.0, 6, 2),
    ]:
        pipe = FusionPipeline(camera, T_camera_laser)
        for scan, frame, truth in _far_frames(camera, T_camera_laser, x, y, seed, per_scan):
            res = pipe.process(scan, frame, [scan])
            assert len(res.persons) == 1
            r = res.persons[0].range_m
            assert r is None or r == pytest.approx(truth, abs=0.1)  # never a smoke echo
            ranged += r is not None
    assert ranged >= 4
