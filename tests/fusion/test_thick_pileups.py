"""A far body behind a thick pile-up for a second (issue 16, the family's "many thick pile-ups" member): the
0.5° scanner at 20 Hz gives it one or two echoes per 10 Hz frame, fewer than the frame history's last 0.3 s
hold of it, so the scans of the last 0.5 s are searched too (:func:`.frame_history.range_over_frames`);
their range must not lie behind this frame's own echoes (:func:`.frame_history.not_behind_now`). And a held
range stays near a walker that turns back (:func:`.held_range.held_range`). Simulated data: the synthetic rig
of fusion_scenes.py and the sheet scans of test_pileups.py."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from fusion_scenes import Scene, make_thermal, person_truth
from test_pileups import _sheet_scans

from lasertherm.fusion.config import FusionConfig, SurfaceConfig
from lasertherm.fusion.frame_history import not_behind_now
from lasertherm.fusion.held_range import held_range
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.fusion.surface import Surface
from lasertherm.fusion.tracking import Track
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

FRAME_NS = 100_000_000


def _frame_ranges(
    camera: CameraModel,
    T_camera_laser: RigidTransform,
    scene: Scene,
    scans: list[LaserScan],
    cfg: FusionConfig,
) -> list[float | None]:
    """The person's range in each 10 Hz frame (the even scans, each with the scans beside it)."""
    img = make_thermal(scene, camera, T_camera_laser, np.random.default_rng(0)).temperature_c
    pipe = FusionPipeline(camera, T_camera_laser, cfg)
    out = []
    for k in range(0, len(scans), 2):
        res = pipe.process(scans[k], ThermalFrame(scans[k].stamp_ns, img), scans[max(k - 1, 0) : k + 2])
        assert res.smoke_detected and len(res.persons) == 1
        out.append(res.persons[0].range_m)
    return out


def test_a_far_body_behind_a_thick_pile_up_gets_its_range_from_the_last_half_second(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    """A body 4.5 m away, from the fourth frame on behind a sheet 2.5 m away (every body beam echoes from the
    sheet or returns nothing; a beam of the scans between the paired ones reaches the body with probability
    0.08: 1-2 body echoes per frame). Over the ten sheet frames of six recordings the range comes in at least
    38 frames (40 measured; without the longer search 30; on main, whose held ranges were held longer, 34),
    never another one."""
    scene = Scene(wall_x=8.0, persons=[(4.7, 0.0, 0.2)])
    truth = person_truth(4.7, 0.0, 0.2)
    counts = {}
    for name, cfg in (("long", FusionConfig()), ("short", replace(FusionConfig(), history_long_s=0.0))):
        ranged = 0
        for seed in range(6):
            scans, _ = _sheet_scans(scene, seed, 27, sheet_m=2.5, body_p=0.08)
            got = _frame_ranges(camera, T_camera_laser, scene, scans, cfg)
            assert all(r is None or r == pytest.approx(truth, abs=0.1) for r in got), (name, seed, got)
            ranged += sum(r is not None for r in got[3:])
        counts[name] = ranged
    assert counts["long"] >= 38, counts
    assert counts["short"] <= 34, counts  # the 0.3 s alone


def test_a_range_over_half_a_second_is_not_behind_the_echoes_of_now() -> None:
    """A surface found over the last 0.5 s whose echoes in this frame's scans lie at 3.06-3.18 m: a front
    fitted to all its echoes that extrapolates to 3.51 m now (the family's pile-ups member, light smoke: a
    body 3.2 m away) is behind them and refused; 3.10 m is not; without an echo of now, nothing."""
    n, inc = 720, np.radians(0.5)
    index = np.arange(356, 364)
    now_r = np.array([3.18, 3.12, 3.06, 3.09, 3.10, 3.13, 3.15, 3.17])
    ranges = np.full(n, np.inf)
    ranges[index] = now_r
    scan = LaserScan(0, -np.pi, inc, ranges, range_min=0.05, range_max=30.0)
    a = -np.pi + inc * index.astype(np.float64)
    surf = Surface(3.06, 0.0, index, 0.2, 0.02, 0.3, a, now_r, index, 3)
    sc = SurfaceConfig()
    assert not not_behind_now(surf, 3.51, [scan], sc)
    assert not_behind_now(surf, 3.10, [scan], sc)
    empty = LaserScan(0, -np.pi, inc, np.full(n, np.inf), range_min=0.05, range_max=30.0)
    assert not not_behind_now(surf, 3.10, [empty], sc)


def test_a_walkers_range_is_held_only_while_a_turn_back_keeps_it_near_the_body() -> None:
    """A walker's measured ranges of the last second (the family's pile-ups member, medium smoke, ``walk``
    seed 2 at 7.6-8.6 s) rise 5.28 -> 5.70 m and fall to 5.64 m: it turned at the end of its path and walks
    back at 0.8 m/s, while the rate of the last second still says 0.43 m/s away (held for 0.3 s, its range
    went to 5.72 m, 0.33 m behind the body). A range is held only while ``(|rate| + link_speed_mps) · age``
    stays within ``link_speed_mps · hold_s`` in a frame of three or more scans: this one for 0.2 s, not 0.3 s
    (before: 0.3 s); a standing body's for 0.3 s; with one scan per frame as before."""
    cfg = FusionConfig()
    n = 360
    ext = (-0.05, 0.05)
    last = 10

    def scan(k: int) -> LaserScan:
        r = np.full(n, np.inf)
        return LaserScan(k * FRAME_NS, -np.pi, 2 * np.pi / n, r, range_min=0.05, range_max=30.0)

    def track(rs: tuple[float, ...]) -> Track:
        tr = Track(1, np.array([5.6, 0.0]), last * FRAME_NS)
        for k, r in enumerate(rs):
            tr.remember(FRAME_NS * k, 0.0, r)
            tr.range_m, tr.range_ns = r, FRAME_NS * k
        return tr

    def held(tr: Track, age: int, n_scans: int = 3) -> tuple[float, float] | None:
        now = [scan(last + age)] * n_scans  # the frame's own scans: a 20 Hz scanner's three
        return held_range(tr, (last + age) * FRAME_NS, now, ext, cfg)

    turned = track((5.28, 5.31, 5.41, 5.48, 5.52, 5.64, 5.68, 5.68, 5.69, 5.70, 5.64))
    assert held(turned, 1) is not None and held(turned, 2) is not None
    assert held(turned, 3) is None
    assert held(turned, 3, n_scans=1) is not None  # one scan per frame (a 10 Hz scanner): as before
    standing = track((5.64,) * (last + 1))
    got = held(standing, 3)
    assert got is not None and got[0] == pytest.approx(5.64)
