"""solve-pnp on families of hand-picked pair sets (lasertherm.sim.pnp_pairs): does it give the least-squares
answer the authors of such sets publish, and does it find gross mistakes?

For each family (image size, clicking noise, rows of points, camera height, outlier fraction) and seed:

- reference: an independent Levenberg–Marquardt fit (scipy ``least_squares`` over Rodrigues rvec, t,
  started from the truth) over the good pairs — what a set's authors publish as their answer;
- ``solve_pnp`` (undistorted pixels) on all pairs; ``cv2.solvePnP`` (iterative, all pairs) and
  ``cv2.solvePnPRansac`` (3 px, then LM on its inliers; the previous solve-pnp) for comparison.

A set counts as *matched* when the pose is within 0.2° and 1 cm of the reference, or its RMSE over the good
pairs is not above the reference's (+1e-9 px). Outliers: found = injected ones flagged; false = good pairs
flagged. Refused sets count as not matched. 3σ: sets whose error against the truth is within 3 σ (σ the
root-sum-square rotation and translation σ the result reports). ms: CPU time of solve_pnp.

    .venv/bin/python benchmarks/pnp_pairs.py [--seeds 20]
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np
from scipy.optimize import least_squares

from lasertherm.calibration.pnp import project_pixels, solve_pnp
from lasertherm.errors import LaserthermError
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sim.pnp_pairs import PairSet, pair_set

FAMILIES = [
    # name, pair_set keyword arguments
    ("640x480 2px 3 rows", {"noise_rms_px": 2.0, "rows": 3}),
    ("640x480 6px 2 rows", {"noise_rms_px": 6.0, "rows": 2, "n": 16}),
    ("640x480 13px 4 rows", {"noise_rms_px": 13.0, "rows": 4, "n": 40, "height_m": 0.25}),
    ("1280x960 5px h=5cm", {"width": 1280, "height": 960, "noise_rms_px": 5.0, "height_m": 0.05}),
    ("3600x2400 9px 3 rows", {"width": 3600, "height": 2400, "noise_rms_px": 9.0, "n": 30}),
    ("3600x2400 13px 12 pairs", {"width": 3600, "height": 2400, "noise_rms_px": 13.0, "n": 12, "rows": 3}),
    ("640x480 4px t4 tails", {"noise_rms_px": 4.0, "n": 28, "heavy_tails": True}),
    (
        "3600x2400 13px t4 tails",
        {"width": 3600, "height": 2400, "noise_rms_px": 13.0, "n": 20, "heavy_tails": True},
    ),
    ("640x480 3px 10% out", {"noise_rms_px": 3.0, "n": 30, "outlier_fraction": 0.1}),
    ("640x480 3px 20% out", {"noise_rms_px": 3.0, "n": 30, "outlier_fraction": 0.2}),
    (
        "1280x960 5px 30% out",
        {"width": 1280, "height": 960, "noise_rms_px": 5.0, "n": 40, "outlier_fraction": 0.3},
    ),
]


def reference_fit(s: PairSet) -> RigidTransform:
    """Independent LM over the good pairs, from the truth."""
    good = ~s.outlier
    P, UV = s.p_laser[good], s.uv[good]
    r0, t0 = s.T_camera_laser.as_rvec_tvec()

    def fun(x: np.ndarray) -> np.ndarray:
        T = RigidTransform.from_rvec_tvec(x[:3], x[3:])
        return (project_pixels(s.camera, T, P, True) - UV).ravel()

    sol = least_squares(fun, np.concatenate([r0, t0]), method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return RigidTransform.from_rvec_tvec(sol.x[:3], sol.x[3:])


def rmse(s: PairSet, T: RigidTransform) -> float:
    e = project_pixels(s.camera, T, s.p_laser[~s.outlier], True) - s.uv[~s.outlier]
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


def opencv(s: PairSet, ransac: bool) -> RigidTransform | None:
    K = np.asarray(s.camera.K, dtype=np.float64)
    obj, img = s.p_laser.reshape(-1, 1, 3), s.uv.reshape(-1, 1, 2)
    try:
        if ransac:
            ok, r, t, inl = cv2.solvePnPRansac(obj, img, K, None, reprojectionError=3.0, iterationsCount=2000)
            if not ok or inl is None or len(inl) < 4:
                return None
            i = inl.ravel()
            r, t = cv2.solvePnPRefineLM(obj[i], img[i], K, None, r, t)
        else:
            ok, r, t = cv2.solvePnP(obj, img, K, None, flags=cv2.SOLVEPNP_ITERATIVE)
            if not ok:
                return None
    except cv2.error:
        return None
    return RigidTransform.from_rvec_tvec(np.ravel(r), np.ravel(t))


def matched(s: PairSet, T: RigidTransform | None, ref: RigidTransform) -> tuple[bool, float, float]:
    if T is None:
        return False, float("nan"), float("nan")
    deg = float(np.rad2deg(T.rotation_angle_to(ref)))
    cm = 100 * T.translation_distance_to(ref)
    return (deg <= 0.2 and cm <= 1.0) or rmse(s, T) <= rmse(s, ref) + 1e-9, deg, cm


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    args = ap.parse_args()
    print(
        f"{'family':26s} {'sets':>4s} | {'solve-pnp':>9s} {'max dev':>14s} {'refused':>7s} {'out found':>9s} "
        f"{'false':>5s} {'3σ':>5s} {'ms':>5s} | {'solvePnP':>8s} | {'RANSAC 3px':>10s}"
    )
    for name, kw in FAMILIES:
        m_ours = m_it = m_rs = refused = found = injected = false = covered = 0
        worst_deg = worst_cm = 0.0
        t_total = 0.0
        for seed in range(args.seeds):
            s = pair_set(seed=seed, **kw)  # type: ignore[arg-type]
            ref = reference_fit(s)
            t0 = time.process_time()
            try:
                res = solve_pnp(s.p_laser, s.uv, s.camera, undistorted=True)
                T: RigidTransform | None = res.T_camera_laser
                out = ~res.inliers
                d_rot = np.rad2deg(res.T_camera_laser.rotation_angle_to(s.T_camera_laser))
                d_t = res.T_camera_laser.translation_distance_to(s.T_camera_laser)
                covered += d_rot <= 3 * res.sigma_rotation_deg and d_t <= 3 * res.sigma_translation_m
            except LaserthermError:
                T, out = None, np.zeros(len(s.uv), dtype=bool)
                refused += 1
            t_total += time.process_time() - t0
            ok, deg, cm = matched(s, T, ref)
            m_ours += ok
            if T is not None and not ok:
                worst_deg, worst_cm = max(worst_deg, deg), max(worst_cm, cm)
            found += int(np.count_nonzero(out & s.outlier))
            injected += int(np.count_nonzero(s.outlier))
            false += int(np.count_nonzero(out & ~s.outlier))
            m_it += matched(s, opencv(s, False), ref)[0]
            m_rs += matched(s, opencv(s, True), ref)[0]
        n = args.seeds
        dev = f"{worst_deg:.2f}°/{worst_cm:.1f}cm" if worst_deg or worst_cm else "-"
        print(
            f"{name:26s} {n:4d} | {m_ours:4d}/{n:<4d} {dev:>14s} {refused:7d} {found:4d}/{injected:<4d} "
            f"{false:5d} {covered:5d} {1000 * t_total / n:5.0f} | {m_it:3d}/{n:<4d} | {m_rs:5d}/{n:<4d}"
        )


if __name__ == "__main__":
    main()
