"""lasertherm.sim.smoke.body_extents_deg: every person's bearing extent in the truth rows (simulated data)."""

from __future__ import annotations

import numpy as np

from lasertherm.sim.scene import PersonSpec
from lasertherm.sim.session_fusion import PersonPath
from lasertherm.sim.smoke import LyingPerson, body_extents_deg


def test_extents_of_a_standing_and_a_lying_person() -> None:
    path = PersonPath(((3.0, 10.0), (3.0, 10.0)), spec=PersonSpec(torso_a=0.2))
    lying = LyingPerson(2.0, -5.0)
    (st_lo, st_hi), (ly_lo, ly_hi) = body_extents_deg([path], [lying], 0.0)
    c = path.center_at(0.0)
    centre = np.degrees(np.arctan2(c[1], c[0]))
    half = np.degrees(np.arcsin(0.2 / np.hypot(*c)))
    assert st_lo == np.float64(centre - half) and st_hi == np.float64(centre + half)
    assert st_lo < 10.0 < st_hi
    # the lying body is 1.6 m long across the view at 2 m: about ±22° around -5°
    assert ly_lo < -5.0 - 18.0 and ly_hi > -5.0 + 18.0
