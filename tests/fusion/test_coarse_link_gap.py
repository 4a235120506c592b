"""One lost beam inside a body on a coarse scanner (issue 16; the family's "1° 10 Hz, all smoke echoes").
Simulated data: the synthetic rig of fusion_scenes.py, its 0.1° scan taken at every 10th beam (1°), with
smoke echoes drawn here.

On a 1° scanner ``link_gap_deg`` (1°) is a single beam step: a beam inside the body that ends in smoke in
front of it (common in smoke) split the body's run in two, each too short for a surface. A link gap of at
least ``link_gap_min_beams`` (2) steps bridges one lost beam; on scanners of 0.5° and finer 1° is two
steps or more already, and the legs' neighbours-only rule (``link_gap_max_beams`` 1) stays one step.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from test_frame_history import coarse_body_setup

from lasertherm.fusion.config import FusionConfig, SurfaceConfig
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.fusion.surface import angle_gap_beams, link_gap_beams, solid_surface
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

FRAME_NS = 100_000_000  # 10 Hz


def _scan(inc_deg: float) -> LaserScan:
    n = round(360 / inc_deg)
    return LaserScan(0, -np.pi, np.radians(inc_deg), np.full(n, 5.0))


def test_one_lost_beam_is_bridged_only_where_1_degree_is_a_single_beam() -> None:
    sc = SurfaceConfig()
    assert sc.link_gap_min_beams == 2
    assert angle_gap_beams(_scan(1.0), sc) == 2
    assert angle_gap_beams(_scan(2.0), sc) == 2
    assert angle_gap_beams(_scan(0.5), sc) == 2  # as before: 1° is two steps
    assert angle_gap_beams(_scan(0.25), sc) == 4
    assert link_gap_beams(_scan(1.0), 3, sc) == 2
    neighbours = replace(sc, link_gap_deg=0.0, link_gap_frac=0.0, link_gap_max_beams=1)  # legs.py's rule
    assert angle_gap_beams(_scan(1.0), neighbours) == 1
    assert link_gap_beams(_scan(1.0), 3, neighbours) == 1


def test_a_body_with_one_beam_lost_in_smoke_is_one_surface() -> None:
    """Five 1° beams on a body 5 m away (a window of five: ``link_gap_frac`` gives one step), the middle one
    ending in smoke 1.1 m from the scanner: two runs of two beams with one link step, one surface of four
    with two (its range the body's)."""
    rng = np.random.default_rng(3)
    n = 360
    inc = np.radians(1.0)
    a = -np.pi + inc * np.arange(n)
    r = np.full(n, 8.0) + rng.normal(0.0, 0.015, n)
    body = np.flatnonzero(np.abs(a) <= np.radians(2.5))  # 5 beams
    r[body] = 5.0 + 0.2 * (1 - np.cos(a[body] * 5.0 / 0.2)) + rng.normal(0.0, 0.01, body.size)
    r[body[2]] = 1.1  # the lost beam: a smoke echo in front of the body
    scan = LaserScan(0, -np.pi, inc, r, range_min=0.05, range_max=30.0)
    lo, hi = np.radians(-2.7), np.radians(2.7)
    one_step = replace(SurfaceConfig(), link_gap_min_beams=1)
    assert solid_surface(scan, lo, hi, one_step) is None
    surf = solid_surface(scan, lo, hi, SurfaceConfig())
    assert surf is not None
    assert surf.index.size == 4
    assert surf.range_m == pytest.approx(5.0, abs=0.03)


@pytest.mark.parametrize("smoke_share", [0.0, 0.4])
def test_a_far_body_behind_a_thin_post_gets_its_range_on_a_coarse_scanner(
    camera: CameraModel, T_camera_laser: RigidTransform, smoke_share: float
) -> None:
    """A body 4.5-4.9 m away on a 1° scanner at 10 Hz (5 beams on it), its middle beam ending 2 m from the
    scanner in every scan (a thin post, a cable, a clump of smoke in front of it), the other beams in view
    smoke echoes 10-95 % of the way in ``smoke_share`` of the scans' beams: six bodies, 10 frames each.
    With one link step the body is two runs of two beams in every scan and in every frame's history: no range
    in clear air (27 frames in smoke, from the smoke rules' other paths, when written); with two 54 of the
    60 frames get the body's range either way (when written)."""
    ranged = {}
    for min_beams in (1, 2):
        cfg = FusionConfig(surface=replace(SurfaceConfig(), link_gap_min_beams=min_beams))
        n = 0
        for seed in range(6):
            rng = np.random.default_rng(seed)
            x, y = 4.5 + 0.08 * seed, 0.25 - 0.1 * seed
            truth, clear, img, body, view = coarse_body_setup(camera, T_camera_laser, x, y, rng)
            pipe = FusionPipeline(camera, T_camera_laser, cfg)
            for k in range(10):
                rr = clear.ranges + rng.normal(0.0, 0.015, clear.n_beams)
                smoke = view & (rng.random(clear.n_beams) < smoke_share)
                smoke[body] = False
                rr = np.where(smoke, rng.uniform(0.1, 0.95, clear.n_beams) * rr, rr)
                rr[body[body.size // 2]] = 2.0
                scan = LaserScan(
                    FRAME_NS * k, clear.angle_min, clear.angle_increment, rr, range_min=0.05, range_max=30.0
                )
                res = pipe.process(scan, ThermalFrame(FRAME_NS * k, img), [scan])
                assert len(res.persons) == 1
                got = res.persons[0].range_m
                assert got is None or got == pytest.approx(truth, abs=0.1)
                n += got is not None
        ranged[min_beams] = n
    assert ranged[2] >= 50
    assert ranged[1] <= ranged[2] - 20
