"""solve_pnp on families of hand-picked pair sets: the least-squares optimum when there are no outliers,
gross outliers found, invariance to the image scale, units and implausible residuals refused.

Data: SIMULATED (lasertherm.sim.pnp_pairs: a pinhole camera a few cm above the scan plane, 12-40 pairs on
2-4 ranges, so the pixels crowd into a few nearly collinear rows; 2-13 px RMS clicking noise, whole-pixel
clicks; images 640x480 to 3600x2400; mismatched pairs and mouse slips as outliers). The reference is an
independent Levenberg-Marquardt fit (scipy least_squares over Rodrigues rvec, t from the truth).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import least_squares

from lasertherm.calibration.pnp import PnPConfig, project_pixels, ransac_pose, solve_pnp, validate_pairs
from lasertherm.cli.main import main
from lasertherm.errors import CalibrationError, InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.camera_yaml import save_camera_yaml
from lasertherm.sim.pnp_pairs import PairSet, pair_set

FAMILIES = {
    "640x480 2px 3 rows": {"noise_rms_px": 2.0, "rows": 3},
    "640x480 6px 2 rows 16 pairs": {"noise_rms_px": 6.0, "rows": 2, "n": 16},
    "640x480 13px 40 pairs": {"noise_rms_px": 13.0, "rows": 4, "n": 40, "height_m": 0.25},
    "1280x960 5px camera 5 cm above the plane": {
        "width": 1280,
        "height": 960,
        "noise_rms_px": 5.0,
        "height_m": 0.05,
    },
    "3600x2400 13px 12 pairs": {"width": 3600, "height": 2400, "noise_rms_px": 13.0, "n": 12},
}


def least_squares_fit(s: PairSet, mask: np.ndarray) -> RigidTransform:
    """Independent LM over the pairs in ``mask`` (Rodrigues parameters, started from the truth)."""
    P, UV = s.p_laser[mask], s.uv[mask]
    r0, t0 = s.T_camera_laser.as_rvec_tvec()

    def fun(x: np.ndarray) -> np.ndarray:
        return (project_pixels(s.camera, RigidTransform.from_rvec_tvec(x[:3], x[3:]), P, True) - UV).ravel()

    sol = least_squares(fun, np.concatenate([r0, t0]), method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return RigidTransform.from_rvec_tvec(sol.x[:3], sol.x[3:])


def assert_same_pose(a: RigidTransform, b: RigidTransform, tol: float = 1e-6) -> None:
    assert a.rotation_angle_to(b) < tol  # radians
    assert a.translation_distance_to(b) < tol  # metres


@pytest.mark.parametrize("family", list(FAMILIES))
def test_without_outliers_the_result_is_the_least_squares_optimum(family: str) -> None:
    for seed in range(2):
        s = pair_set(seed=seed, **FAMILIES[family])  # type: ignore[arg-type]
        res = solve_pnp(s.p_laser, s.uv, s.camera, undistorted=True)
        assert res.inliers.all(), f"seed {seed}: good pairs dropped: {np.flatnonzero(~res.inliers)}"
        assert_same_pose(res.T_camera_laser, least_squares_fit(s, np.ones(len(s.uv), bool)))
        # the printed numbers: per-pair errors, scale, leave-one-out errors at least as large
        assert res.loo_errors_px is not None
        assert np.all(res.loo_errors_px >= res.errors_px - 1e-9)
        rms_axis = FAMILIES[family]["noise_rms_px"] / np.sqrt(2)
        assert 0.5 * rms_axis < res.sigma_px < 1.6 * rms_axis


@pytest.mark.parametrize(("fraction", "seed"), [(0.1, 0), (0.2, 1), (0.3, 2), (0.3, 3)])
def test_gross_outliers_are_found(fraction: float, seed: int) -> None:
    """Mismatched pairs and mouse slips (10-30 %): exactly those are dropped, and the pose is the
    least-squares fit of the good pairs."""
    s = pair_set(width=1280, height=960, noise_rms_px=4.0, n=40, outlier_fraction=fraction, seed=seed)
    res = solve_pnp(s.p_laser, s.uv, s.camera, undistorted=True)
    np.testing.assert_array_equal(~res.inliers, s.outlier)
    assert_same_pose(res.T_camera_laser, least_squares_fit(s, ~s.outlier))


@pytest.mark.parametrize("fraction", [0.0, 0.2])
def test_the_same_set_in_a_4x_larger_image_gives_the_same_pose(fraction: float) -> None:
    s = pair_set(noise_rms_px=5.0, n=30, outlier_fraction=fraction, seed=7)
    big = CameraModel(4 * s.camera.width, 4 * s.camera.height, np.diag([4.0, 4.0, 1.0]) @ s.camera.K)
    a = solve_pnp(s.p_laser, s.uv, s.camera, undistorted=True)
    b = solve_pnp(s.p_laser, 4 * s.uv, big, undistorted=True)
    np.testing.assert_array_equal(a.inliers, b.inliers)
    assert_same_pose(a.T_camera_laser, b.T_camera_laser, 1e-8)
    assert b.rmse_px == pytest.approx(4 * a.rmse_px, rel=1e-6)


def test_ransac_fallback_finds_the_pose_of_the_majority() -> None:
    s = pair_set(noise_rms_px=2.0, n=30, outlier_fraction=0.35, seed=4)
    T = ransac_pose(validate_pairs(s.p_laser, s.uv, s.camera, True), PnPConfig())
    assert T is not None
    assert np.rad2deg(T.rotation_angle_to(s.T_camera_laser)) < 2.0


def test_pairs_in_millimetres_are_refused_with_the_fix(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Issue 17: the same pairs in mm used to give t = (-11.3, 160, -8.5) m with σ 0.003 mm."""
    s = pair_set(noise_rms_px=2.0, seed=1)
    with pytest.raises(InputError, match=r"millimetres; divide x, y \(and z\) by 1000"):
        solve_pnp(1000 * s.p_laser, s.uv, s.camera, undistorted=True)
    save_camera_yaml(s.camera, tmp_path / "cam.yaml")
    rows = "\n".join(
        f"{1000 * p[0]:.1f},{1000 * p[1]:.1f},{q[0]:.0f},{q[1]:.0f}"
        for p, q in zip(s.p_laser, s.uv, strict=True)
    )
    (tmp_path / "mm.csv").write_text("x,y,u,v\n" + rows + "\n")
    out = tmp_path / "e.yaml"
    argv = ["solve-pnp", str(tmp_path / "mm.csv"), "--camera", str(tmp_path / "cam.yaml"), "--undistorted"]
    assert main([*argv, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "millimetres" in err and "\n" not in err and not out.exists()
    with pytest.raises(InputError, match="normalised coordinates"):
        solve_pnp(s.p_laser, (s.uv - s.camera.K[:2, 2]) / s.camera.fx, s.camera, undistorted=True)


def test_implausible_residuals_are_refused_naming_the_pairs() -> None:
    """Pixels that belong to no pose (the pixels of another set): refused, naming the worst rows."""
    s = pair_set(noise_rms_px=2.0, n=20, seed=2)
    rng = np.random.default_rng(0)
    junk = rng.uniform([0, 0], [640, 480], s.uv.shape)
    with pytest.raises(CalibrationError, match=r"rows \d+ \("):
        solve_pnp(s.p_laser, junk, s.camera, undistorted=True)


def test_cli_prints_the_per_pair_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    s = pair_set(noise_rms_px=3.0, n=20, outlier_fraction=0.1, seed=5)
    save_camera_yaml(s.camera, tmp_path / "cam.yaml")
    rows = "\n".join(
        f"{p[0]!r},{p[1]!r},{q[0]!r},{q[1]!r}" for p, q in zip(s.p_laser.tolist(), s.uv.tolist(), strict=True)
    )
    (tmp_path / "p.csv").write_text("x,y,u,v\n" + rows + "\n")
    argv = ["solve-pnp", str(tmp_path / "p.csv"), "--camera", str(tmp_path / "cam.yaml"), "--undistorted"]
    assert main([*argv, "-o", str(tmp_path / "e.yaml")]) == 0
    out = capsys.readouterr().out
    assert out.count("  outlier\n") == 2 and "leave-one-out RMSE" in out and "sigma" in out
    bad = [str(i + 1) for i in np.flatnonzero(s.outlier)]
    assert "outlier rows (data row numbers from 1; error above" in out and ", ".join(bad) in out
