"""How far back the frame history reaches for a person the scanner puts few beams on (issue 16: a 1°
scanner at 10 Hz, the family's member "1° 10 Hz, all smoke echoes"). Simulated data: the synthetic rig of
fusion_scenes.py, its 0.1° scan taken at every 10th beam, with smoke echoes drawn here."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from test_frame_history import coarse_body_setup

from lasertherm.fusion.config import FusionConfig
from lasertherm.fusion.frame_history import _if_steady, history_span
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.fusion.surface import Surface
from lasertherm.fusion.tracking import Track
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

FRAME_NS = 100_000_000  # 10 Hz scans, one per 10 Hz frame


def _scan(inc_deg: float) -> LaserScan:
    n = round(360 / inc_deg)
    return LaserScan(0, -np.pi, np.radians(inc_deg), np.full(n, np.inf))


def test_the_reach_is_longer_only_where_the_scanner_puts_few_beams_on_the_body() -> None:
    """``history_coarse_s`` (0.5 s) for a window of fewer than 8 beams (after the edge margin) whose track
    is beyond 2.5 m on a 1° scanner (or has no range yet), in a frame with only its paired scan;
    ``history_s`` (0.3 s) for a near track, a wide window, a finer or a faster scanner."""
    cfg = FusionConfig()
    narrow = (np.radians(-3.0), np.radians(3.0))  # 6° of image: 4-5 beams of 1° after the margin
    wide = (np.radians(-8.0), np.radians(8.0))
    assert history_span(_scan(1.0), narrow, 5.0, cfg) == pytest.approx(cfg.history_coarse_s)
    assert history_span(_scan(1.0), narrow, float("nan"), cfg) == pytest.approx(cfg.history_coarse_s)
    assert history_span(_scan(1.0), narrow, 2.0, cfg) == pytest.approx(cfg.history_s)  # near: 10 beams
    assert history_span(_scan(1.0), wide, 5.0, cfg) == pytest.approx(cfg.history_s)
    assert history_span(_scan(0.25), narrow, 5.0, cfg) == pytest.approx(cfg.history_s)  # 19 beams
    # a frame with two or more scans (a scanner faster than 10 Hz): the short reach
    assert history_span(_scan(1.0), narrow, 5.0, cfg, frame_scans=2) == pytest.approx(cfg.history_s)


def _far_frames(
    camera: CameraModel,
    T_camera_laser: RigidTransform,
    x: float,
    y: float,
    seed: int,
    body_in: Callable[[int, np.random.Generator], bool] | None = None,
) -> list[tuple[LaserScan, ThermalFrame, float]]:
    """Sixteen 1° scans of a standing body ``x, y`` (4.6-5.7 m away: 4-5 beams) in smoke: in the first
    three every beam on the body returns it, then one of them in 70 % of the scans (medium smoke on a
    coarse scanner: about one body echo a scan; ``body_in(k, rng)``: whether scan ``k`` has one), every other
    beam in view a smoke echo 10-95 % of the way (90 %) or nothing. Returns (scan, frame, true range)."""
    rng = np.random.default_rng(seed)
    truth, clear, img, body, view = coarse_body_setup(camera, T_camera_laser, x, y, rng)
    out = []
    for k in range(16):
        r = clear.ranges + rng.normal(0.0, 0.015, clear.n_beams)
        d = rng.uniform(0.1, 0.95, clear.n_beams) * r
        rr = np.where(view, np.where(rng.random(clear.n_beams) < 0.9, d, np.inf), r)
        if k < 3:
            rr[body] = r[body]
        elif body_in(k, rng) if body_in is not None else rng.random() < 0.7:
            keep = rng.choice(body, size=1)
            rr[keep] = r[keep]
        scan = LaserScan(
            FRAME_NS * k, clear.angle_min, clear.angle_increment, rr, range_min=0.05, range_max=30.0
        )
        out.append((scan, ThermalFrame(FRAME_NS * k, img), truth))
    return out


def test_a_far_body_with_about_one_echo_a_scan_gets_ranges_over_half_a_second(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    """Over 0.3 s (the frame's scan and three past ones) a body that returns about one echo a scan has too
    few echoes for a surface over frames most of the time (4-5 needed, :func:`.frame_history.echoes_needed`);
    over 0.5 s (six scans) it has them more often. Ten bodies, 13 frames each after the first three: ranged
    in 49 frames with the reach of 0.3 s, 72 with 0.5 s (when written); every range the body's."""
    ranged = {}
    for reach in (0.3, 0.5):
        n = 0
        for seed in range(10):
            x, y = 4.6 + 0.15 * (seed % 8), -0.4 + 0.1 * (seed % 9)
            pipe = FusionPipeline(camera, T_camera_laser, FusionConfig(history_coarse_s=reach))
            for k, (scan, frame, truth) in enumerate(_far_frames(camera, T_camera_laser, x, y, seed)):
                res = pipe.process(scan, frame, [scan])
                assert len(res.persons) == 1
                r = res.persons[0].range_m
                assert r is None or r == pytest.approx(truth, abs=0.1)  # never a smoke echo
                n += k >= 3 and r is not None
        ranged[reach] = n
    assert ranged[0.5] >= ranged[0.3] + 15
    assert FusionConfig().history_coarse_s == pytest.approx(0.5)


def test_a_far_body_seen_in_the_previous_scan_only_gets_its_range(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    """Every third scan (after the first three) gives the body no echo: its beams all end in smoke in front
    of it. Where the scanner puts few beams on the body, a surface over frames whose newest echo is the
    previous frame's scan gives the range then (before: an echo of the frame's own scans was required, and
    none of those frames was ranged); every range the body's."""
    no_echo = {}
    for reach in (0.3, 0.5):
        n = 0
        for seed in range(6):
            x, y = 4.6 + 0.2 * seed, 0.3 - 0.1 * seed
            pipe = FusionPipeline(camera, T_camera_laser, FusionConfig(history_coarse_s=reach))
            frames = _far_frames(camera, T_camera_laser, x, y, seed, body_in=lambda k, _rng: k % 3 != 2)
            for k, (scan, frame, truth) in enumerate(frames):
                p = pipe.process(scan, frame, [scan]).persons[0]
                assert p.range_m is None or p.range_m == pytest.approx(truth, abs=0.1)
                n += k >= 3 and k % 3 == 2 and p.range_m is not None and p.range_age_s == 0  # not held
        no_echo[reach] = n
    assert no_echo[0.3] == 0
    assert no_echo[0.5] >= 4  # 6 of the 24 such frames when written


def test_a_range_resting_on_the_previous_scan_needs_a_slow_body() -> None:
    """A surface over frames with no echo in this frame's scan (only in the previous frame's) gives its
    range only where the track's rate moves the body over that frame by at most what a held range may be
    off by (0.15 m): a runner turning 5.7 m away at 1.6 m/s was 0.3 m off one frame later (smoke_scenes
    ``run``, 1° scanner); a walker at 0.5 m/s keeps it; without a rate, nothing."""
    cfg = FusionConfig()
    surf = Surface(
        5.6,
        0.1,
        np.array([185, 186], dtype=np.intp),
        0.3,
        0.01,
        0.2,
        np.array([0.09, 0.1]),
        np.array([5.6, 5.61]),
    )
    now = LaserScan(10 * FRAME_NS, -np.pi, np.radians(1.0), np.full(360, np.inf))  # no echo on it now
    for speed, kept in ((1.6, False), (0.5, True)):
        tr = Track(1, np.array([5.5, 0.5]), 9 * FRAME_NS)
        for k in range(10):
            tr.remember(k * FRAME_NS, 0.1, 4.0 + speed * 0.1 * k)
        assert (_if_steady(surf, [now], tr, 10 * FRAME_NS, cfg, 5.6) is not None) == kept
    tr = Track(1, np.array([5.5, 0.5]), 9 * FRAME_NS)
    tr.remember(9 * FRAME_NS, 0.1, None)  # no range, no rate
    assert _if_steady(surf, [now], tr, 10 * FRAME_NS, cfg, 5.6) is None
    echo = LaserScan(10 * FRAME_NS, -np.pi, np.radians(1.0), np.where(np.arange(360) == 185, 5.6, np.inf))
    assert _if_steady(surf, [echo], tr, 10 * FRAME_NS, cfg, 5.6) == 5.6  # an echo of now: as before
