"""Track IDs across frames (simulated data: hand-made detections)."""

from __future__ import annotations

import numpy as np

from lasertherm.fusion.persons import PersonDetection
from lasertherm.fusion.tracking import PersonTracker


def _det(x: float, y: float) -> PersonDetection:
    return PersonDetection(
        range_m=float(np.hypot(x, y)),
        bearing_rad=float(np.arctan2(y, x)),
        temperature_c=33.0,
        width_m=0.4,
        centroid_laser=np.array([x, y]),
        beam_first=0,
        beam_last=10,
        n_beams=11,
        n_core=11,
        raw_min_range_m=float(np.hypot(x, y)),
    )


def test_ids_follow_walking_persons_and_crossing_is_resolved_globally() -> None:
    tr = PersonTracker(gate_m=0.5, max_speed_mps=2.5, max_age_s=1.0)
    dt = 40_000_000  # 25 Hz
    ids_a, ids_b = [], []
    for k in range(50):
        a = _det(2.0 + 0.04 * k, 0.5)  # 1 m/s away
        b = _det(3.0, -0.5 + 0.02 * k)  # 0.5 m/s to the left
        dets = [b, a] if k % 2 else [a, b]  # input order must not matter
        tr.update(k * dt, dets)
        ids_a.append(a.track_id)
        ids_b.append(b.track_id)
    assert set(ids_a) == {1}
    assert set(ids_b) == {2}


def test_new_track_after_jump_and_after_expiry() -> None:
    tr = PersonTracker(gate_m=0.5, max_speed_mps=0.0, max_age_s=0.5)
    d0 = _det(2.0, 0.0)
    tr.update(0, [d0])
    d1 = _det(4.0, 0.0)  # far outside the gate: a different person
    tr.update(10_000_000, [d1])
    assert (d0.track_id, d1.track_id) == (1, 2)
    d2 = _det(4.0, 0.05)
    tr.update(2_000_000_000, [d2])  # both tracks expired (unseen for > 0.5 s)
    assert d2.track_id == 3
    d3 = _det(4.0, 0.05)
    tr.update(1_000_000, [d3])  # time went backwards: a new recording, IDs restart
    assert d3.track_id == 1


def test_a_person_who_walked_on_without_a_range_keeps_the_id() -> None:
    """Ranged at 3 m, then 8 frames (10 Hz) without a range (smoke: bearing only), then ranged again 0.9 m
    farther (walking away at 1.1 m/s): the gate counts the time since the last range, not since the last
    frame (0.5 + 2.5 · 0.1 = 0.75 m would open a new ID); a jump no walk explains still does."""
    tr = PersonTracker(gate_m=0.5, max_speed_mps=2.5, max_age_s=1.0)
    dt = 100_000_000
    first = _det(3.0, 0.0)
    tr.update(0, [first])
    for k in range(1, 9):
        d = _det(3.0, 0.0)
        d.centroid_laser, d.range_m = None, None
        tr.update(k * dt, [d])
        assert d.track_id == first.track_id
    again = _det(3.9, 0.0)
    tr.update(9 * dt, [again])
    assert again.track_id == first.track_id
    far = _det(7.5, 0.0)  # 3.6 m in 0.1 s: another person
    tr.update(10 * dt, [far])
    assert far.track_id != first.track_id
