"""The echoes at the end of the beams' travel (fusion/end_of_travel.py): a body seen by a few beams through
dense smoke. Constructed scans (a body's front at 3 m, smoke echoes in front of it) and the pipeline on the
synthetic rig of fusion_scenes.py. Simulated data."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from fusion_scenes import Scene, make_scan, make_thermal, person_truth

import lasertherm.fusion.pipeline as pipeline_module
from lasertherm.fusion.config import SurfaceConfig
from lasertherm.fusion.end_of_travel import end_of_travel
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.fusion.surface import solid_surfaces
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

INC = np.radians(0.25)
N = 1440
ANGLES = -np.pi + INC * np.arange(N)
LO, HI = np.radians(-4.0), np.radians(4.0)  # the person's image extent (0.42 m at 3 m)
SMOKY = SurfaceConfig(check_all=True)  # the pipeline's surface rule in a smoky frame


def _front(a: np.ndarray) -> np.ndarray:
    """Range of a body's front at 3 m (a cylinder of radius 0.2 m) along bearings ``a``, inf beside it."""
    x, rad = 3.2, 0.2
    s = x * np.sin(a)
    with np.errstate(invalid="ignore"):
        return np.where(np.abs(s) < rad, x * np.cos(a) - np.sqrt(rad * rad - s * s), np.inf)


def _scans(
    rng: np.random.Generator, body_beams: list[list[int]], pile_up_m: tuple[float, float] | None = None
) -> list[LaserScan]:
    """Scans 20 ms apart: every beam a smoke echo, exponential with a mean of 0.9 m (none beyond 2.9 m: the
    beam reaches the body but its echo is too weak), or uniform in ``pile_up_m``, except, per scan, the
    beams ``body_beams[k]`` (offsets from the middle beam), which return the body."""
    out = []
    mid = int(np.argmin(np.abs(ANGLES)))
    for k, beams in enumerate(body_beams):
        r = rng.uniform(*pile_up_m, N) if pile_up_m else rng.exponential(0.9, N)
        r[r > 2.9] = np.inf
        idx = mid + np.asarray(beams, dtype=int)
        r[idx] = _front(ANGLES[idx]) + rng.normal(0.0, 0.01, idx.size)
        out.append(LaserScan(20_000_000 * k, -np.pi, INC, r, range_min=0.05, range_max=30.0))
    return out


def test_a_few_body_echoes_among_smoke_are_the_far_shell() -> None:
    rng = np.random.default_rng(1)
    scans = _scans(rng, [[-9, 4], [2, 11], [-3]])
    # no solid surface: five echoes of three scans, none neighbours, among some 3 x 26 smoke echoes
    assert solid_surfaces(scans[0], LO, HI, SMOKY, context=scans[1:]) == []
    surf = end_of_travel(scans[0], LO, HI, SMOKY, scans[1:])
    assert surf is not None
    assert surf.range_m == pytest.approx(3.0, abs=0.04)  # the nearest of them: the body's front
    assert surf.points_range_m.size == 5
    assert surf.support < SMOKY.moderate_support  # weak: it needs the checks over frames


def test_echoes_of_one_scan_are_not_enough() -> None:
    rng = np.random.default_rng(2)
    scans = _scans(rng, [[-9, -3, 4, 11], [], []])
    assert end_of_travel(scans[0], LO, HI, SMOKY, scans[1:]) is None


def test_a_pile_up_in_front_of_the_body_is_not_the_end_of_the_travel() -> None:
    # a dense clump of smoke echoes at 1.5 m over the whole extent, five body echoes behind it
    rng = np.random.default_rng(3)
    scans = _scans(rng, [[-9, 4], [2, 11], [-3]], pile_up_m=(1.45, 1.55))
    surf = end_of_travel(scans[0], LO, HI, SMOKY, scans[1:])
    assert surf is not None and surf.range_m == pytest.approx(3.0, abs=0.04)


def test_smoke_alone_seldom_gives_a_far_shell() -> None:
    # no beam reaches the body (Koschmieder attenuation): the farthest echoes are the smoke's tail
    hits = 0
    for seed in range(100):
        rng = np.random.default_rng(seed)
        scans = [
            LaserScan(20_000_000 * k, -np.pi, INC, rng.exponential(0.9, N), range_max=30.0) for k in range(3)
        ]
        hits += end_of_travel(scans[0], LO, HI, SMOKY, scans[1:]) is not None
    assert hits <= 3


def test_an_image_extent_too_narrow_for_a_body_at_the_shell_gives_none() -> None:
    rng = np.random.default_rng(1)
    scans = _scans(rng, [[-2, 1], [2, -1], [0]])
    lo, hi = np.radians(-1.0), np.radians(1.0)  # 0.1 m at 3 m: a smoke echo near the rig on a far person
    assert end_of_travel(scans[0], lo, hi, SMOKY, scans[1:]) is None
    assert end_of_travel(scans[0], lo, hi, replace(SMOKY, min_body_width_m=0.05), scans[1:]) is not None


def _dense_frames(
    scene: Scene, camera: CameraModel, T_camera_laser: RigidTransform, seed: int, frames: int
) -> list[tuple[LaserScan, list[LaserScan], ThermalFrame]]:
    """The rig's scan of ``scene`` in dense smoke, three scans 20 ms apart per 10 Hz frame: every beam in
    view returns a smoke echo in front of its surface (exponential, mean 0.15 of the way), but two beams on
    the body per scan, at least 1.2° from each other's and the other scans' (never linked: no solid
    surface), which return the body."""
    rng = np.random.default_rng(seed)
    clear = make_scan(scene, rng, sigma=0.01)
    img = make_thermal(scene, camera, T_camera_laser, rng).temperature_c
    view = np.abs(clear.angles) < np.radians(35.0)
    px, py, rad = scene.persons[0]
    body = np.flatnonzero(np.abs(clear.ranges - person_truth(px, py, rad)) < 0.8 * rad)
    step = int(np.ceil(np.radians(1.2) / clear.angle_increment))
    out = []
    for k in range(frames):
        picks = rng.permutation(body[::step][1:-1])[:6]
        scans = []
        for j in range(3):
            d = rng.exponential(0.15, clear.n_beams) * clear.ranges
            r = np.where(view & (d < clear.ranges), d, np.where(view, np.inf, clear.ranges))
            keep = picks[2 * j : 2 * j + 2]
            r[keep] = clear.ranges[keep] + rng.normal(0.0, 0.01, keep.size)
            stamp = 100_000_000 * k + 20_000_000 * (j - 1)
            scans.append(
                LaserScan(stamp, clear.angle_min, clear.angle_increment, r, range_min=0.05, range_max=30.0)
            )
        out.append((scans[1], scans, ThermalFrame(100_000_000 * k, img)))
    return out


@pytest.mark.parametrize(("x", "y", "seed"), [(3.0, 0.3, 1), (2.5, -0.4, 2), (3.5, 0.0, 3)])
def test_a_body_behind_dense_smoke_gets_its_range_from_the_far_shell(
    camera: CameraModel,
    T_camera_laser: RigidTransform,
    monkeypatch: pytest.MonkeyPatch,
    x: float,
    y: float,
    seed: int,
) -> None:
    scene = Scene(wall_x=8.0, persons=[(x, y, 0.2)])
    truth = person_truth(x, y, 0.2)
    frames = _dense_frames(scene, camera, T_camera_laser, seed, 5)
    ranged = {}
    for rule in (True, False):
        if not rule:
            monkeypatch.setattr(pipeline_module, "end_of_travel", lambda *a, **k: None)
        pipe = FusionPipeline(camera, T_camera_laser)
        got = []
        for scan, ctx, frame in frames:
            res = pipe.process(scan, frame, ctx)
            assert res.smoke_detected and len(res.persons) == 1
            r = res.persons[0].range_m
            assert r is None or r == pytest.approx(truth, abs=0.1)  # never a smoke echo
            got.append(r is not None)
        ranged[rule] = got
    assert not any(ranged[False])  # no solid surface in any frame
    # from the second frame on (the first frame's shell confirms the second's; six echoes to which two scans
    # give two each need no confirmation)
    assert all(ranged[True][1:])
