"""The demo's own figures (synthetic numbers, no data): each is a decodable PNG of the expected size."""

from __future__ import annotations

import cv2
import numpy as np

from lasertherm.report.figures import (
    MethodError,
    calibration_error_chart,
    image_png,
    range_timeline_chart,
    stage_timings_chart,
)


def decode(png: bytes) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None
    return img


def test_calibration_error_chart() -> None:
    img = decode(
        calibration_error_chart([MethodError("target", 0.05, 1.2, 0.15, 5.0), MethodError("noir", 0.3, 9.0)])
    )
    assert img.shape[1] > 600
    assert img.shape[0] > 200


def test_range_timeline_with_missed_frames_and_blind_zone() -> None:
    t = np.arange(20) * 0.1
    truth = np.linspace(0.5, 9.5, 20)
    measured = truth + 0.01
    measured[[3, 7]] = np.nan
    truth[15] = np.nan
    img = decode(range_timeline_chart(t, truth, measured, blind_zone_m=0.35))
    assert img.shape[1] > 600


def test_stage_timings_height_grows_with_stages() -> None:
    a = decode(stage_timings_chart(["a", "b"], [1.0, 2.0], ["ok", "missing"]))
    b = decode(stage_timings_chart([str(i) for i in range(9)], [1.0] * 9, ["ok"] * 8 + ["failed"]))
    assert b.shape[0] > a.shape[0]


def test_image_png_round_trip() -> None:
    img = np.zeros((12, 16, 3), np.uint8)
    img[2:5, 3:9] = (10, 200, 30)
    assert np.array_equal(decode(image_png(img)), img)


def test_compact_image_keeps_small_and_shrinks_big() -> None:
    from lasertherm.report.figures import compact_image

    small = image_png(np.zeros((8, 8, 3), np.uint8))
    assert compact_image(small) is small
    noisy = np.random.default_rng(0).integers(0, 256, (600, 800, 3), dtype=np.uint8)
    big = image_png(noisy)
    assert len(big) > 1_000_000
    out = compact_image(big)
    assert out.startswith(b"\xff\xd8\xff")
    assert len(out) < len(big)
    assert decode(out).shape == noisy.shape
