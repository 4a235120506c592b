"""Track IDs across frames (simulated data: hand-made detections)."""

from __future__ import annotations

import copy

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


def _update(
    tr: PersonTracker, stamp_ns: int, dets: list[PersonDetection], cands: list[float | None] | None = None
) -> None:
    """``tr.update`` and then, as the pipeline does after a frame (frame_history.remember_frame), each
    track's history: the detection's image bearing (the middle of its extent) and range."""
    if cands is None:
        tr.update(stamp_ns, dets)
    else:
        tr.update(stamp_ns, dets, cands)
    for d in dets:
        t = tr.track_of(d)
        assert t is not None
        ext = d.bearing_extent_rad or (d.bearing_rad, d.bearing_rad)
        t.remember(stamp_ns, 0.5 * (ext[0] + ext[1]), d.range_m)


def _bearing_only(r: float, bearing_deg: float, width_deg: float) -> PersonDetection:
    """A person of the thermal image without a range (smoke): its bearing and image extent (degrees); ``r``
    only makes the (unused) centroid's scale."""
    d = _det(r * np.cos(np.radians(bearing_deg)), r * np.sin(np.radians(bearing_deg)))
    d.centroid_laser, d.range_m = None, None
    half = 0.5 * np.radians(width_deg)
    d.bearing_extent_rad = (d.bearing_rad - half, d.bearing_rad + half)
    return d


def test_tracks_meeting_in_the_image_are_continued_by_their_own_motion() -> None:
    """Two persons cross in the image (smoke: bearings only, both of one width): a near one at 2.1 m moving
    at -30 deg/s, a far one at 3.9 m at +15 deg/s; for three frames only the near one is seen (the far one
    hidden behind it). Afterwards each track goes on with the detection its own motion leads to; by where
    each was last seen the near track took the far person (both 'nearest'), the far track the near one."""
    tr = PersonTracker(gate_m=0.5, max_speed_mps=2.5, max_age_s=1.0)
    dt = 100_000_000  # 10 Hz
    ids_near, ids_far = [], []
    for k in range(12):
        b_near, b_far = 16.0 - 3.0 * k, -7.5 + 1.5 * k
        near = _bearing_only(2.1, b_near, 8.0)
        if 5 <= k <= 7:  # hidden: one region, the near person's
            _update(tr, k * dt, [near])
            assert near.track_id == 1
            continue
        far = _bearing_only(3.9, b_far, 8.0)
        _update(tr, k * dt, [near, far] if k == 0 else [far, near])  # IDs 1, 2 in order of opening
        ids_near.append(near.track_id)
        ids_far.append(far.track_id)
    assert set(ids_near) == {1}
    assert set(ids_far) == {2}


def test_the_image_width_tells_a_near_track_from_a_far_one() -> None:
    """A far person (4 m, 5 deg wide in the image) stands at +19 deg, hidden for 0.3 s by a near one (2 m,
    9 deg) walking at +30 deg/s across it; then two regions: the near one at +20.7 deg, the far one at
    +12.4 deg (it turned back while hidden: no rate predicts that). Nearest by bearing, the near track
    would take the far region; the widths (1 / range) keep each on its own."""
    tr = PersonTracker(gate_m=0.5, max_speed_mps=2.5, max_age_s=1.0)
    dt = 100_000_000
    for k in range(5):
        near = _det(2.0 * np.cos(np.radians(4.0 + 3.0 * k)), 2.0 * np.sin(np.radians(4.0 + 3.0 * k)))
        near.bearing_extent_rad = (near.bearing_rad - np.radians(4.5), near.bearing_rad + np.radians(4.5))
        far = _det(4.0 * np.cos(np.radians(19.0)), 4.0 * np.sin(np.radians(19.0)))
        far.bearing_extent_rad = (far.bearing_rad - np.radians(2.5), far.bearing_rad + np.radians(2.5))
        _update(tr, k * dt, [near, far] if k < 2 else [near])  # from k = 2 the far one hidden
        assert (near.track_id, far.track_id if k < 2 else 2) == (1, 2)
    near, far = _bearing_only(2.0, 20.7, 9.0), _bearing_only(4.0, 12.4, 5.0)
    _update(tr, 5 * dt, [near, far])
    assert (near.track_id, far.track_id) == (1, 2)


def test_a_surface_candidate_picks_the_track_whose_range_it_continues() -> None:
    """One region where two tracks meet (the far one unseen, moved there by its rate): its surface candidate
    (2.13 m, not yet a range: smoke) continues the near track (2.1 m), not the far one (3.9 m), though the
    far track's predicted bearing is that of the region (by bearing alone it takes it); the near track's
    association is ambiguous (the far person, unseen, may be in that region): no range may be held for it."""
    tr = PersonTracker(gate_m=0.5, max_speed_mps=2.5, max_age_s=1.0)
    dt = 100_000_000
    near_pos = [(2.1, 6.0), (2.1, 4.0), (2.1, 2.0)]
    far_pos = [(3.9, -10.0), (3.9, -7.0), (3.9, -4.0)]
    for k, ((rn, bn), (rf, bf)) in enumerate(zip(near_pos, far_pos, strict=True)):
        dets = [_det(r * np.cos(np.radians(b)), r * np.sin(np.radians(b))) for r, b in ((rn, bn), (rf, bf))]
        _update(tr, k * dt, dets)
    by_bearing = copy.deepcopy(tr)
    one = _bearing_only(2.1, -1.0, 9.0)  # the far track is predicted at -1 deg, the near one at 0 deg
    _update(by_bearing, 3 * dt, [one])
    assert one.track_id == 2  # by bearing alone
    one = _bearing_only(2.1, -1.0, 9.0)
    _update(tr, 3 * dt, [one], [2.13])
    assert one.track_id == 1
    assert tr.ambiguous == {1}


def test_gated_pairs_equal_scipy_assignment() -> None:
    """tracking._gated_pairs: the pairs within the gate of linear_sum_assignment of the gated cost, on
    random cost matrices of 1-6 detections and tracks (disjoint gates, where SciPy is not called, and
    shared ones)."""
    from scipy.optimize import linear_sum_assignment

    from lasertherm.fusion.tracking import _gated_pairs

    rng = np.random.default_rng(3)
    shortcut = 0
    for _ in range(3000):
        d, t = int(rng.integers(1, 7)), int(rng.integers(1, 7))
        cost = rng.uniform(0, 2, (d, t))
        within = rng.uniform(0, 1, (d, t)) < rng.choice([0.1, 0.3, 0.6])
        cost_g = np.where(within, cost, 1e6)
        rows, cols = linear_sum_assignment(cost_g)
        want = [(int(i), int(j)) for i, j in zip(rows, cols, strict=True) if cost_g[i, j] < 1e6]
        assert _gated_pairs(cost, within) == want
        shortcut += int(within.sum(axis=0).max() <= 1 and within.sum(axis=1).max() <= 1)
    assert 500 < shortcut < 2500  # both ways were taken
