"""lasertherm.evaluation.smoke: the smoke table's definitions on hand-made truth rows (no simulation)."""

from __future__ import annotations

import math

import pytest

from lasertherm.evaluation.smoke import SmokeTally, angle_diff_deg, score_smoke, score_smoke_frame

NAN = math.nan


def _row(standing: list[tuple[float, float]], lying: tuple[float, ...] = ()) -> dict[str, object]:
    """A truth row as simulate_smoke writes it: standing persons (range, bearing), lying bearings."""
    near = min(standing, default=(NAN, NAN))
    return {
        "bearings_deg": [b for _, b in standing] + list(lying),
        "nearest_range_m": near[0],
        "nearest_bearing_deg": near[1],
        "standing_ranges_m": [r for r, _ in standing],
        "standing_bearings_deg": [b for _, b in standing],
    }


def test_right_range_seen_no_false() -> None:
    t = score_smoke_frame([(10.5, 3.2)], _row([(3.0, 10.0)]))
    assert (t.frames, t.persons, t.seen, t.range_frames, t.right, t.wrong, t.false) == (1, 1, 1, 1, 1, 0, 0)
    assert t.no_range == 0 and t.empty_frames == 0


def test_range_off_by_more_than_tolerance_is_wrong_not_right() -> None:
    t = score_smoke_frame([(10.0, 3.35)], _row([(3.0, 10.0)]))
    assert (t.seen, t.right, t.wrong) == (1, 0, 1)


def test_no_range_is_seen_but_neither_right_nor_wrong() -> None:
    t = score_smoke_frame([(9.0, None)], _row([(3.0, 10.0)]))
    assert (t.seen, t.right, t.no_range, t.wrong, t.false) == (1, 0, 1, 0, 0)


def test_bearing_beyond_3_deg_not_seen_beyond_5_false() -> None:
    assert score_smoke_frame([(13.5, None)], _row([(3.0, 10.0)])).seen == 0
    assert score_smoke_frame([(13.5, None)], _row([(3.0, 10.0)])).false == 0
    assert score_smoke_frame([(15.5, None)], _row([(3.0, 10.0)])).false == 1


def test_range_for_a_lying_person_is_wrong_and_none_is_fine() -> None:
    row = _row([], lying=[-5.0])
    assert math.isnan(float(row["nearest_range_m"]))  # type: ignore[arg-type]
    ok = score_smoke_frame([(-5.5, None)], row)
    assert (ok.persons, ok.seen, ok.range_frames, ok.wrong, ok.false, ok.empty_frames) == (1, 1, 0, 0, 0, 0)
    assert score_smoke_frame([(-5.5, 2.0)], row).wrong == 1


def test_empty_frame_any_person_is_false() -> None:
    t = score_smoke_frame([(0.0, None)], _row([]))
    assert (t.empty_frames, t.false_empty, t.false) == (1, 1, 1)
    quiet = score_smoke_frame([], _row([]))
    assert (quiet.empty_frames, quiet.false_empty, quiet.false) == (1, 0, 0)


def test_bearings_compared_on_the_circle_and_null_truth() -> None:
    assert angle_diff_deg(179.0, -179.0) == pytest.approx(2.0)
    row = _row([(2.0, 179.0)])
    assert score_smoke_frame([(-179.5, 2.1)], row).right == 1
    row["nearest_range_m"] = None  # a truth file's null (JSON has no NaN)
    row["nearest_bearing_deg"] = None
    assert score_smoke_frame([(-179.5, 2.1)], row).range_frames == 0


def test_sum_and_percentages() -> None:
    total = score_smoke(
        [
            ([(10.0, 3.0)], _row([(3.0, 10.0)])),
            ([(10.0, None)], _row([(3.0, 10.0)])),
            ([(10.0, 5.0)], _row([(3.0, 10.0)])),
            ([], _row([])),
        ]
    )
    assert (total.frames, total.range_frames, total.right, total.no_range, total.wrong) == (4, 3, 1, 1, 1)
    assert total.right_pct == pytest.approx(100 / 3) and total.wrong_pct == pytest.approx(25.0)
    assert total.to_dict()["seen_pct"] == pytest.approx(100.0)
    assert math.isnan(SmokeTally().seen_pct)


def test_body_echo_fraction_on_a_made_scan() -> None:
    """A 0.1° scan with a body at 3 m, 10° (beams 7-13° hit it): all, some or none of its beams return."""
    import numpy as np

    from lasertherm.evaluation.smoke import body_echo_fraction
    from lasertherm.sensors import LaserScan

    angles = np.radians(np.arange(-1800, 1800) * 0.1)
    ranges = np.full(angles.size, 6.0)
    on_body = np.abs(np.degrees(angles) - 10.0) <= 3.0  # 0.31 m wide at 3 m
    ranges[on_body] = 3.05
    scan = LaserScan(0, float(angles[0]), float(np.radians(0.1)), ranges.copy(), range_max=30.0)
    assert body_echo_fraction(scan, 3.0, 10.0) == pytest.approx(1.0)  # the window: ±2.86° (0.15 m at 3 m)
    ranges2 = ranges.copy()
    ranges2[on_body & (np.arange(angles.size) % 2 == 0)] = 0.7  # every other beam a smoke echo
    ranges2[on_body & (np.arange(angles.size) % 4 == 1)] = np.inf  # and some no return
    half = body_echo_fraction(LaserScan(0, scan.angle_min, scan.angle_increment, ranges2), 3.0, 10.0)
    assert 0.1 < half < 0.5
    ranges2[on_body] = 0.7
    assert body_echo_fraction(LaserScan(0, scan.angle_min, scan.angle_increment, ranges2), 3.0, 10.0) == 0.0
    assert math.isnan(body_echo_fraction(scan, NAN, 10.0))


def test_leg_height_body_centre_or_nearest_point() -> None:
    """A body facing the scanner at 1 m with its legs 0.1 m beside its axis (0°): the nearest point is one
    leg's (5.7°). Reported at the body's centre it is seen and not false, and its range is right; the
    other leg reported as a second person (-5.7°, 11.4° from the nearer one) is still a false person."""
    row = _row([(1.0, 5.7)])
    row["standing_centre_bearings_deg"] = [0.0]
    t = score_smoke_frame([(0.5, 1.02)], row)
    assert (t.persons, t.seen, t.right, t.wrong, t.false) == (1, 1, 1, 0, 0)
    assert score_smoke_frame([(5.5, 1.02)], row).right == 1  # the nearer leg's bearing: right as well
    split = score_smoke_frame([(5.7, 1.0), (-5.7, 1.0)], row)
    assert (split.seen, split.right, split.false) == (1, 1, 1)
    assert score_smoke_frame([(0.5, 1.5)], row).wrong == 1  # a range off by 0.5 m is wrong at either bearing
    # without the centres (an older truth file) the nearest point is the person's only bearing: the body
    # reported at its centre, 5.2° from it, is missed, false, and its right range counts as wrong
    del row["standing_centre_bearings_deg"]
    t = score_smoke_frame([(0.5, 1.02)], row)
    assert (t.seen, t.right, t.wrong, t.false) == (0, 0, 1, 1)


def test_a_person_partly_in_view_at_the_images_edge_is_not_false() -> None:
    # a narrow lens (30°): the body's nearest point just outside the image (so not in bearings_deg), part of
    # its torso inside; the person reported there lies inside its bearing extent
    row = {**_row([(2.6, 3.0)]), "body_extents_deg": [[12.5, 20.5], [1.0, 5.0]]}
    t = score_smoke_frame([(3.1, 2.6), (14.2, None)], row)
    assert (t.seen, t.right, t.false, t.wrong) == (1, 1, 0, 0)
    # outside every body's extent and > 5° from every person in view: false
    t = score_smoke_frame([(3.1, 2.6), (-14.2, None)], row)
    assert t.false == 1
    # no person in view at all: a person reported inside an extent is not a false one either
    empty = {**_row([]), "body_extents_deg": [[-19.0, -13.0]]}
    t = score_smoke_frame([(-14.7, None)], empty)
    assert (t.empty_frames, t.false_empty, t.false) == (1, 0, 0)
    assert score_smoke_frame([(-8.0, None)], empty).false_empty == 1
    # without the field (older truth) nothing changes
    assert score_smoke_frame([(-14.7, None)], _row([])).false == 1
