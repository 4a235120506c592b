"""Still-pose detection and per-pose averaging (simulated sequence from tests/calibration/synth_v.py:
the target held still, carried, held still again)."""

from __future__ import annotations

import numpy as np
from synth_v import make_scan, make_thermal, pose_laser_target, small_camera, true_extrinsic

from lasertherm.calibration.still_poses import find_still_poses, frame_motion, scan_motion
from lasertherm.calibration.target import default_target
from lasertherm.geometry.transforms import RigidTransform


def _sequence() -> tuple[list, list, list[tuple[float, float]]]:  # type: ignore[type-arg]
    target = default_target()
    cam = small_camera()
    A = pose_laser_target(10.0, 5.0, 0.0, 2.0, -0.2, 0.4)
    B = pose_laser_target(-15.0, -8.0, 4.0, 2.4, 0.3, 0.5)
    rng = np.random.default_rng(0)

    def pose_at(t: float) -> RigidTransform:
        if t < 0.8:
            return A
        if t > 1.4:
            return B
        s = (t - 0.8) / 0.6
        return RigidTransform(A.R if s < 0.5 else B.R, (1 - s) * A.t + s * B.t)

    scans = [
        make_scan(target, pose_at(t), sigma=0.008, rng=rng, stamp_ns=int(t * 1e9), n_beams=1800)
        for t in np.arange(0.0, 2.2, 0.02)
    ]
    T_camera_laser = true_extrinsic()
    frames = [
        make_thermal(
            target, T_camera_laser @ pose_at(t), cam, netd=0.08, rng=rng, ss=1, stamp_ns=int(t * 1e9)
        )
        for t in np.arange(0.0, 2.2, 0.1)
    ]
    return scans, frames, [(0.0, 0.8), (1.4, 2.2)]


def test_two_still_poses_found_and_averaged() -> None:
    scans, frames, windows = _sequence()
    poses = find_still_poses(scans, frames, small_camera())
    assert len(poses) == 2
    for p, (t0, t1) in zip(poses, windows, strict=True):
        assert t0 - 0.05 <= p.start_ns * 1e-9 and p.end_ns * 1e-9 <= t1 + 0.05
        assert p.n_scans >= 20 and p.n_frames >= 4
        assert p.image_c.shape == (small_camera().height, small_camera().width)
    # averaging reduces the range noise on the target
    frac, sigma = scan_motion(scans, small_camera())
    assert 0.004 < sigma < 0.016
    assert np.nanmax(frac) > 0.05  # the carried target is seen moving
    ffrac, netd = frame_motion(frames)
    assert 0.04 < netd < 0.16 and np.nanmax(ffrac) > 0.002


def test_nothing_still_or_nothing_at_all() -> None:
    scans, frames, _ = _sequence()
    moving = [s for s in scans if 0.8 < s.stamp_ns * 1e-9 < 1.4]
    mframes = [f for f in frames if 0.8 < f.stamp_ns * 1e-9 < 1.4]
    assert find_still_poses(moving, mframes, small_camera()) == []
    assert find_still_poses([], frames) == []


def test_dead_pixels_do_not_count_as_motion() -> None:
    """1 % of the pixels NaN in every frame (dead pixels): the same still poses are found."""
    from lasertherm.sensors import ThermalFrame

    scans, frames, windows = _sequence()
    rng = np.random.default_rng(5)
    dead = rng.random(frames[0].temperature_c.shape) < 0.01
    holed = [
        ThermalFrame(f.stamp_ns, np.where(dead, np.nan, f.temperature_c).astype(np.float32)) for f in frames
    ]
    ffrac, _ = frame_motion(holed)
    ref, _ = frame_motion(frames)
    still = np.isfinite(ref) & (ref == 0)
    assert np.all(ffrac[still] == 0)
    poses = find_still_poses(scans, holed, small_camera())
    assert len(poses) == len(windows)
