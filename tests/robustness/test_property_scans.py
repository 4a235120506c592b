"""Property tests: laser scans with NaN, ±Inf, zeros, negative and huge ranges, any length and resolution,
fed to LaserScan, the V detection (calibration.laser_features) and the fusion pipeline. Each call either
works or raises the documented LaserthermError, and no output holds NaN/Inf. Simulated data (built here)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from robust_common import PROPERTY, T0, T_camera_laser, all_finite, camera, v_scan

from lasertherm.calibration.target import default_target
from lasertherm.errors import InputError, LaserthermError
from lasertherm.sensors import LaserScan, ThermalFrame

SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, -1e30, 1e30, 1e308, 5e-324, 1e-300]


@st.composite
def scans(draw: st.DrawFn) -> tuple[dict[str, object], bool]:
    """Keyword arguments of a LaserScan (maybe invalid) and whether a V target was put in it."""
    base = draw(st.sampled_from(["v360", "v180", "uniform", "constant", "special_only"]))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    n = draw(st.sampled_from([1, 2, 3, 7, 180, 181, 720, 1081, 3600]))
    if base == "v360":
        s = v_scan(
            distance=draw(st.floats(0.5, 6.0)), yaw_deg=draw(st.floats(-40, 40)), sigma=0.004, seed=seed
        )
        r, inc, amin = s.ranges.copy(), s.angle_increment, s.angle_min
    elif base == "v180":
        s = v_scan(distance=draw(st.floats(0.5, 6.0)), n_beams=180, fov=math.pi, sigma=0.01, seed=seed)
        r, inc, amin = s.ranges.copy(), s.angle_increment, s.angle_min
    else:
        fov = draw(st.sampled_from([1e-6, 0.1, math.pi, 2 * math.pi, 2 * math.pi * 1.5]))
        inc = fov / n * draw(st.sampled_from([1.0, -1.0]))
        amin = draw(st.sampled_from([-math.pi, 0.0, -fov / 2, 100.0]))
        if base == "uniform":
            r = rng.uniform(0.0, 40.0, n)
        elif base == "constant":
            r = np.full(n, draw(st.sampled_from([0.0, 1.0, 5.0, 1e6])))
        else:
            r = rng.choice(SPECIAL, n)
    frac = draw(st.sampled_from([0.0, 0.01, 0.2, 0.9, 1.0]))
    mask = rng.random(r.size) < frac
    r[mask] = rng.choice(SPECIAL, int(mask.sum()))
    inten = draw(st.sampled_from(["none", "ok", "nan", "wrong_length"]))
    intensities = {
        "none": np.zeros(0),
        "ok": rng.uniform(0, 1000, r.size),
        "nan": np.full(r.size, math.nan),
        "wrong_length": np.ones(r.size + 1),
    }[inten]
    rmin, rmax = draw(st.sampled_from([(0.0, math.inf), (0.05, 30.0), (0.1, 8.0), (-1.0, 5.0), (5.0, 1.0)]))
    kwargs: dict[str, object] = {
        "stamp_ns": T0 + draw(st.integers(0, 10**12)),
        "angle_min": amin,
        "angle_increment": draw(st.sampled_from([inc, inc, inc, 0.0, math.nan])),
        "ranges": r,
        "intensities": intensities,
        "range_min": rmin,
        "range_max": rmax,
    }
    return kwargs, base.startswith("v")


def _make(kwargs: dict[str, object]) -> LaserScan | None:
    try:
        return LaserScan(**kwargs)  # type: ignore[arg-type]
    except InputError:
        return None


@PROPERTY
@given(scans())
def test_scan_construction_validates_or_raises_input_error(case: tuple[dict[str, object], bool]) -> None:
    scan = _make(case[0])
    if scan is None:
        return
    valid = scan.valid
    assert valid.shape == (scan.n_beams,)
    assert all_finite(scan.ranges[valid])
    pts = scan.points()
    assert all_finite(pts[valid])
    assert np.all(np.isnan(pts[~valid, 0]))
    assert all_finite(scan.angles)


def _check_observation(obs: object, scan: LaserScan) -> None:
    from lasertherm.calibration.laser_features import VObservation

    assert isinstance(obs, VObservation)
    assert all_finite(obs.apex_laser, obs.points_laser, obs.edge_points_laser, obs.opening_angle, obs.score)
    assert 0.0 < obs.opening_angle < math.pi
    for w in obs.wings:
        assert all_finite(w.line_point, w.direction, w.end_laser, w.end_sigma, w.rms)
        assert w.end_sigma >= 0 and w.rms >= 0
        assert np.all((w.beam_indices >= 0) & (w.beam_indices < scan.n_beams))
        assert np.all(scan.valid[w.beam_indices])
    assert obs.points_laser.shape[1] == 3
    assert obs.wing_labels.shape == (obs.points_laser.shape[0],)


@PROPERTY
@given(scans(), st.booleans())
def test_detect_v_finds_finite_v_or_nothing(case: tuple[dict[str, object], bool], in_fov: bool) -> None:
    from lasertherm.calibration import laser_features as lf

    scan = _make(case[0])
    if scan is None:
        return
    guess = lf.NOMINAL_T_CAMERA_LASER if in_fov else None
    try:
        obs = lf.detect_v(scan, default_target(), camera(), guess)
    except LaserthermError:
        return
    if obs is not None:
        _check_observation(obs, scan)


@PROPERTY
@given(scans(), st.integers(1, 5))
def test_average_scans_of_bad_scans(case: tuple[dict[str, object], bool], k: int) -> None:
    from lasertherm.calibration import laser_features as lf

    scan = _make(case[0])
    if scan is None:
        return
    try:
        avg = lf.average_scans([scan] * k)
    except LaserthermError:
        return
    assert avg.n_beams == scan.n_beams
    ok = avg.valid
    # the mean of identical scans is the scan itself on every beam with a valid, physical range (an
    # absurd 1e308 m may overflow in the median and is then marked invalid: NaN = invalid, REP-117)
    assert not np.any(ok & ~scan.valid)
    physical = scan.valid & (np.abs(scan.ranges) < 1e100)
    assert np.all(ok[physical])
    assert np.allclose(avg.ranges[ok], scan.ranges[ok], rtol=1e-12, atol=0.0)


def test_average_scans_of_nothing_is_a_documented_error() -> None:
    from lasertherm.calibration import laser_features as lf

    with pytest.raises(LaserthermError):
        lf.average_scans([])


def test_v_with_most_beams_destroyed_is_rejected_or_finite() -> None:
    """A clean V is found; with 90 % of its beams NaN/Inf/negative it is either still found with finite
    numbers or not found — never a NaN apex."""
    from lasertherm.calibration import laser_features as lf

    clean = v_scan(distance=2.0, sigma=0.003)
    obs = lf.detect_v(clean, default_target(), camera())
    assert obs is not None
    assert obs.apex_laser[0] == pytest.approx(2.0, abs=0.02)
    rng = np.random.default_rng(7)
    for frac in (0.3, 0.6, 0.9):
        r = clean.ranges.copy()
        m = rng.random(r.size) < frac
        r[m] = rng.choice(SPECIAL, int(m.sum()))
        s = LaserScan(
            clean.stamp_ns, clean.angle_min, clean.angle_increment, r, range_min=0.05, range_max=30.0
        )
        got = lf.detect_v(s, default_target(), camera())
        if got is not None:
            _check_observation(got, s)


@st.composite
def frames(draw: st.DrawFn, width: int = 382, height: int = 288) -> np.ndarray:
    kinds = ["person", "constant", "nan", "saturated", "noise", "mostly_nan", "inf"]
    kind = draw(st.sampled_from(kinds))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    t = np.full((height, width), 21.0, np.float32)
    if kind == "person":
        u = draw(st.integers(0, width - 1))
        t[:, max(u - 15, 0) : u + 15] = 33.0
    elif kind == "constant":
        t[:] = draw(st.sampled_from([-40.0, 0.0, 34.0, 500.0]))
    elif kind == "nan":
        t[:] = np.nan
    elif kind == "saturated":
        t[:] = 6453.5  # the largest Optris mono16 value
    elif kind == "noise":
        t = rng.normal(30.0, 8.0, (height, width)).astype(np.float32)
    elif kind == "mostly_nan":
        t = rng.normal(33.0, 1.0, (height, width)).astype(np.float32)
        t[rng.random(t.shape) < 0.8] = np.nan
    else:  # 32FC1 frames may carry ±Inf and float32 extremes
        t[:, : width // 2] = draw(st.sampled_from([np.inf, -np.inf, 3.4e38, -3.4e38]))
    return t


@PROPERTY
@given(st.lists(scans(), min_size=1, max_size=3), frames())
def test_fusion_never_outputs_nan(cases: list[tuple[dict[str, object], bool]], temps: np.ndarray) -> None:
    from lasertherm.fusion import FusionPipeline

    pipe = FusionPipeline(camera(), T_camera_laser())
    for i, (kwargs, _) in enumerate(cases):
        scan = _make(kwargs)
        if scan is None:
            continue
        try:
            res = pipe.process(scan, ThermalFrame(T0 + i, temps))
        except LaserthermError:
            continue
        text = json.dumps(res.to_json_dict(), allow_nan=False)  # NaN/Inf would raise ValueError here
        assert json.loads(text)["persons"] is not None
        for p in res.persons:  # a person seen only in the image has no range (None, range_source "none")
            assert all_finite(p.bearing_rad, p.temperature_c)
            assert p.range_m is None or all_finite(p.range_m, p.width_m)
        if res.hottest is not None:
            h = res.hottest
            assert all_finite(h.bearing_rad, h.temperature_c) and (h.range_m is None or all_finite(h.range_m))


@pytest.mark.parametrize(("w", "h"), [(381, 288), (288, 382), (1, 1), (640, 480)])
def test_fusion_frame_of_another_size_is_a_documented_error(w: int, h: int) -> None:
    from lasertherm.fusion import FusionPipeline

    pipe = FusionPipeline(camera(), T_camera_laser())
    with pytest.raises(LaserthermError, match="382x288"):
        pipe.process(v_scan(), ThermalFrame(T0, np.full((h, w), 30.0, np.float32)))


def test_fusion_one_beam_full_circle() -> None:
    """Found by test_fusion_never_outputs_nan with more examples: one beam 'covering' 360°."""
    from lasertherm.fusion import FusionPipeline

    pipe = FusionPipeline(camera(), T_camera_laser())
    scan = LaserScan(T0, 0.0, 2 * math.pi, np.array([3.0]))
    try:
        res = pipe.process(scan, ThermalFrame(T0, np.full((288, 382), 30.0, np.float32)))
    except LaserthermError:
        return
    json.dumps(res.to_json_dict(), allow_nan=False)
