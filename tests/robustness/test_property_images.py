"""Property tests: images that are constant, saturated, NaN, tiny, of odd shapes and dtypes, or of the
wrong size, fed to the grid detection (calibration.patterns), the intrinsic calibration and the thermal
target detection (calibration.thermal_target). Each either works or raises the documented LaserthermError,
and nothing it returns holds NaN. Simulated images (built here); one real chessboard photo from shared/."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from robust_common import PROPERTY, all_finite, camera

from lasertherm.calibration.patterns import PatternSpec, detect_grid, normalize_frame
from lasertherm.errors import LaserthermError
from realdata import real_data

PATTERNS = [
    PatternSpec("chessboard", 6, 9, 0.025),
    PatternSpec("circles", 4, 5, 0.04),
    PatternSpec("acircles", 4, 11, 0.02),
]
DTYPES = [np.uint8, np.uint16, np.float32, np.float64, np.int32, np.bool_, np.int8]


@st.composite
def images(draw: st.DrawFn) -> np.ndarray:
    kind = draw(
        st.sampled_from(["constant", "saturated", "nan", "inf", "noise", "tiny", "strip", "board", "spots"])
    )
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    h, w = draw(st.sampled_from([(288, 382), (120, 160), (480, 640), (31, 17)]))
    dtype = draw(st.sampled_from(DTYPES))
    if kind == "constant":
        a = np.full((h, w), draw(st.sampled_from([0, 1, 127, 255])), np.float64)
    elif kind == "saturated":
        a = np.full((h, w), 65535.0)
        a[rng.random((h, w)) < 0.01] = 0.0
    elif kind == "nan":
        a = np.full((h, w), np.nan)
        dtype = np.float32
    elif kind == "inf":
        a = rng.uniform(20, 40, (h, w))
        a[rng.random((h, w)) < 0.3] = draw(st.sampled_from([np.inf, -np.inf, np.nan]))
        dtype = draw(st.sampled_from([np.float32, np.float64]))
    elif kind == "noise":
        a = rng.uniform(0, 255, (h, w))
    elif kind == "tiny":
        th, tw = draw(st.sampled_from([(1, 1), (1, 2), (2, 1), (2, 2), (3, 5), (8, 8)]))
        a = rng.uniform(0, 255, (th, tw))
    elif kind == "strip":
        a = rng.uniform(0, 255, draw(st.sampled_from([(1, 640), (640, 1), (2, 400)])))
    elif kind == "board":  # a synthetic chessboard, maybe cut by the image border
        sq = draw(st.sampled_from([6, 12, 24]))
        yy, xx = np.mgrid[0:h, 0:w]
        ox, oy = draw(st.integers(-40, 40)), draw(st.integers(-40, 40))
        a = (((xx - ox) // sq + (yy - oy) // sq) % 2) * 255.0
    else:  # warm spots: a circle-grid-like pattern with a NaN region
        a = np.full((h, w), 20.0)
        for i in range(4):
            for j in range(5):
                cv2.circle(a, (int(w * (j + 1) / 6), int(h * (i + 1) / 5)), max(1, h // 30), 35.0, -1)
        a[: h // 4, : w // 4] = np.nan
        dtype = np.float32
    if dtype in (np.uint8, np.int8, np.bool_):
        a = np.nan_to_num(a, nan=0, posinf=255, neginf=0).clip(0, 255)
        if dtype == np.int8:
            a = a - 128
    elif dtype in (np.uint16, np.int32):
        a = np.nan_to_num(a, nan=0, posinf=65535, neginf=0).clip(0, 65535)
    img = a.astype(dtype)
    channels = draw(st.sampled_from([0, 0, 0, 1, 3, 4]))
    if channels:
        img = np.repeat(img[:, :, None], channels, axis=2)
    return img


@PROPERTY
@given(images())
def test_normalize_frame_is_8_bit_or_documented_error(img: np.ndarray) -> None:
    try:
        out = normalize_frame(img)
    except LaserthermError:
        return
    assert out.dtype == np.uint8
    assert out.shape == img.shape[:2]


@PROPERTY
@given(images(), st.sampled_from(PATTERNS))
def test_detect_grid_finds_finite_grid_or_nothing(img: np.ndarray, pattern: PatternSpec) -> None:
    try:
        det = detect_grid(img, pattern)
    except LaserthermError:
        return
    if det is None:
        return
    assert det.uv.shape == (pattern.n_points, 2)
    assert all_finite(det.uv, det.sharpness, det.homography_error, det.spacing_px)
    h, w = img.shape[:2]
    assert np.all((det.uv >= -0.5) & (det.uv <= np.array([w - 0.5, h - 0.5])))


@pytest.mark.parametrize(
    "shape",
    [
        (0, 0),
        (0, 5),
        (5,),
        (),
        (4, 4, 2),
        (2, 3, 4, 5),
    ],
)
def test_detect_grid_on_arrays_that_are_not_images(shape: tuple[int, ...]) -> None:
    img = np.zeros(shape, np.uint8)
    try:
        det = detect_grid(img, PATTERNS[0])
    except LaserthermError:
        return
    assert det is None


def test_real_chessboard_is_found_and_damaged_copies_do_not_crash() -> None:
    """The real OpenCV sample left01.jpg: found; then cropped, saturated and NaN-holed copies: found with
    finite corners or not found."""
    img = cv2.imread(str(real_data("opencv-chessboard-left/left01.jpg")), cv2.IMREAD_GRAYSCALE)
    assert img is not None
    pattern = PATTERNS[0]
    det = detect_grid(img, pattern)
    assert det is not None
    assert all_finite(det.uv)
    variants = [
        img[:, : img.shape[1] // 2],  # half the board cut away
        np.where(img > 100, 255, img).astype(np.uint8),  # clipped highlights
        np.minimum(img.astype(np.uint16) * 300, 65535).astype(np.uint16),  # saturated 16-bit
        cv2.resize(img, (64, 48)),  # tiny
    ]
    holed = img.astype(np.float32)
    holed[200:260, 250:330] = np.nan
    variants.append(holed)
    for v in variants:
        got = detect_grid(v, pattern)
        if got is not None:
            assert all_finite(got.uv)
            assert got.uv.shape == (pattern.n_points, 2)


def test_calibrate_from_bad_frames_raises_documented_errors() -> None:
    from lasertherm.calibration.intrinsics import calibrate_from_frames

    pattern = PATTERNS[0]
    with pytest.raises(LaserthermError, match="no frames"):
        calibrate_from_frames([], pattern)
    blank = [(f"f{i}", np.full((120, 160), 7, np.uint8)) for i in range(3)]
    with pytest.raises(LaserthermError, match="not found"):
        calibrate_from_frames(blank, pattern)
    mixed = [("a", np.zeros((120, 160), np.uint8)), ("b", np.zeros((121, 160), np.uint8))]
    with pytest.raises(LaserthermError, match="121"):
        calibrate_from_frames(mixed, pattern)


@pytest.mark.parametrize("frame", [np.zeros(5), np.zeros(()), np.zeros((0, 0))])
def test_calibrate_from_frames_that_are_not_images(frame: np.ndarray) -> None:
    from lasertherm.calibration.intrinsics import calibrate_from_frames

    with pytest.raises(LaserthermError):
        calibrate_from_frames([("x", frame)], PATTERNS[0])


@st.composite
def thermal_images(draw: st.DrawFn) -> np.ndarray:
    """Thermal frames in °C of the right size: empty scenes, hot blobs, NaN, saturated, hot quadrilaterals."""
    cam = camera()
    h, w = cam.height, cam.width
    kind = draw(
        st.sampled_from(["room", "constant", "nan", "saturated", "blob", "quad", "edge_quad", "noise"])
    )
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    t = np.full((h, w), 21.0, np.float32)
    if kind == "room":
        t += rng.normal(0.0, 0.05, (h, w)).astype(np.float32)
    elif kind == "constant":
        t[:] = draw(st.sampled_from([-273.15, 0.0, 45.0, 1e6]))
    elif kind == "nan":
        t[:] = np.nan
    elif kind == "saturated":
        t[:] = 6453.5
        t[rng.random((h, w)) < 0.02] = 21.0
    elif kind == "blob":
        cv2.circle(t, (int(rng.integers(0, w)), int(rng.integers(0, h))), int(rng.integers(1, 80)), 45.0, -1)
    elif kind in ("quad", "edge_quad"):
        cx = w / 2 if kind == "quad" else draw(st.sampled_from([0.0, w - 1.0]))
        half = draw(st.floats(3.0, 120.0))
        pts = np.array(
            [
                [cx - half, h / 2 - half * 0.6],
                [cx + half, h / 2 - half * 0.5],
                [cx + half, h / 2 + half * 0.5],
                [cx - half, h / 2 + half * 0.6],
            ]
        ).astype(np.int32)
        cv2.fillConvexPoly(t, pts, 45.0)
        t = cv2.GaussianBlur(t, (0, 0), 1.2)
        if draw(st.booleans()):
            t[rng.random((h, w)) < 0.05] = np.nan
    else:
        t = rng.normal(30.0, 10.0, (h, w)).astype(np.float32)
    return t


@PROPERTY
@given(thermal_images())
def test_thermal_target_detection_finite_or_none(img: np.ndarray) -> None:
    from lasertherm.calibration.target import default_target
    from lasertherm.calibration.thermal_target import detect_target

    try:
        obs = detect_target(img, camera(), default_target())
    except LaserthermError:
        return
    if obs is None:
        return
    assert obs.corners_uv.shape == (4, 2)
    assert all_finite(
        obs.corners_uv, obs.lines_xy, obs.edge_sigma_px, obs.level_c, obs.inside_c, obs.outside_c
    )
    for e in (*obs.edge_xy, *obs.edge_uv):
        assert all_finite(e)


@pytest.mark.parametrize(("h", "w"), [(287, 382), (382, 288), (1, 1), (480, 640)])
def test_thermal_target_wrong_size_is_a_documented_error(h: int, w: int) -> None:
    from lasertherm.calibration.thermal_target import detect_target

    with pytest.raises(LaserthermError):
        detect_target(np.full((h, w), 30.0, np.float32), camera())
