"""lasertherm.fusion.fit against numpy's polyfit/polyval, bit for bit (simulated arrays)."""

from __future__ import annotations

import numpy as np

from lasertherm.fusion.fit import polyfit2, polyval2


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
