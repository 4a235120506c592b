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
