"""A tracked person's range held over a short gap in its body echoes (fusion/held_range.py): dense smoke,
a person walking away whose echoes stop (the laser no longer reaches the body). Simulated data: the
synthetic rig of fusion_scenes.py, with smoke echoes drawn here."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from fusion_scenes import Scene, make_scan, make_thermal, person_truth

from lasertherm.fusion.config import FusionConfig
from lasertherm.fusion.held_range import held_range
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.fusion.tracking import Track
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

FRAME_NS = 100_000_000  # 10 Hz frames
X0, Y, RAD = 1.8, 0.2, 0.2


def _walk(
    camera: CameraModel,
    T_camera_laser: RigidTransform,
    seed: int,
    frames: int,
    lost_from: int,
    *,
    walk: tuple[float, float] = (1.0, Y),
    smoke: bool = True,
    passing: int | None = None,
) -> list[tuple[LaserScan, ThermalFrame, float]]:
    """Frames of a person walking away along +x, ``walk = (speed m/s, lateral offset m)``: in smoke every beam
    in view gives a smoke echo in front of its surface (50 %) or nothing, the body's beams the body in 60 % of
    them until frame ``lost_from``, from then on only smoke echoes in front of it or nothing (the laser no
    longer reaches the body). ``passing``: in that frame three beams in the middle of the body see the wall
    behind it. Returns (scan, frame, true range) per frame."""
    rng = np.random.default_rng(seed)
    speed, y = walk
    out = []
    for k in range(frames):
        x = X0 + speed * k * FRAME_NS * 1e-9
        scene = Scene(wall_x=8.0, persons=[(x, y, RAD)])
        clear = make_scan(scene, rng, sigma=0.01, stamp_ns=FRAME_NS * k)
        r = clear.ranges.copy()
        body = np.flatnonzero(np.abs(r - person_truth(x, y, RAD)) < RAD)
        if smoke:
            view = np.abs(clear.angles) < np.radians(35.0)
            d = rng.uniform(0.3, 0.8, r.size) * np.where(np.isfinite(r), r, 8.0)
            smoke_r = np.where(rng.random(r.size) < 0.5, d, np.inf)
            keep = np.zeros(r.size, dtype=bool)
            if k < lost_from:
                keep[body] = rng.random(body.size) < 0.6
            r = np.where(view & ~keep, smoke_r, r)
        if passing == k:
            mid = body[body.size // 2 - 1 : body.size // 2 + 2]
            r[mid] = 8.0 / np.cos(clear.angles[mid])
        scan = LaserScan(
            FRAME_NS * k, clear.angle_min, clear.angle_increment, r, range_min=0.05, range_max=30.0
        )
        img = make_thermal(scene, camera, T_camera_laser, rng, stamp_ns=FRAME_NS * k)
        out.append((scan, img, person_truth(x, y, RAD)))
    return out


def _ranges(
    frames: list[tuple[LaserScan, ThermalFrame, float]],
    camera: CameraModel,
    T_camera_laser: RigidTransform,
    config: FusionConfig | None = None,
) -> list[tuple[float | None, float]]:
    pipe = FusionPipeline(camera, T_camera_laser, config)
    got = []
    for scan, frame, _ in frames:
        res = pipe.process(scan, frame, [scan])
        assert len(res.persons) == 1
        p = res.persons[0]
        got.append((p.range_m, p.range_age_s))
        # the JSON tells a held range by its age (0: measured in this frame; null without a range)
        want_age = None if p.range_m is None else round(p.range_age_s, 3)
        assert p.to_json_dict()["range_age_s"] == want_age
    return got


@pytest.mark.parametrize(("seed", "speed", "held"), [(1, 0.3, 3), (2, 0.4, 3), (5, 1.0, 1), (6, 1.2, 1)])
def test_a_walker_whose_echoes_stop_keeps_the_moved_range_while_a_stop_would_not_take_it_off(
    camera: CameraModel, T_camera_laser: RigidTransform, seed: int, speed: float, held: int
) -> None:
    """A slow walker keeps its range for hold_s (three 10 Hz frames), one at 1-1.2 m/s for one frame: had it
    stopped when the echoes stopped, the range moved by 0.2 m in two frames would be off by that much."""
    frames = _walk(camera, T_camera_laser, seed, 10, lost_from=5, walk=(speed, Y))
    got = _ranges(frames, camera, T_camera_laser)
    truth = [t for *_, t in frames]
    assert all(r is not None and age == 0 for r, age in got[2:5])  # measured while the body is reached
    for k in range(5, 5 + held):  # 0.1, 0.2, 0.3 s after the last measured range: moved by the range rate
        r, age = got[k]
        assert r is not None and age == pytest.approx(0.1 * (k - 4))
        assert r == pytest.approx(truth[k], abs=0.04)  # the walk taken into account
    assert all(r is None for r, _ in got[5 + held :])  # then no range, and never held from a held one
    off = _ranges(frames, camera, T_camera_laser, FusionConfig(hold_s=0.0))
    assert all(r is None for r, _ in off[5:])  # the frame's own echoes give none (fails without the rule)


def test_a_beam_passing_where_the_body_should_be_holds_nothing(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    plain = _ranges(_walk(camera, T_camera_laser, 3, 7, lost_from=5), camera, T_camera_laser)
    assert plain[5][0] is not None and plain[5][1] > 0  # held
    got = _ranges(_walk(camera, T_camera_laser, 3, 7, lost_from=5, passing=5), camera, T_camera_laser)
    assert got[4][0] is not None and got[5][0] is None  # the wall seen where the body would be: not there


def test_nothing_is_held_in_clear_air(camera: CameraModel, T_camera_laser: RigidTransform) -> None:
    """A body the laser stops seeing in clear air (here: its beams give no return) is not given its old
    range: there the laser sees what is in front of it."""
    frames = _walk(camera, T_camera_laser, 4, 8, lost_from=99, smoke=False)
    for k in (5, 6):
        scan = frames[k][0]
        r = scan.ranges.copy()
        r[np.abs(r - frames[k][2]) < RAD] = np.inf
        frames[k] = (replace(scan, ranges=r), frames[k][1], frames[k][2])
    got = _ranges(frames, camera, T_camera_laser)
    assert all(r is not None for r, _ in got[:5])
    assert got[5][0] is None and got[6][0] is None


def test_held_range_needs_a_range_rate_and_a_recent_range() -> None:
    cfg = FusionConfig()
    n = 3600
    scan = LaserScan(5 * FRAME_NS, -np.pi, 2 * np.pi / n, np.full(n, np.inf), range_min=0.05, range_max=30.0)
    tr = Track(1, np.array([2.0, 0.0]), 4 * FRAME_NS)
    tr.range_m, tr.range_ns = 2.4, 4 * FRAME_NS
    ext = (-0.1, 0.1)
    assert held_range(tr, 5 * FRAME_NS, [scan], ext, cfg) is None  # no range rate: no hold
    for k in range(5):
        tr.remember(FRAME_NS * k, 0.0, 2.0 + 0.1 * k)
    r, age = held_range(tr, 5 * FRAME_NS, [scan], ext, cfg) or (0.0, 0.0)
    assert r == pytest.approx(2.5) and age == pytest.approx(0.1)  # 1 m/s for 0.1 s
    assert held_range(tr, 6 * FRAME_NS, [scan], ext, cfg) is None  # 0.2 m in 0.2 s: a stop would be off by it
    longer = replace(cfg, hold_s=1.0)
    assert held_range(tr, 8 * FRAME_NS, [scan], ext, longer) is None  # 0.4 s: too few ranges in 0.5 s
    slow = Track(2, np.array([2.0, 0.0]), 4 * FRAME_NS)
    slow.range_m, slow.range_ns = 2.08, 4 * FRAME_NS
    for k in range(5):
        slow.remember(FRAME_NS * k, 0.0, 2.0 + 0.02 * k)
    r, age = held_range(slow, 7 * FRAME_NS, [scan], ext, cfg) or (0.0, 0.0)
    assert r == pytest.approx(2.14) and age == pytest.approx(0.3)  # 0.2 m/s for hold_s
    assert held_range(slow, 8 * FRAME_NS, [scan], ext, cfg) is None  # older than hold_s
    two = Track(3, np.array([2.0, 0.0]), 4 * FRAME_NS)
    two.range_m, two.range_ns = 2.0, 4 * FRAME_NS
    two.remember(FRAME_NS * 2, 0.0, 2.0)
    two.remember(FRAME_NS * 4, 0.0, 2.0)
    assert held_range(two, 5 * FRAME_NS, [scan], ext, cfg) is None  # two ranges: no rate to trust
    wall = replace(scan, ranges=np.full(n, 6.0))
    assert held_range(tr, 5 * FRAME_NS, [wall], ext, cfg) is None  # beams pass where the body should be
    assert held_range(tr, 5 * FRAME_NS, [scan], ext, replace(cfg, hold_s=0.0)) is None


def test_a_person_cut_by_the_images_edge_holds_nothing(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    """A body at the image's left edge (its region touches the edge: part of the body, perhaps its nearest
    point, is out of view) keeps no range once its echoes stop (before the edge rule: held for two frames)."""
    frames = _walk(camera, T_camera_laser, 3, 7, lost_from=5, walk=(0.3, 1.0))
    got = _ranges(frames, camera, T_camera_laser)
    assert all(r is not None for r, _ in got[:5])  # measured: the laser sees the body
    assert got[5][0] is None and got[6][0] is None


def test_a_range_of_the_frame_history_is_moved_only_by_ranges_on_other_scans() -> None:
    """The frame history's ranges of a standing body 3.3 m away through a pile-up sheet (the scene of
    test_frame_history.py, seed 6): 3.309, 3.240, 3.208 m in three frames, drifting nearer as smoke echoes in
    front of the body join the fronts over the same past scans. Their slope (-0.5 m/s) is no measured
    motion: the ranges rest on shared scans. Before, the held range took it to 3.158 and 3.108 m (19 cm in
    front of the body); now the last range is held unmoved for at most hold_s / 2, and a rate moves it only
    once the ranges span more than history_s."""
    cfg = FusionConfig()
    n = 360
    scan = LaserScan(6 * FRAME_NS, -np.pi, 2 * np.pi / n, np.full(n, np.inf), range_min=0.05, range_max=30.0)
    ext = (-0.05, 0.05)
    tr = Track(1, np.array([3.2, 0.0]), 5 * FRAME_NS)
    for k, r in ((3, 3.309), (4, 3.240), (5, 3.208)):
        tr.remember(FRAME_NS * k, 0.0, r)
        tr.range_m, tr.range_ns, tr.history_range_ns = r, FRAME_NS * k, FRAME_NS * k
    r, age = held_range(tr, 6 * FRAME_NS, [scan], ext, cfg) or (0.0, 0.0)
    assert r == pytest.approx(3.208) and age == pytest.approx(0.1)  # unmoved
    assert held_range(tr, 7 * FRAME_NS, [scan], ext, cfg) is None  # 0.2 s > hold_s / 2 without a rate
    # the same ranges measured in each frame's own scans (independent echoes): their rate moves it
    own = Track(2, np.array([3.2, 0.0]), 5 * FRAME_NS)
    for k, r in ((3, 3.309), (4, 3.240), (5, 3.208)):
        own.remember(FRAME_NS * k, 0.0, r)
        own.range_m, own.range_ns = r, FRAME_NS * k
    r, _ = held_range(own, 6 * FRAME_NS, [scan], ext, cfg) or (0.0, 0.0)
    assert r == pytest.approx(3.208 - 0.0505, abs=1e-3)
    # ranges of the frame history spanning more than history_s: the first and the last share no scan
    long = Track(3, np.array([3.2, 0.0]), 5 * FRAME_NS)
    for k in range(6):
        long.remember(FRAME_NS * k, 0.0, 3.5 - 0.05 * k)
        long.range_m, long.range_ns, long.history_range_ns = 3.5 - 0.05 * k, FRAME_NS * k, FRAME_NS * k
    r, _ = held_range(long, 6 * FRAME_NS, [scan], ext, cfg) or (0.0, 0.0)
    assert r == pytest.approx(3.2)  # 0.5 m/s for 0.1 s


def test_no_range_is_held_for_a_region_where_an_unseen_track_may_be(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    """The walker of the first test (held for three frames once its echoes stop), but a second person was
    last seen 0.1 s before at 4 m, 1.5 deg beside it, and is not seen now (hidden behind the walker: two
    persons crossing). The walker's region is within the gates of both tracks: which body it shows is
    ambiguous, and a held range (the near track's) could be given to the far body. None is held then."""
    frames = _walk(camera, T_camera_laser, 1, 8, lost_from=5, walk=(0.3, Y))
    pipe = FusionPipeline(camera, T_camera_laser)
    got = []
    for k, (scan, frame, _) in enumerate(frames):
        if k == 5:
            prev = frames[4][0].stamp_ns
            b = float(np.arctan2(Y, X0 + 0.3 * 0.5)) + np.radians(1.5)
            hidden = Track(99, np.array([4.0 * np.cos(b), 4.0 * np.sin(b)]), prev, has_range=True)
            hidden.range_m, hidden.range_ns = 4.0, prev
            pipe.tracker.tracks.append(hidden)
        res = pipe.process(scan, frame, [scan])
        assert len(res.persons) == 1
        got.append(res.persons[0].range_m)
    assert all(r is not None for r in got[2:5])  # measured
    assert got[5] is None  # held without the hidden track (the first test); not with it
    assert res.persons[0].track_id != 99
