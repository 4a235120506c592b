"""Grid detection on thermal-like frames.

Data: SIMULATED — a minimal renderer in this module (a heated circle grid on a board, seen through a
distorted pinhole camera by ray–plane intersection per sub-pixel, area-averaged, Gaussian-blurred, with
noise), independent of lasertherm's camera code (rays from ``cv2.undistortPoints``). Truth = the circle
centres projected with ``cv2.projectPoints``.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from lasertherm.calibration.patterns import (
    DetectorConfig,
    PatternSpec,
    board_sharpness,
    check_grid,
    detect_grid,
    normalize_frame,
    refine_blob_centres,
)
from lasertherm.errors import InputError

K = np.array([[420.0, 0.0, 190.0], [0.0, 420.0, 145.0], [0.0, 0.0, 1.0]])
D = np.array([-0.25, 0.1, 0.001, -0.001, 0.0])
SIZE = (382, 288)
CIRCLES = PatternSpec("circles", 6, 9, 0.0375)
SS = 3
_RAYS: dict[tuple[int, int], np.ndarray] = {}


def _rays(size: tuple[int, int]) -> np.ndarray:
    if size not in _RAYS:
        w, h = size
        us = (np.arange(w * SS) + 0.5) / SS - 0.5
        vs = (np.arange(h * SS) + 0.5) / SS - 0.5
        U, V = np.meshgrid(us, vs)
        pts = np.stack([U.ravel(), V.ravel()], 1).reshape(-1, 1, 2)
        xy = cv2.undistortPoints(pts, K, D).reshape(-1, 2)
        _RAYS[size] = np.concatenate([xy, np.ones((xy.shape[0], 1))], 1)
    return _RAYS[size]


def render(
    rvec: np.ndarray,
    tvec: np.ndarray,
    pattern: PatternSpec = CIRCLES,
    *,
    hot: bool = True,
    radius: float = 0.011,
    blur: float = 1.0,
    noise: float = 0.1,
    seed: int = 0,
) -> np.ndarray:
    """°C frame (H, W) float32 of the board at pose (rvec, tvec) = T_camera_board."""
    w, h = SIZE
    d = _rays(SIZE)
    R, _ = cv2.Rodrigues(np.asarray(rvec, float))
    t = np.asarray(tvec, float).ravel()
    n = R[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (n @ t) / (d @ n)
    B = (d * lam[:, None] - t) @ R
    bx, by = B[:, 0], B[:, 1]
    obj = pattern.object_points()[:, :2]
    s = pattern.spacing
    lo, hi = obj.min(0) - s, obj.max(0) + s
    on = (lam > 0) & (bx > lo[0]) & (bx < hi[0]) & (by > lo[1]) & (by < hi[1])
    # nearest circle centre via a grid lookup
    i = np.clip(np.rint(by / s), 0, pattern.rows - 1)
    if pattern.kind == "acircles":
        x0 = (i % 2) * s
        j = np.clip(np.rint((bx - x0) / (2 * s)), 0, pattern.cols - 1)
        dd = np.hypot(bx - (2 * j * s + x0), by - i * s)
    else:
        j = np.clip(np.rint(bx / s), 0, pattern.cols - 1)
        dd = np.hypot(bx - j * s, by - i * s)
    T = np.full(bx.shape, 20.0)
    T[on] = 27.0
    T[on & (dd < radius)] = 45.0 if hot else 12.0
    img = cv2.resize(T.reshape(h * SS, w * SS).astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    rng = np.random.default_rng(seed)
    return (img + rng.normal(0, noise, img.shape)).astype(np.float32)


def truth_uv(rvec: np.ndarray, tvec: np.ndarray, pattern: PatternSpec = CIRCLES) -> np.ndarray:
    uv, _ = cv2.projectPoints(pattern.object_points(), rvec, tvec, K, D)
    return uv.reshape(-1, 2)


def match_error(uv: np.ndarray, truth: np.ndarray) -> float:
    """RMS distance of detected to true centres, matching each to the nearest (the symmetric grid's order
    is ambiguous by a 180° turn)."""
    d = np.linalg.norm(uv[:, None] - truth[None], axis=2)
    assert len(set(d.argmin(1).tolist())) == uv.shape[0]  # one-to-one
    return float(np.sqrt(np.mean(d.min(1) ** 2)))


POSES = [
    (np.array([0.25, -0.3, 0.05]), np.array([-0.15, -0.1, 0.75])),
    (np.array([-0.35, 0.2, -0.15]), np.array([-0.12, -0.08, 0.65])),
    (np.array([0.1, 0.45, 0.3]), np.array([-0.2, -0.12, 0.8])),
]


def test_normalize_frame_dtypes_and_nan() -> None:
    raw = np.arange(100 * 80, dtype=np.uint16).reshape(80, 100) * 3
    out = normalize_frame(raw)
    assert out.dtype == np.uint8 and out.shape == (80, 100)
    assert out.min() == 0 and out.max() == 255
    temp = raw.astype(np.float32) / 10 - 100
    temp[5, 5] = np.nan
    np.testing.assert_array_equal(normalize_frame(temp)[6:], out[6:])
    assert normalize_frame(temp)[5, 5] == 0
    assert not normalize_frame(np.full((4, 4), 7.0)).any()
    colour = np.dstack([raw.astype(np.uint8)] * 3)
    assert normalize_frame(colour).shape == (80, 100)


def test_pattern_spec_points_and_validation() -> None:
    a = PatternSpec("acircles", 11, 4, 0.02)
    pts = a.object_points()
    assert pts.shape == (44, 3)
    np.testing.assert_allclose(pts[4], [0.02, 0.02, 0.0])  # row 1 starts half a step in
    np.testing.assert_allclose(pts[1], [0.04, 0.0, 0.0])
    assert CIRCLES.pattern_size == (9, 6)
    with pytest.raises(InputError):
        PatternSpec("dots", 6, 9, 0.03)  # type: ignore[arg-type]
    with pytest.raises(InputError):
        PatternSpec("circles", 6, 9, 37.5)  # millimetres by mistake


@pytest.mark.parametrize("hot", [True, False])
def test_circle_grid_found_with_subpixel_accuracy(hot: bool) -> None:
    """Hot circles on a cooler board and cold on warmer; as 16-bit Optris counts and as °C."""
    for k, (rvec, tvec) in enumerate(POSES):
        temp = render(rvec, tvec, hot=hot, seed=k)
        frames = [temp, np.rint((temp + 100.0) * 10).astype(np.uint16)]
        for frame in frames:
            det = detect_grid(frame, CIRCLES)
            assert det is not None, f"pose {k} not found (hot={hot}, {frame.dtype})"
            assert det.polarity == ("hot" if hot else "cold")
            assert match_error(det.uv, truth_uv(rvec, tvec)) < 0.08
            assert det.homography_error < 2.0


def test_eight_bit_cold_circles_and_refinement_option() -> None:
    rvec, tvec = POSES[1]
    img8 = normalize_frame(render(rvec, tvec, hot=False, seed=3))
    det = detect_grid(img8, CIRCLES, DetectorConfig(polarity="cold"))
    assert det is not None
    assert detect_grid(img8, CIRCLES, DetectorConfig(polarity="hot")) is None
    ref = detect_grid(img8, CIRCLES, DetectorConfig(polarity="cold", refine=True))
    assert ref is not None
    assert match_error(ref.uv, truth_uv(rvec, tvec)) < 0.1


def test_refine_moves_a_displaced_centre_back() -> None:
    rvec, tvec = POSES[0]
    temp = render(rvec, tvec, noise=0.0, blur=1.0)
    truth = truth_uv(rvec, tvec)
    start = truth + np.array([0.6, -0.5])
    out = refine_blob_centres(temp, start, "hot", 3.5)
    assert np.median(np.linalg.norm(out - truth, axis=1)) < 0.15


def test_asymmetric_grid_found() -> None:
    pat = PatternSpec("acircles", 7, 4, 0.03)
    rvec, tvec = np.array([0.2, 0.3, 0.1]), np.array([-0.08, -0.1, 0.6])
    det = detect_grid(render(rvec, tvec, pat, radius=0.009), pat)
    assert det is not None
    # the asymmetric grid is unambiguous: compare point by point, in order
    assert np.sqrt(np.mean(np.sum((det.uv - truth_uv(rvec, tvec, pat)) ** 2, axis=1))) < 0.1


def test_partial_board_is_not_accepted() -> None:
    """Boards shifted so that the outer column leaves the image, or sits on the edge."""
    for dx in (0.28, 0.31, 0.35):
        rvec, tvec = np.zeros(3), np.array([-0.15 + dx, -0.09, 0.75])
        truth = truth_uv(rvec, tvec)
        fully_visible = bool(np.all((truth > 4) & (truth < np.array(SIZE) - 5)))
        det = detect_grid(render(rvec, tvec), CIRCLES)
        assert not fully_visible
        assert det is None


def test_check_grid_rejects_disorder_and_border() -> None:
    rvec, tvec = POSES[0]
    uv = truth_uv(rvec, tvec)
    assert check_grid(uv, CIRCLES, SIZE) is None
    swapped = uv.copy()
    swapped[[10, 11]] = swapped[[11, 10]]
    assert "smooth" in (check_grid(swapped, CIRCLES, SIZE) or "")
    row_reversed = uv.reshape(6, 9, 2).copy()
    row_reversed[2] = row_reversed[2, ::-1]
    assert check_grid(row_reversed.reshape(-1, 2), CIRCLES, SIZE) is not None
    shifted = uv + np.array([0.0, uv[:, 1].min() * -1 + 1.0])
    assert "border" in (check_grid(shifted, CIRCLES, SIZE) or "")
    assert check_grid(uv[:-1], CIRCLES, SIZE) == "wrong number of points"


def test_sharpness_drops_with_blur() -> None:
    rvec, tvec = POSES[0]
    uv = truth_uv(rvec, tvec)
    sharp = board_sharpness(normalize_frame(render(rvec, tvec, blur=0.7)), uv)
    blurred = board_sharpness(normalize_frame(render(rvec, tvec, blur=2.5)), uv)
    assert blurred < 0.6 * sharp


def test_no_grid_in_noise() -> None:
    rng = np.random.default_rng(5)
    frame = rng.normal(25.0, 1.0, (SIZE[1], SIZE[0])).astype(np.float32)
    assert detect_grid(frame, CIRCLES) is None
    assert detect_grid(frame, PatternSpec("chessboard", 6, 9, 0.025)) is None
