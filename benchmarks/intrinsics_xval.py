"""Cross-validated intrinsics: how well does a calibration predict views it has not seen? (issue 14 part 3)

No truth exists for real images, so this measures what a calibration is for. k-fold cross-validation over the
views of a set: calibrate on the other folds, then pose each held-out view with ``solvePnP`` (+ LM refinement)
under the calibrated model and take the reprojection RMS of all its points (no point is dropped when scoring).
Two methods, the same views (only views both detectors found):

- ``OpenCV``: the textbook procedure. Chessboards: ``findChessboardCorners`` + ``cornerSubPix`` (11×11
  window, as OpenCV's calibration sample); circle grids: ``findCirclesGrid`` with OpenCV's default blob
  detector. Then ``cv2.calibrateCamera`` (flags 0, plumb_bob) on every training view.
- ``lasertherm``: ``lasertherm.calibration.patterns.detect_grid`` + ``calibrate_views`` with its defaults
  (what ``calibrate-intrinsics`` does).

Every held-out view is scored twice: on the method's own detections (``own``: the whole pipeline, the way a
user meets it), and on OpenCV's detections for both models (``same pts``: only the model differs). Ratios are
lasertherm / OpenCV (< 1: lasertherm predicts unseen views better); pooled RMS over all held-out points.
A third comparison runs ``cv2.calibrateCamera`` on lasertherm's detections (only the model step differs).
On simulated sets the truth also gives ``truth``: the RMS distance between the model's prediction (posed on
the noisy held-out points) and the true projections, i.e. the prediction error without the measurement noise.

Sets:

- REAL ``opencv-left``: OpenCV's chessboard sample left01..14 (tests/data, else ../shared/data or
  $LASERTHERM_SHARED/data); REAL ``opencv-right``: the right camera of the same stereo sample
  (benchmarks/data/opencv-chessboard-right, Apache 2.0, see its README).
- SIMULATED ``thermal-render-A/B``: ray-cast heated 9×6 circle grid (lasertherm.sim, 382×288) with blur
  2 px, NETD 0.25–0.3 K, 6–8 K contrast, a per-frame temperature gradient of 1–2 K across the image, row and
  column fixed-pattern noise, 8-bit frames: 0.1–0.13 px detection noise against the truth.
- SIMULATED ``points-*``: circle centres of a 640×512 thermal camera (f 770 px, strong barrel distortion) at
  30 poses reaching the image corners, with the perspective bias of real circle centres (the centroid of the
  projected circle, not the projected centre), per-view smooth error fields (uneven heating), Gaussian or
  Student-t noise and a few gross point outliers: 0.1–0.3 px RMS like real thermal calibrations.

Usage: .venv/bin/python benchmarks/intrinsics_xval.py [--folds 10] [--seeds 2] [--quick]
"""

from __future__ import annotations

import argparse
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from lasertherm.calibration.intrinsics import IntrinsicsConfig, View, calibrate_views, calibrate_views_refined
from lasertherm.calibration.patterns import DetectorConfig, PatternSpec, detect_grid, normalize_frame
from lasertherm.io.images import iter_images

ROOT = Path(__file__).resolve().parents[1]
Array = np.ndarray
_cv: Any = cv2


def real_folder(name: str) -> Path | None:
    """``name`` in tests/data, benchmarks/data, $LASERTHERM_SHARED/data or ../shared/data."""
    roots = [ROOT / "tests" / "data", ROOT / "benchmarks" / "data"]
    if os.environ.get("LASERTHERM_SHARED"):
        roots.append(Path(os.environ["LASERTHERM_SHARED"]) / "data")
    roots.append(ROOT.parent / "shared" / "data")
    for r in roots:
        if (r / name).is_dir():
            return r / name
    return None


@dataclass
class XSet:
    """One cross-validation set: the same views seen by both detectors (and the truth, if simulated)."""

    name: str
    kind: str  # "real" | "sim"
    size: tuple[int, int]
    pattern: PatternSpec
    uv_lt: list[Array]  # lasertherm's detections (N, 2) per view
    uv_cv: list[Array]  # OpenCV's detections, same views
    truth_uv: list[Array] | None = None  # true projections of the points (simulated)
    note: str = ""
    frames: list[Array] | None = None  # 8-bit frame of each view (for the control-point refinement)
    polarity: list[str] | None = None


# ---- detectors ------------------------------------------------------------------------------------


def opencv_detect(img8: Array, pattern: PatternSpec) -> Array | None:
    if pattern.kind == "chessboard":
        found, c = cv2.findChessboardCorners(
            img8, pattern.pattern_size, None, cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        )
        if not found:
            return None
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 1e-4)
        c = _cv.cornerSubPix(img8, c, (11, 11), (-1, -1), crit)
        return np.asarray(c, np.float64).reshape(-1, 2)
    flags = cv2.CALIB_CB_ASYMMETRIC_GRID if pattern.kind == "acircles" else cv2.CALIB_CB_SYMMETRIC_GRID
    for im in (img8, 255 - img8):  # OpenCV's default blob detector looks for dark blobs
        found, c = cv2.findCirclesGrid(im, pattern.pattern_size, None, flags)
        if found:
            return np.asarray(c, np.float64).reshape(-1, 2)
    return None


@dataclass
class Detections:
    """Every view lasertherm's detector found; ``cv[i]`` is OpenCV's detection of it (or None)."""

    lt: list[Array]
    cv: list[Array | None]
    truth: list[Array]
    frames: list[Array]
    polarity: list[str]
    n: int

    def sets(
        self, name: str, kind: str, size: tuple[int, int], pattern: PatternSpec, note: str
    ) -> tuple[XSet, XSet]:
        """(views both detectors found, every view lasertherm found)."""
        both = [i for i, c in enumerate(self.cv) if c is not None]
        tr = self.truth or None
        pick = lambda xs, idx: [xs[i] for i in idx]  # noqa: E731
        a = XSet(
            name, kind, size, pattern, pick(self.lt, both),
            [c for c in self.cv if c is not None],
            pick(tr, both) if tr else None, f"{len(both)}/{self.n} {note}", pick(self.frames, both),
            pick(self.polarity, both),
        )  # fmt: skip
        allv = list(range(len(self.lt)))
        b = XSet(
            name, kind, size, pattern, self.lt, [u.copy() for u in self.lt], tr,
            f"{len(allv)}/{self.n} {note}", self.frames, self.polarity,
        )  # fmt: skip
        return a, b


def detect_both(
    frames: Sequence[tuple[str, Array]], pattern: PatternSpec, truths: Sequence[Array] | None = None
) -> Detections:
    out = Detections([], [], [], [], [], len(frames))
    for k, (_, px) in enumerate(frames):
        img8 = normalize_frame(px)
        d = detect_grid(px, pattern, DetectorConfig())
        if d is None:
            continue
        c = opencv_detect(img8, pattern)
        if c is not None and np.median(np.linalg.norm(d.uv - c, axis=1)) > 2.0:  # align with OpenCV's order
            c = c[::-1].copy() if np.median(np.linalg.norm(d.uv[::-1] - c, axis=1)) <= 2.0 else None
        out.lt.append(d.uv)
        out.cv.append(c)
        out.frames.append(img8)
        out.polarity.append(d.polarity)
        if truths is not None:  # a symmetric grid may be found in either order: align the truth
            t = truths[k]
            if np.median(np.linalg.norm(t - d.uv, axis=1)) > np.median(
                np.linalg.norm(t[::-1] - d.uv, axis=1)
            ):
                t = t[::-1].copy()
            out.truth.append(t)
    return out


# ---- sets -----------------------------------------------------------------------------------------


def real_sets() -> list[tuple[XSet, XSet]]:
    out = []
    pattern = PatternSpec("chessboard", 6, 9, 0.025)
    for name, folder in (
        ("opencv-left", "opencv-chessboard-left"),
        ("opencv-right", "opencv-chessboard-right"),
    ):
        path = real_folder(folder)
        if path is None:
            print(f"(skipped real set {name}: {folder} not found)")
            continue
        frames = [(n, im.gray()) for n, im in iter_images(path)]
        size = (frames[0][1].shape[1], frames[0][1].shape[0])
        out.append(detect_both(frames, pattern).sets(name, "real", size, pattern, "images"))
    return out


RENDER_CONFIGS = {
    # name: (blur px, NETD K, circle contrast K, background gradient K, fixed-pattern noise K)
    "A": (2.0, 0.25, 8.0, 1.0, 0.1),
    "B": (2.0, 0.3, 6.0, 2.0, 0.15),
}


def render_set(seed: int, n_views: int, config: str) -> tuple[XSet, XSet]:
    """Ray-cast thermal frames (lasertherm.sim, 382x288) made as hard as real ones: optical blur, NETD,
    a per-frame linear temperature gradient across the image (uneven heating, drifting ambient), row and
    column fixed-pattern noise (the same in every frame) and 8-bit export."""
    from lasertherm.sim import BoardSpec, default_rig, simulate_intrinsics

    blur, netd, contrast, grad, fpn = RENDER_CONFIGS[config]
    rig = default_rig()
    rig = replace(rig, thermal_spec=replace(rig.thermal_spec, blur_sigma_px=blur, netd_k=netd))
    board = BoardSpec(circle_temp_c=27.0 + contrast, board_temp_c=27.0)
    s = simulate_intrinsics(
        rig, n_views=n_views, seed=seed, frames_per_view=1, board=board, distance_range=(0.45, 1.2),
        partial_fraction=0.0,
    )  # fmt: skip
    b = s.truth["board"]
    pattern = PatternSpec("circles", b["rows"], b["cols"], b["spacing"])
    obj = pattern.object_points()
    cam = rig.thermal
    rng = np.random.default_rng([seed, 99])
    h, w = cam.height, cam.width
    fixed = rng.normal(0, fpn, (1, w)) + rng.normal(0, fpn, (h, 1))
    yy, xx = np.mgrid[0:h, 0:w]
    truths, frames = [], []
    for k, (v, f) in enumerate(zip(s.truth["views"], s.thermal, strict=True)):
        T = np.asarray(v["T_camera_board"], float)
        rvec = cv2.Rodrigues(T[:3, :3])[0]
        truths.append(cv2.projectPoints(obj, rvec, T[:3, 3], cam.K, cam.D)[0].reshape(-1, 2))
        g = rng.normal(0, grad, 2)
        img = f.temperature_c + fixed + g[0] * (xx / w - 0.5) + g[1] * (yy / h - 0.5)
        frames.append((str(k), normalize_frame(img)))  # 8-bit export
    note = (
        f"frames; blur {blur} px, NETD {netd} K, {contrast:g} K contrast, gradient {grad:g} K, FPN {fpn} K, "
        "8 bit"
    )
    return detect_both(frames, pattern, truths).sets(
        f"thermal-render-{config} s{seed}", "sim", (w, h), pattern, note
    )


SIM_K = np.array([[770.0, 0.0, 322.0], [0.0, 772.0, 251.0], [0.0, 0.0, 1.0]])
SIM_D = np.array([-0.32, 0.14, 0.0008, -0.0005, -0.03])
SIM_SIZE = (640, 512)


def _circle_centroid(obj: Array, radius: float, rvec: Array, tvec: Array) -> Array:
    """Image centroid of each projected circle (N, 2): where a blob detector puts the centre."""
    t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    ring = np.stack([radius * np.cos(t), radius * np.sin(t), np.zeros_like(t)], axis=1)
    pts = (obj[:, None, :] + ring[None]).reshape(-1, 3)
    uv = cv2.projectPoints(pts, rvec, tvec, SIM_K, SIM_D)[0].reshape(obj.shape[0], -1, 2)
    x, y = uv[..., 0], uv[..., 1]
    xn, yn = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
    cross = x * yn - xn * y
    area = cross.sum(axis=1) / 2
    cx = ((x + xn) * cross).sum(axis=1) / (6 * area)
    cy = ((y + yn) * cross).sum(axis=1) / (6 * area)
    return np.stack([cx, cy], axis=1)


def point_set(seed: int, sigma: float, kind: str, outliers: float) -> XSet:
    """Simulated circle-centre detections with truth (see the module docstring)."""
    rng = np.random.default_rng([seed, 14])
    pattern = PatternSpec("circles", 6, 9, 0.0375)
    obj = pattern.object_points()
    centre = obj.mean(axis=0)
    lt, tr = [], []
    while len(lt) < 30:
        z = rng.uniform(0.45, 1.3)
        ang = rng.uniform(-0.7, 0.7, 2)
        R = cv2.Rodrigues(np.array([ang[0], ang[1], rng.uniform(-0.3, 0.3)]))[0]
        # aim anywhere in the image, corners included
        u, v = rng.uniform(0, SIM_SIZE[0]), rng.uniform(0, SIM_SIZE[1])
        ray = np.linalg.solve(SIM_K, [u, v, 1.0])
        t = ray * z - R @ centre
        rvec = cv2.Rodrigues(R)[0]
        true = cv2.projectPoints(obj, rvec, t, SIM_K, SIM_D)[0].reshape(-1, 2)
        if (
            (R @ obj.T + t[:, None])[2].min() < 0.2
            or np.any(true < 8)
            or np.any(true > np.array(SIM_SIZE) - 9)
        ):
            continue
        meas = _circle_centroid(obj, 0.011, rvec, t)
        # uneven heating: a smooth error field over the board (linear in board position), 0.3 sigma
        g = rng.normal(0, 0.3 * sigma, (2, 3))
        xy = (obj[:, :2] - centre[:2]) / 0.15
        meas = meas + np.column_stack([np.ones(len(obj)), xy]) @ g.T
        if kind == "t":
            noise = rng.standard_t(3, (len(obj), 2)) * sigma / math.sqrt(3.0)
        else:
            noise = rng.normal(0, sigma, (len(obj), 2))
        meas = meas + noise
        bad = rng.random(len(obj)) < outliers
        meas[bad] += rng.normal(0, 1.5, (int(bad.sum()), 2))
        lt.append(meas)
        tr.append(true)
    label = f"points-{kind}{sigma:g}" + (f"+{100 * outliers:g}%out" if outliers else "")
    return XSet(
        f"{label} s{seed}", "sim", SIM_SIZE, pattern, lt, [u.copy() for u in lt], tr,
        f"30 views, sigma {sigma} px {'Student-t3' if kind == 't' else 'Gaussian'}, "
        f"{100 * outliers:g} % outliers",
    )  # fmt: skip


# ---- calibration methods and scoring ----------------------------------------------------------------

Model = tuple[Array, Array]  # K, D


def opencv_method(xs: XSet, train: list[int]) -> Model:
    obj = xs.pattern.object_points().astype(np.float32)
    imgs = [xs.uv_cv[i].astype(np.float32).reshape(-1, 1, 2) for i in train]
    _, K, D, _, _ = _cv.calibrateCamera([obj] * len(imgs), imgs, xs.size, None, None)
    return np.asarray(K, float), np.asarray(D, float).ravel()


def opencv_on_lt_method(xs: XSet, train: list[int]) -> Model:
    """``cv2.calibrateCamera`` (flags 0) on lasertherm's detections: only the model step differs."""
    return opencv_method(replace(xs, uv_cv=xs.uv_lt), train)


def lasertherm_method(xs: XSet, train: list[int]) -> Model:
    views = [View(str(i), xs.uv_lt[i]) for i in train]
    cfg = IntrinsicsConfig(max_views=max(40, len(views)))
    cam = calibrate_views(views, xs.size, xs.pattern, cfg).camera
    return cam.K, np.asarray(cam.D, float)


def lasertherm_refined_method(xs: XSet, train: list[int]) -> Model:
    """lasertherm with 2 rounds of control-point refinement on fronto-parallel views (needs frames)."""
    assert xs.frames is not None and xs.polarity is not None
    views = [View(str(i), xs.uv_lt[i]) for i in train]
    cfg = IntrinsicsConfig(max_views=max(40, len(views)), refine_rounds=2)
    res, _ = calibrate_views_refined(
        views, [xs.frames[i] for i in train], [xs.polarity[i] for i in train], xs.size, xs.pattern, cfg
    )
    return res.camera.K, np.asarray(res.camera.D, float)


def pose_and_project(obj: Array, uv: Array, K: Array, D: Array) -> Array:
    o = obj.reshape(-1, 1, 3).astype(np.float64)
    img = uv.reshape(-1, 1, 2).astype(np.float64)
    _, r, t = cv2.solvePnP(o, img, K, D)
    r, t = cv2.solvePnPRefineLM(o, img, K, D, r, t)
    return np.asarray(cv2.projectPoints(o, r, t, K, D)[0], float).reshape(-1, 2)


@dataclass
class Scores:
    own: float
    same: float
    truth: float
    per_view_own: list[float]
    seconds: float


def xval(xs: XSet, method: Callable[[XSet, list[int]], Model], own: str, folds: int) -> Scores:
    n = len(xs.uv_lt)
    k = min(folds, n)
    obj = xs.pattern.object_points()
    se_own, se_same, se_truth, per_view = [], [], [], []
    t0 = time.perf_counter()
    for f in range(k):
        test = [i for i in range(n) if i % k == f]
        train = [i for i in range(n) if i % k != f]
        K, D = method(xs, train)
        for i in test:
            uv_own = xs.uv_lt[i] if own == "lt" else xs.uv_cv[i]
            pr = pose_and_project(obj, uv_own, K, D)
            e = np.sum((pr - uv_own) ** 2, axis=1)
            se_own.append(e)
            per_view.append(math.sqrt(float(np.mean(e))))
            pr_cv = pose_and_project(obj, xs.uv_cv[i], K, D)
            se_same.append(np.sum((pr_cv - xs.uv_cv[i]) ** 2, axis=1))
            if xs.truth_uv:
                se_truth.append(np.sum((pr - xs.truth_uv[i]) ** 2, axis=1))
    rms = lambda es: math.sqrt(float(np.mean(np.concatenate(es)))) if es else float("nan")  # noqa: E731
    return Scores(rms(se_own), rms(se_same), rms(se_truth), per_view, time.perf_counter() - t0)


def fit_rms(xs: XSet) -> tuple[float, float]:
    """Median per-view RMS of OpenCV's detections about OpenCV's all-view fit, and of the truth (sim)."""
    K, D = opencv_method(xs, list(range(len(xs.uv_cv))))
    obj = xs.pattern.object_points()
    per = [math.sqrt(float(np.mean(np.sum((pose_and_project(obj, u, K, D) - u) ** 2, 1)))) for u in xs.uv_cv]
    noise = float("nan")
    if xs.truth_uv:
        noise = math.sqrt(
            float(
                np.mean(
                    [np.mean(np.sum((a - b) ** 2, 1)) for a, b in zip(xs.uv_lt, xs.truth_uv, strict=True)]
                )
            )
        )
    return float(np.median(per)), noise


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--folds", type=int, default=10)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--render-views", type=int, default=30)
    ap.add_argument("--quick", action="store_true", help="real sets and one simulated point set only")
    args = ap.parse_args()
    sets = real_sets()
    for seed in range(args.seeds if not args.quick else 1):
        for sig, kind, out in ((0.1, "g", 0.0), (0.2, "g", 0.02), (0.3, "t", 0.0))[: 1 if args.quick else 3]:
            ps = point_set(seed, sig, kind, out)
            sets.append((ps, ps))
    if not args.quick:
        for config in RENDER_CONFIGS:
            for seed in range(args.seeds):
                sets.append(render_set(seed, args.render_views, config))
    rows2 = []
    print(f"### Held-out view RMS, {args.folds}-fold cross-validation over views (px)\n")
    print(
        "| set | data | views | fit RMS (median view) | noise vs truth | OpenCV own | lasertherm own "
        "| ratio own | OpenCV same pts | lasertherm same pts | ratio same | OpenCV truth | lasertherm truth "
        "| ratio truth | worst view OpenCV / lasertherm |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for xs, xs_all in sets:
        if len(xs.uv_cv) < 6:
            print(
                f"| {xs.name} | {xs.kind}: {xs.note} (OpenCV's detector) | {len(xs.uv_cv)} | too few views |"
            )
            rows2.append((xs_all, xval(xs_all, opencv_on_lt_method, "lt", args.folds),
                          xval(xs_all, lasertherm_method, "lt", args.folds),
                          xval(xs_all, lasertherm_refined_method, "lt", args.folds)))  # fmt: skip
            continue
        cvs = xval(xs, opencv_method, "cv", args.folds)
        lts = xval(xs, lasertherm_method, "lt", args.folds)
        med, noise = fit_rms(xs)
        tr = (
            f"{cvs.truth:.3f} | {lts.truth:.3f} | {lts.truth / cvs.truth:.3f}" if xs.truth_uv else "– | – | –"
        )
        print(
            f"| {xs.name} | {xs.kind}: {xs.note} | {len(xs.uv_lt)} | {med:.3f} "
            f"| {'–' if math.isnan(noise) else f'{noise:.3f}'} "
            f"| {cvs.own:.3f} | {lts.own:.3f} | {lts.own / cvs.own:.3f} "
            f"| {cvs.same:.3f} | {lts.same:.3f} | {lts.same / cvs.same:.3f} | {tr} "
            f"| {max(cvs.per_view_own):.2f} / {max(lts.per_view_own):.2f} |",
            flush=True,
        )
        cvl = xval(xs_all, opencv_on_lt_method, "lt", args.folds)
        lta = lts if xs_all is xs else xval(xs_all, lasertherm_method, "lt", args.folds)
        ref = xval(xs_all, lasertherm_refined_method, "lt", args.folds) if xs_all.frames is not None else None
        rows2.append((xs_all, cvl, lta, ref))
    print("\n### Variants on lasertherm's detections (held-out RMS on its points; truth where simulated)\n")
    print(
        "| set | views (lasertherm found) | calibrateCamera | lasertherm | ratio "
        "| lasertherm + refinement (2 rounds) | ratio "
        "| truth: calibrateCamera | truth: lasertherm | truth: + refinement |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for xs, cvl, lts, ref in rows2:
        r_own = f"{ref.own:.3f} | {ref.own / cvl.own:.3f}" if ref else "– | –"
        t = (
            f"{cvl.truth:.3f} | {lts.truth:.3f} | {ref.truth:.3f}" if xs.truth_uv and ref else
            f"{cvl.truth:.3f} | {lts.truth:.3f} | –" if xs.truth_uv else "– | – | –"
        )  # fmt: skip
        print(
            f"| {xs.name} | {xs.note} | {cvl.own:.3f} | {lts.own:.3f} | {lts.own / cvl.own:.3f} | {r_own} "
            f"| {t} |",
            flush=True,
        )
    print()


if __name__ == "__main__":
    main()
