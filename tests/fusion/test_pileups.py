"""Thick smoke pile-ups in front of a person (issue 16; fusion/frame_history.py): a 0.5° scanner at 20 Hz,
three scans in each 10 Hz frame's ±50 ms. Simulated data: the synthetic rig of fusion_scenes.py, its 0.1°
scan taken at every 5th beam, with smoke and a pile-up sheet drawn here."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from fusion_scenes import Scene, make_scan, make_thermal, person_truth
from test_coarse_scanners import coarse

from lasertherm.fusion.config import FusionConfig, SurfaceConfig
from lasertherm.fusion.frame_history import range_given
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.fusion.surface import Surface, solid_surfaces
from lasertherm.fusion.tracking import Track
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

SCAN_NS = 50_000_000  # 20 Hz scans
FRAME_NS = 100_000_000  # 10 Hz frames, paired with every other scan


def _sheet_scans(
    scene: Scene, seed: int, n_scans: int, sheet_m: float, body_p: float, clear_scans: int = 6
) -> tuple[list[LaserScan], np.ndarray]:
    """0.5° scans of ``scene`` in medium smoke (first echo exponential, mean 4 m, reported with probability
    0.8); from scan ``clear_scans`` on a thick pile-up sheet ``sheet_m`` away covers the person: the sheet
    echoes (±15 cm) from every body beam of the scans paired with a frame (even scans) or returns nothing; in
    the scans between them a body beam reaches the body with probability ``body_p``. Returns the scans and
    the body beams."""
    rng = np.random.default_rng(seed)
    clear = coarse(make_scan(scene, rng, sigma=0.01), 5)
    n = clear.n_beams
    px, py, rad = scene.persons[0]
    body = np.flatnonzero(np.abs(clear.ranges - person_truth(px, py, rad)) < rad)
    view = np.abs(clear.angles) < np.radians(35.0)
    scans = []
    for k in range(n_scans):
        r0 = clear.ranges + rng.normal(0.0, 0.01, n)
        d = rng.exponential(4.0, n)
        r = np.where(view & (d < r0), np.where(rng.random(n) < 0.8, d, np.inf), r0)
        sheet = sheet_m + rng.normal(0.0, 0.15, body.size)
        echo = np.where(rng.random(body.size) < 0.8, sheet, np.inf)
        through = rng.random(body.size) < (1.0 if k < clear_scans else 0.0 if k % 2 == 0 else body_p)
        through |= sheet >= r0[body] - 0.03  # the sheet's draw behind the body: the beam gets to the body
        r[body] = np.where(through, r0[body], echo)
        scans.append(
            LaserScan(SCAN_NS * k, clear.angle_min, clear.angle_increment, r, range_min=0.05, range_max=30.0)
        )
    return scans, body


def _ranges(
    camera: CameraModel, T_camera_laser: RigidTransform, scene: Scene, scans: list[LaserScan]
) -> list[float | None]:
    """The person's range in each frame (the even scans, each with the scans beside it as its context)."""
    img = make_thermal(scene, camera, T_camera_laser, np.random.default_rng(0)).temperature_c
    pipe = FusionPipeline(camera, T_camera_laser, FusionConfig())
    out = []
    for k in range(0, len(scans), 2):
        ctx = scans[max(k - 1, 0) : k + 2]
        res = pipe.process(scans[k], ThermalFrame(scans[k].stamp_ns, img), ctx)
        assert res.smoke_detected and len(res.persons) == 1
        out.append(res.persons[0].range_m)
    return out


def test_a_body_behind_a_pile_up_seen_by_the_frames_other_scans_gets_its_range(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    """From the fourth frame on the paired scan sees only a sheet (2.2 m) in front of a body 3.3 m away; the
    two scans beside it reach the body with a fifth of the body's beams. Over the eight sheet frames of six
    recordings the frames' echoes give the body's range in at least 34 of 48 (before, when the paired scan
    had to give the surface found over frames an echo: 25), never another. (The single-frame rule still
    takes such a sheet for the body in its first frame in two recordings of twelve, seeds 8 and 10: not
    used here.)"""
    scene = Scene(wall_x=8.0, persons=[(3.5, 0.0, 0.2)])
    truth = person_truth(3.5, 0.0, 0.2)
    ranged = 0
    for seed in range(1, 7):
        scans, _ = _sheet_scans(scene, seed, 21, sheet_m=2.2, body_p=0.2)
        got = _ranges(camera, T_camera_laser, scene, scans)
        assert all(r is None or r == pytest.approx(truth, abs=0.1) for r in got), (seed, got)
        ranged += sum(r is not None for r in got[3:])
    assert ranged >= 34


def _surface_on(index: np.ndarray, points: np.ndarray, main: np.ndarray) -> Surface:
    a = np.radians(0.5) * index.astype(np.float64) - np.pi
    a_pts = np.repeat(a, points.size // index.size)
    return Surface(float(points.min()), 0.0, index, 0.2, 0.01, 0.4, a_pts, points, main, 3)


def test_range_over_frames_needs_an_echo_now_and_nothing_just_behind_a_surface_the_paired_scan_misses() -> (
    None
):
    """:func:`.frame_history.range_given` on a surface of 8 beams at 3.0 m found over a frame's three scans
    and the last frame's two: the paired scan gives it no echo, the frame's other scans do (the body is there
    now): its range (before: none, the paired scan had to). With echoes 0.2 m behind it in the person's
    extent (a body behind a thick pile-up the paired scan does not see) none; 0.2 m behind a surface the
    paired scan does give echoes (the second leg at leg height) the range stands, as before."""
    n = 720
    inc = np.radians(0.5)
    index = np.arange(356, 364)  # -2 … +1.5°
    rng = np.random.default_rng(3)
    surf_r = 3.0 + rng.normal(0.0, 0.005, (4, index.size))

    def scan(k: int, r_on: np.ndarray | None, behind: bool = False) -> LaserScan:
        r = np.full(n, np.inf)
        if r_on is not None:
            r[index] = r_on
        if behind:
            r[index[::2]] = 3.2
        return LaserScan(SCAN_NS * k, -np.pi, inc, r, range_min=0.05, range_max=30.0)

    paired = scan(2, None)
    frame_scans = [paired, scan(1, surf_r[0]), scan(3, surf_r[1])]
    past = [scan(0, surf_r[2]), scan(-1, surf_r[3])]
    pts = surf_r.ravel()
    extent = (np.radians(-2.5), np.radians(2.0))
    cfg = FusionConfig()
    track = Track(1, np.array([3.0, 0.0]), 0)
    stamp = paired.stamp_ns
    empty = np.zeros(0, dtype=np.intp)
    surf = _surface_on(index, pts, empty)
    assert range_given(surf, frame_scans + past, extent, track, stamp, cfg, n_now=3) == pytest.approx(
        3.0, abs=0.02
    )
    assert range_given(surf, frame_scans + past, extent, track, stamp, cfg, n_now=1) is None  # none now
    pile_up = [paired, scan(1, surf_r[0]), scan(3, surf_r[1], behind=True)]
    past_behind = [scan(0, surf_r[2], behind=True), scan(-1, surf_r[3], behind=True)]
    got = range_given(surf, pile_up + past_behind, extent, track, stamp, cfg, n_now=3)
    assert got is None  # 12 echoes 0.2 m behind it pass it: more than a quarter of its 32
    seen_now = _surface_on(index, pts, index)
    got = range_given(seen_now, pile_up + past_behind, extent, track, stamp, cfg, n_now=3)
    assert got == pytest.approx(3.0, abs=0.02)


def test_a_dense_pile_up_in_front_of_a_tracked_body_is_no_range_at_once(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    """A body 3.3 m away seen in the first three frames, then a dense, thin sheet (every body beam of every
    scan echoes from it at 2.2 m ± 3 cm) in front of it: a strongly supported surface, which in a smoky frame
    must not jump from the track's last range either (before: the sheet's range at once). Once the track's
    range is older than the jump allows (``confirm_m + track_max_speed · Δt``) the sheet is a body walking
    towards the robot as far as the laser can tell. (Since fusion/held_range.py the body's own last range may
    be held behind the sheet for up to ``hold_s``: the standing body is still there.)"""
    scene = Scene(wall_x=8.0, persons=[(3.5, 0.0, 0.2)])
    truth = person_truth(3.5, 0.0, 0.2)
    scans, body = _sheet_scans(scene, 11, 11, sheet_m=2.2, body_p=0.0)
    rng = np.random.default_rng(11)
    for k in range(6, len(scans)):
        s = scans[k]
        r = s.ranges.copy()
        r[body] = 2.2 + rng.normal(0.0, 0.03, body.size)
        scans[k] = LaserScan(s.stamp_ns, s.angle_min, s.angle_increment, r, range_min=0.05, range_max=30.0)
    got = _ranges(camera, T_camera_laser, scene, scans)
    assert [r == pytest.approx(truth, abs=0.1) for r in got[:3]] == [True] * 3
    assert all(r is None or r == pytest.approx(truth, abs=0.1) for r in got[3:5]), got  # never the sheet's


def _walking_body_scans(seed: int, v_mps: float) -> list[LaserScan]:
    """Three 0.5° scans 50 ms apart (a 20 Hz scanner's in one frame) of a body 2 m away walking at
    ``v_mps`` (radially) seen through smoke: each body beam (±5°) returns the body with probability 0.4,
    else a smoke echo at 0.3–1.8 m (0.7) or nothing; the wall at 8 m elsewhere."""
    rng = np.random.default_rng(seed)
    inc, n = np.radians(0.5), 720
    a = -np.pi + inc * np.arange(n)
    body = np.flatnonzero(np.abs(a) <= np.radians(5.0))
    out = []
    for t in (-0.05, 0.0, 0.05):
        r = 8.0 + rng.normal(0.0, 0.01, n)
        r_body = 2.0 + a[body] ** 2 + v_mps * t + rng.normal(0.0, 0.01, body.size)
        smoke = np.where(rng.random(body.size) < 0.7, rng.uniform(0.3, 1.8, body.size), np.inf)
        r[body] = np.where(rng.random(body.size) < 0.4, r_body, smoke)
        out.append(LaserScan(10**9 + round(t * 1e9), -np.pi, inc, r, range_min=0.05, range_max=30.0))
    return out


@pytest.mark.parametrize("v_mps", [1.2, -1.2])
def test_a_walking_body_over_the_frames_scans_is_judged_at_the_paired_scans_time(v_mps: float) -> None:
    """A body walking at 1.2 m/s moves 6 cm between the frame's scans: the weakly supported surface of their
    echoes is judged (profile RMS, inliers) and ranged with the range rate fitted over them taken out, at
    the paired scan's time (before: 8 and 6 of 10 recordings gave a surface, up to 9 cm off)."""
    cfg = replace(SurfaceConfig(), check_all=True)
    got = []
    for seed in range(10):
        s = _walking_body_scans(seed, v_mps)
        found = solid_surfaces(s[1], np.radians(-6.0), np.radians(6.0), cfg, context=[s[0], s[2]])
        got.append(found[0].range_m if found else None)
    assert sum(r is not None for r in got) >= 9, got
    assert all(r is None or r == pytest.approx(2.0, abs=0.03) for r in got), got


def test_a_near_sheet_in_the_paired_scan_does_not_keep_the_frames_other_scans_out(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    """A body 2.6 m away (6.6° of bearing); in every paired scan a dense pile-up sheet 0.5 m from the rig
    covers all of the body's beams (one echo each, 5 mm noise): a strong surface of the paired scan alone,
    so the frame's other scans were not gathered — but at 0.5 m the person's image extent is 6 cm wide, too
    narrow for a body, so the sheet is not the person's and the person got no range (1 of 8 frames, from
    the frame history). The two scans beside it reach the body with 60 % of its beams: now they are gathered
    when the paired scan's strong surface is not the person's, and the person gets the body's range in
    most of the 8 frames (8), never the sheet's."""
    rng = np.random.default_rng(41)
    scene = Scene(wall_x=6.0, persons=[(2.6, 0.0, 0.15)])
    clear = coarse(make_scan(scene, rng, sigma=0.01), 5)
    n = clear.n_beams
    truth = person_truth(2.6, 0.0, 0.15)
    body = np.flatnonzero(np.abs(clear.ranges - truth) < 0.15)
    view = np.abs(clear.angles) < np.radians(35.0)
    img = make_thermal(scene, camera, T_camera_laser, rng).temperature_c
    pipe = FusionPipeline(camera, T_camera_laser)
    ranged = 0
    for f in range(8):
        scans = []
        for j in range(3):
            r0 = clear.ranges + rng.normal(0.0, 0.01, n)
            d = rng.exponential(4.0, n)
            r = np.where(view & (d < r0), np.where(rng.random(n) < 0.8, d, np.inf), r0)
            if j == 1:  # the paired scan: the sheet over every body beam
                r[body] = 0.5 + rng.normal(0.0, 0.005, body.size)
            else:
                reach = rng.random(body.size) < 0.6
                r[body] = np.where(reach, r0[body], 0.5 + rng.normal(0.0, 0.005, body.size))
            stamp = FRAME_NS * f + SCAN_NS * (j - 1)
            scans.append(
                LaserScan(stamp, clear.angle_min, clear.angle_increment, r, range_min=0.05, range_max=30.0)
            )
        res = pipe.process(scans[1], ThermalFrame(scans[1].stamp_ns, img), scans)
        assert res.smoke_detected and len(res.persons) == 1
        got = res.persons[0].range_m
        assert got is None or got == pytest.approx(truth, abs=0.05)
        ranged += got is not None
    assert ranged >= 5
