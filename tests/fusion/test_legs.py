"""A scan plane at leg height (fusion/legs.py): two legs are one person with one range, the nearer leg's.
Simulated data: the synthetic rig of fusion_scenes.py; the scan sees two leg cylinders, the thermal image
the whole body (one wider cylinder), as at leg height; smoke echoes drawn here."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from fusion_scenes import Scene, make_scan, make_thermal, person_truth
from test_coarse_scanners import coarse

from lasertherm.fusion.config import FusionConfig
from lasertherm.fusion.frame_history import range_given
from lasertherm.fusion.legs import PlaneByRange, leg_pair, legs_plane, legs_together, plane_at_legs
from lasertherm.fusion.one_beam_legs import one_beam_legs
from lasertherm.fusion.pipeline import FusionPipeline, _steady_bearing
from lasertherm.fusion.surface import Surface
from lasertherm.fusion.thermal_persons import ThermalBlob
from lasertherm.fusion.tracking import Track
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan

LEG_R = 0.075


def _legs(x: float, stagger: float, every: int, rng: np.random.Generator, stamp_ns: int = 0) -> LaserScan:
    """The scan of two legs 0.2 m apart (centres), the left one ``stagger`` m farther, a wall at 8 m."""
    scene = Scene(wall_x=8.0, persons=[(x, -0.1, LEG_R), (x + stagger, 0.1, LEG_R)])
    return coarse(make_scan(scene, rng, sigma=0.01, stamp_ns=stamp_ns), every)


@pytest.mark.parametrize("every", [1, 5])  # 0.1° and 0.5° scanners
@pytest.mark.parametrize(("x", "stagger"), [(1.5, 0.0), (3.0, 0.2), (3.0, -0.25), (4.0, 0.0)])
def test_two_legs_are_one_person_with_the_nearer_legs_range(
    camera: CameraModel, T_camera_laser: RigidTransform, x: float, stagger: float, every: int
) -> None:
    rng = np.random.default_rng(31)
    body = Scene(wall_x=8.0, persons=[(x + 0.5 * stagger, 0.0, 0.23)])  # the image: torso over both legs
    frame = make_thermal(body, camera, T_camera_laser, rng)
    pipe = FusionPipeline(camera, T_camera_laser)
    near_y = -0.1 if stagger >= 0 else 0.1
    near_x = x if stagger >= 0 else x + stagger
    truth = person_truth(near_x, near_y, LEG_R)
    for k in range(3):
        scan = _legs(x, stagger, every, rng, 40_000_000 * k)
        res = pipe.process(scan, frame, [scan])
        assert len(res.persons) == 1, [p.bearing_deg for p in res.persons]  # no second person from a leg
        p = res.persons[0]
        assert p.range_m == pytest.approx(truth, abs=0.03)
        if stagger != 0.0:  # one leg clearly nearer: the bearing is its nearest point's
            assert p.bearing_deg == pytest.approx(np.degrees(np.arctan2(near_y, near_x)), abs=1.5)


def test_leg_pair_needs_two_narrow_surfaces_side_by_side() -> None:
    rng = np.random.default_rng(32)
    half = np.radians(8.0)
    pair = leg_pair(_legs(3.0, 0.1, 1, rng), -half, half)
    assert pair is not None
    assert pair.range_m == pytest.approx(person_truth(3.0, -0.1, LEG_R), abs=0.02)
    torso = coarse(make_scan(Scene(wall_x=8.0, persons=[(3.0, 0.0, 0.2)]), rng), 1)
    assert leg_pair(torso, -half, half) is None  # one wide surface: no legs
    apart = Scene(wall_x=8.0, persons=[(3.0, -0.3, LEG_R), (3.0, 0.3, LEG_R)])  # 0.45 m between them
    assert leg_pair(coarse(make_scan(apart, rng), 1), -np.radians(12.0), np.radians(12.0)) is None
    staggered = Scene(wall_x=8.0, persons=[(3.0, -0.1, LEG_R), (3.8, 0.1, LEG_R)])  # 0.8 m apart in range
    assert leg_pair(coarse(make_scan(staggered, rng), 1), -half, half) is None


def test_legs_in_light_smoke_one_person_never_a_wrong_range(
    camera: CameraModel, T_camera_laser: RigidTransform
) -> None:
    """0.5° scanner, 25 Hz: the frame's three scans, a third of the beams smoke echoes in front (random
    range) or no return. One person in every frame; a range, when there is one, is the nearer leg's."""
    rng = np.random.default_rng(33)
    body = Scene(wall_x=8.0, persons=[(2.5, 0.0, 0.23)])
    frame = make_thermal(body, camera, T_camera_laser, rng)
    pipe = FusionPipeline(camera, T_camera_laser)
    truth = person_truth(2.5, -0.1, LEG_R)
    ranged = 0
    for k in range(8):
        scans = []
        for j in range(3):
            clear = _legs(2.5, 0.15, 5, rng, 100_000_000 * k + 40_000_000 * j)
            n = clear.n_beams
            smoke = rng.random(n) < 0.33
            r = np.where(
                smoke,
                np.where(rng.random(n) < 0.8, rng.uniform(0.3, 1.0, n) * clear.ranges, np.inf),
                clear.ranges,
            )
            scans.append(
                LaserScan(
                    clear.stamp_ns, clear.angle_min, clear.angle_increment, r, range_min=0.05, range_max=30.0
                )
            )
        res = pipe.process(scans[1], frame, scans)
        assert res.smoke_detected
        assert len(res.persons) == 1
        got = res.persons[0].range_m
        assert got is None or got == pytest.approx(truth, abs=0.05)
        ranged += got is not None
    assert ranged >= 4


def _holey(scan: LaserScan, phase: int, rng: np.random.Generator) -> LaserScan:
    """``scan`` with every other beam on a near surface (< 7 m) a smoke echo in front (random range)."""
    r = scan.ranges.copy()
    i = np.arange(r.size)
    hole = (r < 7.0) & (i % 2 == phase)
    r[hole] *= rng.uniform(0.2, 0.8, int(np.count_nonzero(hole)))
    return LaserScan(scan.stamp_ns, scan.angle_min, scan.angle_increment, r, range_min=0.05, range_max=30.0)


@pytest.mark.parametrize("x", [1.5, 2.0, 2.5])
def test_legs_with_smoke_holes_linked_over_the_gap_and_split(x: float) -> None:
    """0.5° scanner, the frame's three scans 40 ms apart, the legs (side by side, 0.2 m apart) moving 2 cm to
    the side from scan to scan; every other beam on them a smoke echo in front (the same beams in every scan):
    no two neighbouring beams link, so the legs are found only linked over the holes and split at the gap
    (fails without split_legs). A smoke wall with beams passing it in several places is no pair."""
    rng = np.random.default_rng(34)
    half = float(np.arctan2(0.19, x))  # the image extent: the legs' outer edges (0.175 m) and a little
    scans = []
    for j in range(3):
        y = 0.02 * (j - 1)
        scene = Scene(wall_x=8.0, persons=[(x, y - 0.1, LEG_R), (x, y + 0.1, LEG_R)])
        scans.append(_holey(coarse(make_scan(scene, rng, sigma=0.01, stamp_ns=40_000_000 * j), 5), 1, rng))
    main = scans[1]
    pair = leg_pair(main, -half, half, context=[scans[0], scans[2]])
    assert pair is not None
    assert pair.range_m == pytest.approx(person_truth(x, 0.1, LEG_R), abs=0.03)
    assert abs(np.degrees(pair.bearing_rad)) < 2.0  # side by side: the middle of the two legs
    # a wall of smoke 2 m away across the window, beams passing it to the wall behind in three places
    r = main.ranges.copy()
    a = main.angles
    on = np.abs(a) <= half
    r[on] = 2.0 + rng.normal(0.0, 0.01, int(np.count_nonzero(on)))
    passing = np.flatnonzero(on)[[2, 5, 8]]
    r[passing] = 8.0
    sheet = LaserScan(0, main.angle_min, main.angle_increment, r, range_min=0.05, range_max=30.0)
    assert leg_pair(sheet, -half, half) is None


@pytest.mark.parametrize("d", [1.5, 3.0, 6.0])
def test_plane_at_legs_from_the_regions_elevations(d: float) -> None:
    """A 1.6 m body on the floor d metres away: the plane at 0.6 m crosses its legs, at 1.0 m its torso."""

    def region(h: float) -> tuple[float, float]:
        return float(np.arctan2(-h, d)), float(np.arctan2(1.6 - h, d))

    assert plane_at_legs(region(0.6))
    assert not plane_at_legs(region(1.0))
    assert not plane_at_legs((0.05, 0.3))  # a region above the plane


def test_legs_plane_of_a_region_cut_by_the_images_edge() -> None:
    """A region cut at the image's top (bbox from row 0) may be a body whose legs the plane crosses whatever
    its elevations say; cut only at its bottom, the camera's height above the plane (0.16 m) shifts a near
    body's elevations: a 1.3 m body at 1.46 m, its feet below the image (-24.7° from the camera), its top at
    20.8°, the plane 0.6 m above the floor: at its legs there (0.46 of its height), not so at 6 m. A region
    inside the image is shifted the same way (since 2026-12-24, legs.PlaneByRange; before: plane_at_legs of
    the camera's elevations, no range needed, False), but it is no maybe, and no standing body is shorter
    than 1 m (at 1.0 m the region would be 0.84 m tall)."""

    def blob(v0: int, v1: int, el: tuple[float, float]) -> ThermalBlob:
        return ThermalBlob(1, 0.0, (-0.1, 0.1), 31.0, 20.0, 500, (100, v0, 150, v1), el)

    el = (np.radians(-24.66), np.radians(20.75))
    assert not plane_at_legs(el)  # by the camera's elevations alone: the plane above the body's middle
    top = legs_plane(blob(0, 287, el), 288, 0.16)  # cut at the top: it may be at the legs, at any range
    assert callable(top) and top(1.46) and top(6.0)
    inside = legs_plane(blob(10, 200, el), 288, 0.16)  # inside the image: the plane's share by the range
    assert isinstance(inside, PlaneByRange)
    assert inside(1.46) and not inside(6.0) and not inside(1.0)
    assert legs_plane(blob(10, 200, el), 288, 0.0) is False  # the camera in the plane: the region says no
    torso = (np.radians(-25.0), np.radians(10.0))  # the plane at the torso at every range
    assert legs_plane(blob(10, 200, torso), 288, 0.16) is False
    at = legs_plane(blob(10, 287, el), 288, 0.16)  # cut at the bottom: depends on the range
    assert callable(at)
    assert at(1.46)
    assert not at(6.0)
    assert legs_plane(blob(10, 287, (np.radians(-20.0), np.radians(25.0))), 288, 0.16) is True


def _smoky(scan: LaserScan, share: float, rng: np.random.Generator) -> LaserScan:
    """``scan`` with ``share`` of its beams lost to smoke: an echo in front (random range, 70 %) or no
    return."""
    r = scan.ranges.copy()
    lost = np.isfinite(r) & (rng.random(r.size) < share)
    echo = lost & (rng.random(r.size) < 0.7)
    r[lost] = np.inf
    r[echo] = scan.ranges[echo] * rng.uniform(0.2, 0.9, int(np.count_nonzero(echo)))
    return LaserScan(scan.stamp_ns, scan.angle_min, scan.angle_increment, r, range_min=0.05, range_max=30.0)


def _far_legs(x: float, y: float, k: int, j: int, rng: np.random.Generator) -> LaserScan:
    """Frame ``k``'s scan ``j`` (40 ms apart) of a 0.5° scanner: legs 0.26 m apart (centres; 11 cm between
    them, more than the link gap at 4-5 m) at ``x``, moving 1 cm to the side per scan, 45 % of their beams
    lost to smoke."""
    yy = y + 0.01 * (j - 1)
    scene = Scene(wall_x=8.0, persons=[(x, yy - 0.13, LEG_R), (x, yy + 0.13, LEG_R)])
    clear = coarse(make_scan(scene, rng, sigma=0.01, stamp_ns=100_000_000 * k + 40_000_000 * j), 5)
    return _smoky(clear, 0.45, rng)


def _far_legs_ranged(
    camera: CameraModel,
    T_camera_laser: RigidTransform,
    x: float,
    seed: int,
    person_z: tuple[float, float] = (-0.6, 1.0),
    *,
    scan_of: Callable[[int, int, np.random.Generator], LaserScan] | None = None,
    frames: int = 8,
    tol_m: float = 0.05,
) -> int:
    """Frames of ``frames`` (each with 3 scans ``scan_of(k, j, rng)``, default :func:`_far_legs`) in which
    the one person, the image region ``person_z`` (m, about the scan plane) tall, gets a range; each range
    the legs' (within ``tol_m``); each frame flagged smoky."""
    rng = np.random.default_rng(seed)
    body = Scene(wall_x=8.0, persons=[(x, 0.0, 0.25)])
    frame = make_thermal(body, camera, T_camera_laser, rng, person_z=person_z)
    pipe = FusionPipeline(camera, T_camera_laser)
    truth = person_truth(x, 0.13, LEG_R)
    make = scan_of or (lambda k, j, g: _far_legs(x, 0.0, k, j, g))
    ranged = 0
    for k in range(frames):
        scans = [make(k, j, rng) for j in range(3)]
        res = pipe.process(scans[1], frame, scans)
        assert res.smoke_detected
        assert len(res.persons) == 1
        got = res.persons[0].range_m
        assert got is None or got == pytest.approx(truth, abs=tol_m)
        ranged += got is not None
    return ranged


@pytest.mark.parametrize("x", [4.0, 4.5, 5.0])
def test_far_legs_in_smoke_judged_together(
    camera: CameraModel, T_camera_laser: RigidTransform, x: float
) -> None:
    """At 4-5 m a 0.5° scanner sees each leg with 2-4 beams and the legs' gap as 2-3 beams: the legs do not
    link to each other, and in smoke neither leg alone is a surface (too few beams for the person's extent);
    judged together (legs.legs_together) the two legs are the body's surface. The thermal image sees the
    whole body from 0.6 m below the plane to 1.0 m above it (the plane at leg height). Over 8 frames the
    person gets the legs' range in most of them (none before legs_together) and never another one."""
    assert _far_legs_ranged(camera, T_camera_laser, x, 35) >= 5


def test_a_smoke_clump_beside_a_leg_gives_no_range_of_its_own() -> None:
    """One leg at 3 m and, 0.12 m beside it, a clump of smoke echoes 0.4 m nearer over three beams in all
    three scans (a pile-up): side by side and within a stride, but 7 cm wide at its range, no whole leg. The
    range of two legs is the nearer leg's, so the clump must not be one: no pair at the clump's range."""
    rng = np.random.default_rng(36)
    scans = []
    for j in range(3):
        scene = Scene(wall_x=8.0, persons=[(3.0, -0.1, LEG_R)])
        s = coarse(make_scan(scene, rng, sigma=0.01, stamp_ns=40_000_000 * j), 5)
        r = s.ranges.copy()
        clump = np.flatnonzero((s.angles > np.arctan2(0.05, 2.6)) & (s.angles < np.arctan2(0.13, 2.6)))
        r[clump] = 2.6 + rng.normal(0.0, 0.01, clump.size)
        scans.append(LaserScan(s.stamp_ns, s.angle_min, s.angle_increment, r, range_min=0.05, range_max=30.0))
    half = np.radians(6.0)
    pair = legs_together(scans[1], -half, half, context=[scans[0], scans[2]])
    assert pair is None or pair.range_m > 2.85


@pytest.mark.parametrize("x", [4.0, 5.0])
def test_far_legs_in_denser_smoke_over_frames(
    camera: CameraModel, T_camera_laser: RigidTransform, x: float
) -> None:
    """As above with 65 % of the beams lost to smoke: often one frame's three scans hold too few of the
    legs' echoes even judged together; the legs over the scans of the track's last frames (frame_history,
    the person standing) do. 12 frames 0.1 s apart: ranged in at least 10 (7 and 8 of 12 with the legs
    judged in the frame's own scans only), never another range."""
    legs = Scene(wall_x=8.0, persons=[(x, -0.13, LEG_R), (x, 0.13, LEG_R)])

    def scan_of(k: int, j: int, rng: np.random.Generator) -> LaserScan:
        clear = coarse(make_scan(legs, rng, sigma=0.01, stamp_ns=100_000_000 * k + 40_000_000 * j), 5)
        return _smoky(clear, 0.65, rng)

    assert _far_legs_ranged(camera, T_camera_laser, x, 37, scan_of=scan_of, frames=12) >= 10


@pytest.mark.parametrize("x", [1.1, 1.3])
def test_near_legs_whose_region_the_image_cuts(
    camera: CameraModel, T_camera_laser: RigidTransform, x: float
) -> None:
    """A body 1.1-1.3 m away at leg height (from 0.6 m below the plane to 1.0 m above it) fills the image from
    its top to its bottom edge: its region's elevations are the image's, and by them the plane lies above
    the body's middle (plane_at_legs: no), so the legs linked over their gap were never split and the
    person, in light smoke, got no range (legs.legs_plane: a region cut at the image's top may have its legs
    in the plane). 0.5° scanner, the frame's three scans, a third of the beams lost to smoke: a range in
    most of the 8 frames (none before), the nearer leg's, never another one."""
    rng = np.random.default_rng(38)
    body = Scene(wall_x=8.0, persons=[(x + 0.05, 0.0, 0.2)])
    frame = make_thermal(body, camera, T_camera_laser, rng, person_z=(-0.6, 1.0))
    pipe = FusionPipeline(camera, T_camera_laser)
    truth = person_truth(x, -0.1, LEG_R)
    ranged = 0
    for k in range(8):
        scans = [_smoky(_legs(x, 0.1, 5, rng, 100_000_000 * k + 40_000_000 * j), 0.33, rng) for j in range(3)]
        res = pipe.process(scans[1], frame, scans)
        got = [p.range_m for p in res.persons if p.range_m is not None]
        assert len(got) <= 1  # (a part of the region beside the legs may be reported, without a range)
        assert all(r == pytest.approx(truth, abs=0.05) for r in got)
        ranged += len(got)
    assert ranged >= 5


def test_legs_over_frames_swinging_between_scans_are_not_passed() -> None:
    """:func:`.frame_history.range_given` on a pair of legs at 5 m (0.5° scanner, 3 beams each, a gap of 3
    beams to the wall at 8 m) found over the frame's three scans and three older ones, in which the legs
    stood two beams to the left (a stride: legs swing more than the body's image bearing, by which older
    scans are moved). The frame's beams where the legs were then, and the older beams where they are now,
    see the wall beside the legs: that says nothing about a leg, which is opaque as each scan sees it — the
    range (before: none, 24 beams counted as passing the legs against 36 echoes). A beam inside a leg as
    one scan sees it that reaches the wall still counts: with one in each scan, none."""
    n = 720
    inc = np.radians(0.5)
    legs_now = np.r_[356:359, 362:365]
    legs_then = legs_now - 2
    rng = np.random.default_rng(5)

    def scan(k: int, on: np.ndarray, through: bool = False) -> tuple[LaserScan, np.ndarray]:
        r = np.full(n, 8.0)
        r_on = np.round(5.0 + rng.normal(0.0, 0.005, on.size), 4)
        r[on] = r_on
        if through:
            r[on[1]] = 8.0  # a beam inside the left leg passes it
            r_on = np.delete(r_on, 1)
        return LaserScan(40_000_000 * k, -np.pi, inc, r, range_min=0.05, range_max=30.0), r_on

    def surface(through: bool) -> tuple[Surface, list[LaserScan]]:
        made = [scan(k, legs_now if k >= -1 else legs_then, through) for k in (0, -1, 1, -3, -4, -5)]
        scans = [s for s, _ in made]
        pts = np.concatenate([p for _, p in made])
        idx = [np.delete(legs_now, 1) if through else legs_now] * 3
        idx += [np.delete(legs_then, 1) if through else legs_then] * 3
        a = np.concatenate([-np.pi + inc * i.astype(np.float64) for i in idx])
        o = np.argsort(a, kind="stable")
        index = np.unique(np.concatenate(idx)).astype(np.intp)
        main = np.delete(legs_now, 1) if through else legs_now
        return Surface(5.0, -np.pi + inc * 357, index, 0.3, 0.005, 0.3, a[o], pts[o], main, 6), scans

    extent = (-np.pi + inc * 352, -np.pi + inc * 367)
    cfg = FusionConfig()
    track = Track(1, np.array([5.0, 0.0]), 0)
    surf, scans = surface(through=False)
    got = range_given(surf, scans, extent, track, scans[0].stamp_ns, cfg, n_now=3, legs=True)
    assert got == pytest.approx(5.0, abs=0.03)
    surf, scans = surface(through=True)
    assert range_given(surf, scans, extent, track, scans[0].stamp_ns, cfg, n_now=3, legs=True) is None


def _legs_surface(left_deg: float, right_deg: float, r_m: float, nearest_deg: float) -> Surface:
    """A surface of two legs (radius 6 cm) at one range ``r_m``, centred at ``left_deg`` / ``right_deg``,
    linked over their gap by two echoes 3–7 cm behind them, as the surface rule links them in smoke; its
    bearing the fitted vertex at ``nearest_deg`` (on one leg: which is nearer is a matter of noise)."""
    a_parts, r_parts = [], []
    for c in (left_deg, right_deg):
        a = np.radians(np.arange(c - 2.5, c + 2.6, 0.5))
        off = r_m * np.sin(a - np.radians(c))
        a_parts.append(a)
        r_parts.append(r_m + 0.06 - np.sqrt(np.maximum(0.06**2 - off**2, 0.0)))
    gap = np.radians(np.array([0.5 * (left_deg + right_deg) - 1.0, 0.5 * (left_deg + right_deg) + 1.0]))
    a_all = np.concatenate([a_parts[0], gap, a_parts[1]])
    r_all = np.concatenate([r_parts[0], [r_m + 0.03, r_m + 0.07], r_parts[1]])
    idx = np.arange(a_all.size)
    return Surface(r_m, float(np.radians(nearest_deg)), idx, 0.58, 0.01, 0.37, a_all, r_all, idx)


def test_legs_linked_over_their_gap_at_one_range_take_the_middle_as_bearing() -> None:
    # leg height, 1.5 m: both legs at 1.48 m, 6° apart, linked by smoke echoes in the gap (family member
    # "scan at leg height", medium smoke, `walk` seed 0 at 15.9 s): the fitted vertex lay on the left leg,
    # 4.4° from the body's centre, the right leg was the truth's nearest point — reported off both (not seen)
    surf = _legs_surface(-12.0, -2.0, 1.48, nearest_deg=-12.0)
    b = np.degrees(_steady_bearing(surf, 0.5))
    assert abs(b - (-7.0)) < 1.0, b


def test_a_front_off_the_middle_keeps_its_bearing() -> None:
    # one front, turned: the ranges rise from its nearest point at one end to the other (no second front)
    a = np.radians(np.arange(-10.0, 0.01, 0.5))
    r = 2.0 + 0.002 * (np.degrees(a) + 10.0) ** 2  # 5 cm behind at its middle, 20 cm at its far end
    idx = np.arange(a.size)
    surf = Surface(2.0, float(np.radians(-10.0)), idx, 0.9, 0.01, 0.35, a, r, idx)
    assert np.degrees(_steady_bearing(surf, 0.5)) == pytest.approx(-10.0)


@pytest.mark.parametrize("x", [4.0, 4.5])
def test_far_legs_of_a_short_region_the_camera_sees_from_above_the_plane(
    camera: CameraModel, T_camera_laser: RigidTransform, x: float
) -> None:
    """The far legs in smoke of test_far_legs_in_smoke_judged_together, but the image region 1.45 m tall (its
    top the shoulders': 0.6 m below the plane to 0.85 m above it). The camera is 0.16 m above the plane, so
    by the camera's elevations the region's middle is at the camera's height, 0.76 m above the feet, above
    the body's middle: plane_at_legs said no, the legs were never judged together and the person got a
    range in 3 and 6 of 8 frames (the family's leg-height member: a body standing at 4.27 m, 0.50 of its
    height by the camera, 0.39 by the plane). legs.PlaneByRange puts the plane there (0.6 / 1.45 of the
    body): a range in every frame."""
    assert _far_legs_ranged(camera, T_camera_laser, x, 39, (-0.6, 0.85)) >= 7


def _far_mixed_legs(x: float, k: int, j: int, rng: np.random.Generator, share: float) -> LaserScan:
    """Frame ``k``'s scan ``j`` (40 ms apart) of a 0.5° scanner: legs 0.26 m apart (centres) at ``x``; the
    left leg's edge beams (where the beams fall on it) a mix of the leg and the wall behind it (a beam's
    footprint is as wide as the spacing: a range between the two, by the share of the footprint on the
    wall, 25-100 %, drawn per scan as the body sways: no echo of the leg); ``share`` of the beams lost to
    smoke, and 70 % of the wall's."""
    scene = Scene(wall_x=8.0, persons=[(x, -0.13, LEG_R), (x, 0.13, LEG_R)])
    clear = coarse(make_scan(scene, rng, sigma=0.01, stamp_ns=100_000_000 * k + 40_000_000 * j), 5)
    r = clear.ranges.copy()
    leg = np.isfinite(r) & (r < 0.5 * (x + 8.0)) & (clear.angles > 0.0)  # the left leg's edges: clean
    edge = leg & ~(np.roll(leg, 1) & np.roll(leg, -1))
    f = rng.uniform(0.25, 1.0, int(np.count_nonzero(edge)))
    r[edge] = r[edge] + f * (8.0 / np.cos(clear.angles[edge]) - r[edge])
    # the wall's echoes fade first (a beam through smoke is attenuated both ways over 8 m, not 6)
    r[(r > 7.0) & (rng.random(r.size) < 0.7)] = np.inf
    mixed = LaserScan(
        clear.stamp_ns, clear.angle_min, clear.angle_increment, r, range_min=0.05, range_max=30.0
    )
    return _smoky(mixed, share, rng)


@pytest.mark.parametrize("x", [5.0, 5.5])
def test_far_legs_of_one_beam_each_judged_together(
    camera: CameraModel, T_camera_laser: RigidTransform, x: float
) -> None:
    """At 5-5.5 m a 0.5° scanner's beams are 4.4-4.8 cm apart: a leg of 15 cm covers three. The left leg's
    edge beams mix it with the wall, so each scan sees it as one beam, and through smoke (a third of the
    beams lost) it seldom is a run of two beams: the legs were judged together only in some frames.
    legs.legs_together pairs one-beam legs too (fusion/one_beam_legs.py: a beam at which two of the frame's
    scans agree, without a neighbour at its range, a beam beside it seeing beyond it): the person (the image
    from 0.6 m below the plane to 1.0 m above it) gets the legs' range in at least 11 of 12 frames (10 and
    5 of them before), never another one. (At 6 m the same scene gives 5.80 m for legs at 5.93 m in 4 of
    12 frames, with or without one-beam legs: not this rule's.)"""
    ranged = _far_legs_ranged(
        camera,
        T_camera_laser,
        x,
        40,
        scan_of=lambda k, j, rng: _far_mixed_legs(x, k, j, rng, 0.33),
        frames=12,
        tol_m=0.06,
    )
    assert ranged >= 11


def test_one_beam_legs_are_no_runs_and_need_two_scans() -> None:
    """:func:`.one_beam_legs.one_beam_legs` on three scans of a 0.5° scanner at 6 m (beams 5.2 cm apart): a
    beam echoing at 6.0 m in two scans, its neighbours farther (a leg's mixed edges, another range in each
    scan), is one; a beam seen at 6.0 m by one scan only is none, nor is a beam of a wall that goes on over
    its neighbours, nor a beam at 3 m (beams 2.6 cm apart there: a leg is more than one), nor the same leg
    with nothing seen beyond it beside it."""
    n = 720
    inc = 2 * np.pi / n
    base = np.full(n, np.inf)
    base[300:304] = 8.0  # a wall over four beams
    scans = []
    for j in range(3):
        r = base.copy()
        r[350] = 6.0 + 0.01 * j if j < 2 else np.inf  # two scans: one-beam leg
        r[349], r[351] = 6.6 + 0.5 * j, 7.7 - 0.4 * j  # its mixed edges (the footprint's share moves)
        r[360] = 6.0 if j == 0 else np.inf  # one scan only
        r[380] = 3.0 + 0.01 * j  # too near for a one-beam leg
        scans.append(LaserScan(40_000_000 * (j - 1), -np.pi, inc, r, range_min=0.05, range_max=30.0))
    win = np.arange(295, 390)
    own, sc = [scans[1], scans[0], scans[2]], FusionConfig().surface
    got = one_beam_legs(scans[1], win, own, sc, 0.04, 0.15)
    assert [int(s.index[0]) for s in got] == [350]
    assert got[0].range_m == pytest.approx(6.005) and got[0].points_range_m.size == 2
    lost = []
    for s in own:  # its neighbours lost to smoke: nothing beyond it beside it, as a wall's faded beam
        r = s.ranges.copy()
        r[[348, 349, 351, 352]] = np.inf
        lost.append(LaserScan(s.stamp_ns, s.angle_min, s.angle_increment, r, range_min=0.05, range_max=30.0))
    assert one_beam_legs(lost[0], win, lost, sc, 0.04, 0.15) == []
