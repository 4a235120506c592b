"""A range held over a gap in the body's echoes where the scan plane crosses the legs (fusion/held_range.py,
``room_for_a_leg``). Simulated data: the synthetic rig of fusion_scenes.py; the scan sees two leg cylinders
with a gap between them and the wall behind, the thermal image the whole body (one wider cylinder from
0.6 m below the plane to 1.0 m above it: the plane at leg height); smoke drawn here."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scenes import Scene, make_scan, make_thermal, person_truth
from test_coarse_scanners import coarse

from lasertherm.fusion.held_range import room_for_a_leg
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan

LEG_R = 0.075
FRAME_NS = 100_000_000  # 10 Hz frames
SCAN_NS = 40_000_000  # 25 Hz scans: three in a frame's +-50 ms
X0, SPEED = 3.0, 0.5  # walking away along +x (m, m/s)
LEGS_Y = 0.13  # leg centres at +-0.13 m: 11 cm between them


def _scan(x: float, stamp_ns: int, rng: np.random.Generator, *, legs_lost: bool, gone: bool) -> LaserScan:
    """A 0.5° scan of the legs at ``x`` in smoke: 40 % of the beams an echo in front (70 %) or no return.
    ``legs_lost``: every beam on a leg is lost to smoke (the laser does not reach the legs in this scan),
    while the beams through the gap and beside the legs still see the wall. ``gone``: no legs at all, and
    every beam within 0.3 m of the body's axis sees the wall (the smoke elsewhere)."""
    persons = [] if gone else [(x, -LEGS_Y, LEG_R), (x, LEGS_Y, LEG_R)]
    clear = coarse(make_scan(Scene(wall_x=8.0, persons=persons), rng, sigma=0.01, stamp_ns=stamp_ns), 5)
    r = clear.ranges.copy()
    on_leg = np.isfinite(r) & (r < 0.5 * (x + 8.0))
    lost = np.isfinite(r) & ((rng.random(r.size) < 0.4) | (on_leg & legs_lost))
    if gone:
        lost &= np.abs(clear.angles) > np.arctan2(0.3, x)
    echo = lost & (rng.random(r.size) < 0.7)
    r[lost] = np.inf
    r[echo] = clear.ranges[echo] * rng.uniform(0.2, 0.8, int(np.count_nonzero(echo)))
    return LaserScan(stamp_ns, clear.angle_min, clear.angle_increment, r, range_min=0.05, range_max=30.0)


def _walk(
    camera: CameraModel, T_camera_laser: RigidTransform, seed: int, *, gone: bool = False
) -> list[tuple[float | None, float, float]]:
    """Eight frames of the walker: the laser reaches the legs in frames 0-5, not in 6 and 7 (``gone``: in
    6 and 7 there is nothing there). Per frame (range, its age, true range of the nearer leg)."""
    rng = np.random.default_rng(seed)
    pipe = FusionPipeline(camera, T_camera_laser)
    out: list[tuple[float | None, float, float]] = []
    for k in range(8):
        t_ns = FRAME_NS * k
        x = X0 + SPEED * t_ns * 1e-9
        body = Scene(wall_x=8.0, persons=[(x, 0.0, 0.25)])
        frame = make_thermal(body, camera, T_camera_laser, rng, stamp_ns=t_ns, person_z=(-0.6, 1.0))
        scans = [
            _scan(x, t_ns + SCAN_NS * (j - 1), rng, legs_lost=k >= 6, gone=gone and k >= 6) for j in range(3)
        ]
        res = pipe.process(scans[1], frame, scans)
        assert res.smoke_detected
        assert len(res.persons) == 1
        p = res.persons[0]
        out.append((p.range_m, p.range_age_s, person_truth(x, LEGS_Y, LEG_R)))
    return out


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_legs_lost_to_smoke_keep_their_moved_range_though_beams_pass_between_them(
    camera: CameraModel, T_camera_laser: RigidTransform, seed: int
) -> None:
    """A walker at leg height (0.5 m/s away, 3-3.4 m) whose legs the laser stops reaching for two frames:
    the beams through the legs' gap and beside them (the image extent is the torso's) see the wall in every
    scan. A body is opaque, but that is no beam through a leg: the range is held (moved by the range rate)
    for the first frame without echoes. Before room_for_a_leg the whole extent's passing beams refused every
    hold at leg height: no range in frames 6 and 7."""
    got = _walk(camera, T_camera_laser, seed)
    assert sum(r is not None and age == 0 for r, age, _ in got[:6]) >= 4  # measured while the laser reaches
    r, age, truth = got[6]
    assert r is not None and age == pytest.approx(0.1, abs=0.02)  # held: the last range 0.1 s ago
    assert r == pytest.approx(truth, abs=0.06)
    for r, _age, truth in got:
        assert r is None or r == pytest.approx(truth, abs=0.1)  # never another range


@pytest.mark.parametrize("seed", [1, 2])
def test_nothing_held_where_every_beam_passes(
    camera: CameraModel, T_camera_laser: RigidTransform, seed: int
) -> None:
    """The same walk, but in frames 6 and 7 the legs are not there and every beam of the extent sees the
    wall: no room for a leg is left, nothing is held (a guard: the whole-extent test refused it too)."""
    got = _walk(camera, T_camera_laser, seed, gone=True)
    assert got[5][0] is not None
    assert got[6][0] is None and got[7][0] is None


def test_room_for_a_leg_needs_a_leg_wide_run_in_every_scan() -> None:
    """At 3 m a 0.5° scanner's beams are 2.6 cm apart: a leg of 8 cm needs 3 beams not passing it."""
    n = 720
    inc = 2 * np.pi / n
    idx = np.arange(350, 362)
    wall = np.full(n, 8.0)

    def scan(not_passing: list[int]) -> LaserScan:
        r = wall.copy()
        r[not_passing] = np.inf  # no return: the leg may be there, behind smoke
        return LaserScan(0, -np.pi, inc, r, range_min=0.05, range_max=30.0)

    three, two = scan([354, 355, 356]), scan([354, 356, 357, 359, 360])
    assert room_for_a_leg([three], idx, 3.3, 3.0)
    assert not room_for_a_leg([two], idx, 3.3, 3.0)  # runs of 1 and 2 beams: no leg between passing beams
    assert not room_for_a_leg([three, two], idx, 3.3, 3.0)  # each of the frame's scans must leave room
    assert room_for_a_leg([two], idx, 6.3, 6.0)  # at 6 m a leg of 8 cm is 1.5 beams: one beam leaves room
