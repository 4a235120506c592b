"""Intrinsic calibration: real chessboard images, simulated thermal circle-grid recordings, and synthetic
correspondences for the solver's view selection and outlier rejection.

Data:
- REAL: shared/data/opencv-chessboard-left (OpenCV's sample images and its published left_intrinsics.yml,
  computed with CALIB_FIX_ASPECT_RATIO, flag value 2).
- SIMULATED: lasertherm.sim.simulate_intrinsics (ray-cast heated 9x6 circle grid, thermal camera) and
  circle-grid points projected with cv2.projectPoints plus Gaussian noise (solver tests).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import yaml

from lasertherm.calibration.intrinsics import (
    IntrinsicsConfig,
    View,
    calibrate_from_frames,
    calibrate_views,
    coverage_params,
    select_views,
)
from lasertherm.calibration.patterns import DetectorConfig, PatternSpec
from lasertherm.cli.main import main
from lasertherm.errors import CalibrationError, DetectionError, InputError
from lasertherm.io.camera_yaml import load_camera_yaml
from lasertherm.io.images import iter_images
from realdata import real_data

ROOT = Path(__file__).resolve().parents[2]


def _chess() -> Path:
    """OpenCV's chessboard sample (REAL; vendored in tests/data)."""
    return real_data("opencv-chessboard-left")


CHESS_PATTERN = PatternSpec("chessboard", 6, 9, 0.025)
CIRCLES = PatternSpec("circles", 6, 9, 0.0375)
K_TRUE = np.array([[420.0, 0.0, 190.0], [0.0, 420.0, 145.0], [0.0, 0.0, 1.0]])
D_TRUE = np.array([-0.25, 0.1, 0.001, -0.001, 0.0])
SIZE = (382, 288)


def _published() -> dict[str, np.ndarray]:
    text = (_chess() / "left_intrinsics.yml").read_text()
    text = text.replace("%YAML:1.0", "").replace("!!opencv-matrix", "")
    data = yaml.safe_load(text)
    assert data["flags"] == 2 and data["board_width"] == 9 and data["board_height"] == 6
    return {"K": np.array(data["camera_matrix"]["data"]).reshape(3, 3), "rms": data["avg_reprojection_error"]}


def _chess_frames() -> list[tuple[str, np.ndarray]]:
    return [(name, img.gray()) for name, img in iter_images(_chess())]


# ---- real data ------------------------------------------------------------------------------------


def test_real_chessboard_matches_published_opencv_result() -> None:
    """Same procedure as OpenCV's calibration sample (cornerSubPix half window 11, CALIB_FIX_ASPECT_RATIO,
    all 13 views kept): focal length and principal point within 0.5 % of the published left_intrinsics.yml.
    With outlier rejection on, the one view with OpenCV's published 1.18 px error (left02) is the one
    rejected."""
    pub = _published()["K"]
    frames = _chess_frames()
    detector = DetectorConfig(corner_window=11)
    cfg = IntrinsicsConfig(fix_aspect_ratio=True, max_rejections=0)
    res = calibrate_from_frames(frames, CHESS_PATTERN, cfg, detector)
    K = res.camera.K
    assert len(res.used) == 13
    assert K[0, 0] == pytest.approx(K[1, 1])
    for i, j in ((0, 0), (1, 1), (0, 2), (1, 2)):
        assert K[i, j] == pytest.approx(pub[i, j], rel=0.005)
    assert res.sigma["fx"] > 0 and res.sigma["cx"] > 0
    robust = calibrate_from_frames(frames, CHESS_PATTERN, IntrinsicsConfig(fix_aspect_ratio=True), detector)
    assert [v.name for v in robust.rejected] == ["left02.jpg"]


def test_real_chessboard_default_detector() -> None:
    """The default (adaptive) corner window avoids the bad corner OpenCV's fixed window gives on left02:
    lower RMS than published; f and the principal point still within 1 %."""
    pub = _published()
    res = calibrate_from_frames(_chess_frames(), CHESS_PATTERN, IntrinsicsConfig(fix_aspect_ratio=True))
    assert res.rms < 0.7 * pub["rms"]
    for i, j in ((0, 0), (0, 2), (1, 2)):
        assert res.camera.K[i, j] == pytest.approx(pub["K"][i, j], rel=0.01)
    assert not res.rejected  # no view is rejected whole (point-level outliers only)


def test_real_chessboard_with_control_point_refinement() -> None:
    """One round of refinement on fronto-parallel views (corners measured again by cornerSubPix on the
    resampled board): the corners the detector got wrong (left out as outliers, > 1 px off) are measured
    again and fit (none is left out afterwards); the others move by a few hundredths of a pixel; every view is
    kept and the calibration stays within 0.3 % (real images: no truth; benchmarks/intrinsics_xval.py has
    the cross-validation)."""
    from lasertherm.calibration.intrinsics import calibrate_views_refined

    frames = _chess_frames()
    base = calibrate_from_frames(frames, CHESS_PATTERN)
    outliers = sum(len(r.outlier_points) for r in base.views)
    assert outliers >= 2
    views = [View(r.name, r.uv) for r in base.views]
    res, refined = calibrate_views_refined(
        views, [f for _, f in frames], ["dark-light"] * len(frames), base.image_size, CHESS_PATTERN,
        IntrinsicsConfig(refine_rounds=1),
    )  # fmt: skip
    assert len(res.used) == 13
    assert sum(len(r.outlier_points) for r in res.views) == 0
    shifts = np.concatenate(
        [np.linalg.norm(a.uv - b.uv, axis=1) for a, b in zip(views, refined, strict=True)]
    )
    assert 0.01 < np.median(shifts) < 0.1 and shifts.max() < 3.0
    assert np.sum(shifts > 0.7) <= outliers + 2
    assert res.rms < base.rms * 1.05
    for i, j in ((0, 0), (1, 1), (0, 2), (1, 2)):
        assert res.camera.K[i, j] == pytest.approx(base.camera.K[i, j], rel=0.003)


def test_cli_on_real_folder_writes_yaml_and_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "left.yaml"
    rc = main(
        [
            "calibrate-intrinsics", str(_chess()), "--pattern", "chessboard", "--rows", "6", "--cols", "9",
            "--spacing", "0.025", "--fix-aspect-ratio", "--report", str(tmp_path / "rep"), "-o", str(out),
        ]
    )  # fmt: skip
    assert rc == 0
    printed = capsys.readouterr().out
    assert "views used: 13" in printed and "RMS reprojection error" in printed and "fx = " in printed
    cam = load_camera_yaml(out)
    assert (cam.width, cam.height) == (640, 480)
    assert out.read_text().startswith("# lasertherm")
    assert "RMS reprojection error" in out.read_text().splitlines()[1]
    for name in ("detections.png", "per_view_errors.png", "coverage.png", "intrinsics.json"):
        assert (tmp_path / "rep" / name).stat().st_size > 1000
    text = (tmp_path / "rep" / "intrinsics.json").read_text()
    summary = json.loads(text, parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))
    assert summary["rms_px"] == pytest.approx(
        float(printed.split("RMS reprojection error: ")[1].split()[0]), abs=1e-3
    )
    assert [v["status"] for v in summary["views"]].count("used") == 13


def test_cli_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "x.yaml"
    args = ["--pattern", "circles", "--rows", "6", "--cols", "9", "--spacing", "0.0375", "-o", str(out)]
    assert main(["calibrate-intrinsics", str(_chess() / "left0[1-3].jpg"), *args]) == 2
    err = capsys.readouterr().err
    assert "was not found in any of the 3 frames" in err and len(err.strip().splitlines()) == 1
    assert main(["calibrate-intrinsics", str(tmp_path / "nothing"), *args]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not out.exists()


# ---- synthetic correspondences --------------------------------------------------------------------


def _synthetic_views(n: int, seed: int, noise: float = 0.05) -> list[View]:
    rng = np.random.default_rng(seed)
    obj = CIRCLES.object_points()
    views: list[View] = []
    while len(views) < n:
        rvec = rng.normal(0.0, 0.4, 3)
        tvec = np.array([rng.uniform(-0.25, 0.05), rng.uniform(-0.2, 0.05), rng.uniform(0.5, 1.2)])
        uv, _ = cv2.projectPoints(obj, rvec, tvec, K_TRUE, D_TRUE)
        uv = uv.reshape(-1, 2)
        if np.all((uv > 5) & (uv < np.array(SIZE) - 6)):
            views.append(View(f"v{len(views):02d}", uv + rng.normal(0.0, noise, uv.shape), 1.0))
    return views


def test_one_wrongly_ordered_grid_in_fifty_is_rejected() -> None:
    """A grid with one row read backwards (a blob too many / a wrong row) pulls f by several per cent if
    kept; solve → reject → solve brings it back within 0.3 % and names the view. A fully reversed order is
    a 180° turn of the symmetric grid (a consistent pose): kept, harmless."""
    views = _synthetic_views(50, seed=0)
    bad = views[17].uv.reshape(6, 9, 2).copy()
    bad[2] = bad[2, ::-1]
    views[17] = View("bad", bad.reshape(-1, 2), 1.0)
    views[30] = View("reversed", views[30].uv[::-1].copy(), 1.0)
    cfg = IntrinsicsConfig(max_views=50)
    naive = calibrate_views(views, SIZE, CIRCLES, IntrinsicsConfig(max_views=50, max_rejections=0))
    assert abs(naive.camera.fx / 420.0 - 1) > 0.03
    res = calibrate_views(views, SIZE, CIRCLES, cfg)
    assert [v.name for v in res.rejected] == ["bad"]
    assert res.views[17].error_px > 5 * res.rms
    assert res.views[30].status == "used"
    for est, true in ((res.camera.fx, 420.0), (res.camera.fy, 420.0)):
        assert est == pytest.approx(true, rel=0.003)
    assert abs(res.camera.cx - 190.0) < 1.0 and abs(res.camera.cy - 145.0) < 1.0
    assert res.sigma["fx"] < 1.0


def test_view_selection_bounded_diverse_deterministic() -> None:
    """200 near-identical views plus 30 diverse ones: at most max_views used, the duplicates mostly dropped,
    the same subset every time."""
    diverse = _synthetic_views(30, seed=1)
    rng = np.random.default_rng(2)
    dupes = [
        View(f"d{k:03d}", diverse[0].uv + rng.normal(0, 0.3, diverse[0].uv.shape), 1.0) for k in range(200)
    ]
    views = dupes + diverse
    cfg = IntrinsicsConfig(max_views=20)
    a = calibrate_views(views, SIZE, CIRCLES, cfg)
    b = calibrate_views(views, SIZE, CIRCLES, cfg)
    used = [v.name for v in a.used]
    assert used == [v.name for v in b.used]
    assert len(used) == 20
    assert sum(n.startswith("d") for n in used) <= 2
    cover = np.array([v.coverage for v in a.used])
    assert np.ptp(cover[:, 0]) > 0.3 and np.ptp(cover[:, 2]) > 0.1


def test_select_views_and_coverage_params() -> None:
    pts = np.array([[0, 0, 0, 0], [0.01, 0, 0, 0], [1, 1, 1, 1], [0.5, 0.5, 0.5, 0.5]], float)
    assert select_views(pts, 4) == [0, 1, 2, 3]
    two = select_views(pts, 2)
    assert len(two) == 2 and two == select_views(pts, 2)
    assert np.linalg.norm(pts[two[0]] - pts[two[1]]) > 0.9
    x, y, size, skew = coverage_params(_synthetic_views(1, seed=3)[0].uv, CIRCLES, SIZE)
    assert 0 < x < 1 and 0 < y < 1 and 0 < size < 1 and 0 <= skew <= 1


def test_blurred_views_rejected_and_too_few_views_error() -> None:
    views = _synthetic_views(8, seed=4)
    views[3] = View(views[3].name, views[3].uv, 0.2)  # sharpness a fifth of the others
    res = calibrate_views(views, SIZE, CIRCLES)
    assert res.views[3].status == "blurred"
    with pytest.raises(CalibrationError, match="only 3 good views"):
        calibrate_views(views[:4], SIZE, CIRCLES)


def test_models_and_fixed_aspect() -> None:
    views = _synthetic_views(15, seed=5)
    fixed = calibrate_views(views, SIZE, CIRCLES, IntrinsicsConfig(fix_aspect_ratio=True))
    assert fixed.camera.fx == fixed.camera.fy
    assert fixed.sigma["fx"] == pytest.approx(fixed.sigma["fy"])
    rational = calibrate_views(views, SIZE, CIRCLES, IntrinsicsConfig(distortion_model="rational_polynomial"))
    assert rational.camera.D.size == 8 and rational.rms < 0.1
    assert "k6" in rational.sigma


def test_equidistant_model_recovers_fisheye_camera() -> None:
    obj = CIRCLES.object_points().reshape(1, -1, 3)
    K = np.array([[300.0, 0.0, 190.0], [0.0, 300.0, 145.0], [0.0, 0.0, 1.0]])
    D = np.array([0.05, -0.01, 0.002, 0.0])
    rng = np.random.default_rng(6)
    views: list[View] = []
    while len(views) < 12:
        rvec = rng.normal(0.0, 0.4, 3)
        tvec = np.array([rng.uniform(-0.25, 0.05), rng.uniform(-0.2, 0.05), rng.uniform(0.4, 1.0)])
        uv = cv2.fisheye.projectPoints(obj, rvec, tvec, K, D)[0].reshape(-1, 2)
        if np.all((uv > 5) & (uv < np.array(SIZE) - 6)):
            views.append(View(f"v{len(views)}", uv + rng.normal(0.0, 0.05, uv.shape)))
    views[4] = View("bad", np.roll(views[4].uv, 1, axis=0))
    res = calibrate_views(views, SIZE, CIRCLES, IntrinsicsConfig(distortion_model="equidistant"))
    assert res.camera.distortion_model == "equidistant"
    assert [v.name for v in res.rejected] == ["bad"]
    assert res.camera.fx == pytest.approx(300.0, rel=0.003)
    assert abs(res.camera.cx - 190.0) < 1.0


def test_frame_errors() -> None:
    blank = np.zeros((288, 382), np.uint16)
    with pytest.raises(DetectionError, match="not found in any of the 3 frames"):
        calibrate_from_frames([(f"f{i}", blank) for i in range(3)], CIRCLES)
    with pytest.raises(InputError, match="calibrate one camera"):
        calibrate_from_frames([("a", blank), ("b", np.zeros((100, 100), np.uint16))], CIRCLES)
    with pytest.raises(InputError, match="no frames"):
        calibrate_from_frames([], CIRCLES)


# ---- simulated thermal recording (bag) -------------------------------------------------------------


def test_simulated_thermal_bag(tmp_path: Path) -> None:
    """A simulated heated 9x6 circle-grid recording (mono16 Optris counts, 2 frames per board pose, some
    boards partly out of view) written to a ROS 1 bag and calibrated through the command's code path:
    fx, fy within 0.3 %, cx, cy within 1 px; ≥ 90 % of the fully visible boards detected, no partial
    board detected."""
    from lasertherm.cli.calibrate_intrinsics import calibrate_source
    from lasertherm.io.sessions import write_session
    from lasertherm.sim import default_rig, simulate_intrinsics

    rig = default_rig()
    per_view = 2
    session = simulate_intrinsics(rig, n_views=14, seed=11, frames_per_view=per_view)
    files = write_session(session, tmp_path, fmt="bag")
    board = session.truth["board"]
    pattern = PatternSpec("circles", board["rows"], board["cols"], board["spacing"])
    found: dict[int, bool] = {}
    res = calibrate_source(
        str(files.bag), pattern, topic="/thermal/image_raw", on_frame=lambda i, ok: found.update({i: ok})
    )
    views = session.truth["views"]
    assert len(found) == per_view * len(views)
    full = [k for k, v in enumerate(views) if v["fully_visible"]]
    partial = [k for k, v in enumerate(views) if not v["fully_visible"]]
    assert partial and full
    hits = [found[per_view * k + f] for k in full for f in range(per_view)]
    assert np.mean(hits) >= 0.9
    assert not any(found[per_view * k + f] for k in partial for f in range(per_view))
    assert len(res.views) <= len(full)  # the second frame of a pose is a duplicate
    true = rig.thermal
    assert res.camera.fx == pytest.approx(true.fx, rel=0.003)
    assert res.camera.fy == pytest.approx(true.fy, rel=0.003)
    assert abs(res.camera.cx - true.cx) < 1.0 and abs(res.camera.cy - true.cy) < 1.0
    assert res.rms < 0.1


# ---- point-level outliers, views at the corners, distortion terms by held-out error (simulated) ------


def _views_to_corners(
    n: int, seed: int, D: np.ndarray, noise: Any = 0.08
) -> tuple[list[View], list[np.ndarray]]:
    """Circle-grid views aimed anywhere in the 382x288 image, corners included; ``noise`` is σ (px) or a
    function of the true points giving σ per point. Returns the views and the true projections."""
    rng = np.random.default_rng(seed)
    obj = CIRCLES.object_points()
    centre = obj.mean(axis=0)
    views: list[View] = []
    truth: list[np.ndarray] = []
    while len(views) < n:
        R = cv2.Rodrigues(np.array([*rng.uniform(-0.6, 0.6, 2), rng.uniform(-0.3, 0.3)]))[0]
        ray = np.linalg.solve(K_TRUE, [rng.uniform(0, SIZE[0]), rng.uniform(0, SIZE[1]), 1.0])
        tvec = ray * rng.uniform(0.6, 1.3) - R @ centre
        uv = cv2.projectPoints(obj, cv2.Rodrigues(R)[0], tvec, K_TRUE, D)[0].reshape(-1, 2)
        if not np.all((uv > 4) & (uv < np.array(SIZE) - 5)):
            continue
        sigma = noise(uv) if callable(noise) else noise
        views.append(
            View(f"v{len(views):02d}", uv + rng.normal(0.0, 1.0, uv.shape) * np.reshape(sigma, (-1, 1)))
        )
        truth.append(uv)
    return views, truth


def test_gross_points_are_left_out_not_their_views() -> None:
    """Six views with one point each 3 px off (a blob merged with a reflection): exactly those points are
    left out, every view stays in, and the focal length is as good as without the bad points."""
    views, _ = _views_to_corners(30, seed=21, D=D_TRUE)
    bad = {3: 7, 8: 0, 12: 53, 17: 26, 22: 30, 27: 45}
    for v, k in bad.items():
        uv = views[v].uv.copy()
        uv[k] += [3.0, -2.0]
        views[v] = View(views[v].name, uv)
    res = calibrate_views(views, SIZE, CIRCLES)
    assert not res.rejected
    assert {i: r.outlier_points for i, r in enumerate(res.views) if r.outlier_points} == {
        v: (k,) for v, k in bad.items()
    }
    clean = calibrate_views(_views_to_corners(30, seed=21, D=D_TRUE)[0], SIZE, CIRCLES)
    assert res.camera.fx == pytest.approx(clean.camera.fx, rel=2e-4)
    assert "outlier points left out: 6 in 6 views" in res.summary()
    off = calibrate_views(views, SIZE, CIRCLES, IntrinsicsConfig(max_rejections=0))
    assert all(not r.outlier_points for r in off.views)


def test_views_with_three_times_the_median_error_are_kept() -> None:
    """The issue's real case: 13 views at a median of 0.19 px, two (those reaching the image corners) at
    0.56 and 0.63 px. Whole-view rejection dropped them; with point-level rejection they stay in (only
    points off by more than max(1 px, 5 sigma) would go)."""
    views, _ = _views_to_corners(13, seed=22, D=D_TRUE, noise=0.135)
    for k, s in ((4, 0.40), (9, 0.45)):
        views[k] = _views_to_corners(13, seed=22, D=D_TRUE, noise=s)[0][k]
    res = calibrate_views(views, SIZE, CIRCLES)
    errs = np.array([v.error_px for v in res.views])
    assert errs[4] > 2.5 * np.median(errs) and errs[9] > 2.5 * np.median(errs)
    assert not res.rejected
    assert res.camera.fx == pytest.approx(420.0, rel=0.01)


def test_distortion_terms_chosen_by_heldout_error() -> None:
    """k3 is fitted only where held-out views show it predicts better: truth with a strong k3 (wide lens,
    views in the corners) gets k3; truth without k3 keeps k3 = 0 (the richer fit is not better by 1 %)."""
    strong = np.array([-0.35, 0.25, 0.0, 0.0, -0.8])
    res = calibrate_views(_views_to_corners(25, seed=23, D=strong, noise=0.05)[0], SIZE, CIRCLES)
    assert res.model_choice == "plumb_bob"
    assert res.model_scores["plumb_bob"] < 0.97 * res.model_scores["plumb_bob k3=0"]
    assert res.camera.D[4] == pytest.approx(-0.8, abs=0.15)
    res0 = calibrate_views(_views_to_corners(25, seed=24, D=D_TRUE, noise=0.1)[0], SIZE, CIRCLES)
    assert res0.model_choice == "plumb_bob k3=0" and res0.camera.D[4] == 0.0
    auto = calibrate_views(
        _views_to_corners(25, seed=24, D=D_TRUE, noise=0.1)[0],
        SIZE,
        CIRCLES,
        IntrinsicsConfig(distortion_model="auto"),
    )
    assert set(auto.model_scores) == {"plumb_bob k3=0", "plumb_bob", "rational_polynomial"}
    assert auto.camera.distortion_model == (
        "rational_polynomial" if auto.model_choice == "rational_polynomial" else "plumb_bob"
    )
