"""lasertherm.fusion.fit against numpy's polyfit/polyval, bit for bit (simulated arrays)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from lasertherm.fusion.fit import fit_parabola, parabola_residuals, polyfit2, polyval2


def test_polyfit2_and_polyval2_equal_numpy_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for n in (4, 5, 7, 20, 61, 300):
        for _ in range(20):
            a = np.sort(rng.uniform(-0.3, 0.3, n))
            x = a - a.mean()
            r = 2.0 + 4.0 * x * x + rng.normal(0, 0.02, n)
            c = polyfit2(x, r)
            assert c.tobytes() == np.polyfit(x, r, 2).tobytes()
            assert polyval2(c, x).tobytes() == np.polyval(c, x).tobytes()
    x = np.linspace(-1.0, 1.0, 9)
    r32 = (1.0 + x).astype(np.float32)  # float32 ranges, as a scan may hold
    assert polyfit2(x, r32).tobytes() == np.polyfit(x, r32, 2).tobytes()


def test_parabola_residuals_agree_with_numpy_on_body_profiles() -> None:
    """The closed form against np.polyfit on range profiles like a body's (bearing spans 0.5-60°, 4-600
    beams, noise 1 mm-5 cm, smoke-like outliers): residuals within 1e-12 m, far below any threshold."""
    rng = np.random.default_rng(9)
    worst = 0.0
    for n in (4, 5, 6, 9, 30, 120, 600):
        for _ in range(40):
            span = np.radians(rng.uniform(0.5, 60.0))
            a = np.sort(rng.uniform(-span / 2, span / 2, n)) + rng.uniform(-3, 3)
            r = (
                rng.uniform(0.4, 30)
                + rng.uniform(0, 5) * (a - a.mean()) ** 2
                + rng.normal(0, 10 ** rng.uniform(-3, -1.3), n)
            )
            r[rng.random(n) < 0.1] -= rng.uniform(0, 1)
            x = a - a.mean()
            want = r - np.polyval(np.polyfit(x, r, 2), x)
            worst = max(worst, float(np.max(np.abs(parabola_residuals(x, r) - want))))
    assert worst < 1e-12


def test_parabola_residuals_singular_falls_back_to_numpy_and_fit_parabola_to_the_mean() -> None:
    x = np.array([0.1, 0.1, 0.1, 0.2, 0.2, 0.2])  # two distinct bearings: no parabola through them
    y = np.array([2.0, 2.1, 1.9, 3.0, 3.1, 2.9])
    with pytest.warns(np.exceptions.RankWarning):  # numpy's fit warns that it is rank-deficient
        want = y - np.polyval(np.polyfit(x, y, 2), x)
    with warnings.catch_warnings():  # the fallback is numpy's fit, but silent: an expected input
        warnings.simplefilter("error")
        got = parabola_residuals(x, y)
    with pytest.warns(np.exceptions.RankWarning):  # polyfit2 itself warns as numpy does
        polyfit2(x, y)
    assert got.tobytes() == want.tobytes()
    assert fit_parabola(x, y) == (float(y.sum()) / 6, 0.0, 0.0)
    c0, c1, c2 = fit_parabola(np.array([-1.0, 0.0, 1.0, 2.0]), np.array([2.0, 1.0, 2.0, 5.0]))
    assert abs(c0 - 1.0) < 1e-12 and abs(c1) < 1e-12 and abs(c2 - 1.0) < 1e-12


def test_a_profile_over_one_bearing_has_the_mean_as_its_parabola() -> None:
    """Echoes of several scans at one bearing (a window's inliers all of one beam): centred, every x is 0;
    numpy's polyfit divides by a zero column scale and its SVD fails on the NaN. The residuals about the
    mean instead (the surface rule's profile RMS of them: their spread)."""
    x = np.zeros(5)
    y = np.array([2.00, 2.02, 1.99, 2.01, 2.03])
    assert polyfit2(x, y, warn=False) == pytest.approx([0.0, 0.0, float(y.mean())])
    assert parabola_residuals(x, y) == pytest.approx(y - y.mean())
