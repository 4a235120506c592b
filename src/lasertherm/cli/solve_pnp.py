"""``lasertherm solve-pnp``: the extrinsic calibration from hand-picked point pairs (paper §3.3.3)."""

from __future__ import annotations

import argparse
import csv
import math
import shlex
import sys
from pathlib import Path
from typing import Any

import numpy as np

from lasertherm.calibration.pnp import PnPConfig, PnPResult, solve_pnp
from lasertherm.errors import InputError
from lasertherm.io.camera_yaml import load_camera_yaml

Array = np.ndarray


def read_pairs(path: str) -> tuple[Array, Array]:
    """Read PAIRS.csv: header ``x,y,u,v`` (z = 0) or ``x,y,z,u,v``; laser metres, pixels.

    Returns ``(p_laser (N, 3), uv (N, 2))``. Blank lines and lines starting with ``#`` are skipped."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"pairs file {path!r} does not exist; check the path")
    with p.open(newline="", encoding="utf-8") as fh:
        lines = [ln for ln in fh if ln.strip() and not ln.lstrip().startswith("#")]
    reader = csv.DictReader(lines)
    header = [h.strip() for h in (reader.fieldnames or [])]
    reader.fieldnames = header
    need = ["x", "y", "u", "v"]
    missing = [c for c in need if c not in header]
    if missing:
        raise InputError(
            f"pairs file {path!r} lacks column(s) {', '.join(missing)}; it needs a header x,y,u,v or "
            f"x,y,z,u,v (columns present: {', '.join(header) or 'none'})"
        )
    cols = [*need[:2], *(["z"] if "z" in header else []), "u", "v"]
    rows: list[list[float]] = []
    for lineno, row in enumerate(reader, start=2):
        vals = []
        for c in cols:
            cell = (row.get(c) or "").strip()
            try:
                val = float(cell)
            except ValueError as err:
                raise InputError(f"{path}: row {lineno}: column {c!r} holds {cell!r}, not a number") from err
            if not math.isfinite(val):
                raise InputError(f"{path}: row {lineno}: column {c!r} is not finite")
            vals.append(val)
        rows.append(vals)
    if not rows:
        raise InputError(f"pairs file {path!r} holds no point pairs")
    a = np.asarray(rows, dtype=np.float64)
    p_laser = a[:, :3] if "z" in header else np.concatenate([a[:, :2], np.zeros((a.shape[0], 1))], axis=1)
    return np.ascontiguousarray(p_laser), np.ascontiguousarray(a[:, -2:])


def result_mapping(result: PnPResult, command_line: str, pairs: str, undistorted: bool) -> dict[str, Any]:
    """The output YAML mapping (same layout as the target method, ``method: pnp``)."""
    from lasertherm.io.extrinsics_yaml import extrinsics_to_dict

    e = result.errors_px[result.inliers]
    loo = result.loo_errors_px if result.loo_errors_px is not None else np.full(result.n_pairs, np.nan)
    residuals = {
        "unit": "px",
        "rmse_px": float(result.rmse_px),
        "median_px": float(np.median(e)),
        "max_px": float(np.max(e)),
        "sigma_px": _finite_or_none(result.sigma_px),
        "outlier_threshold_px": _finite_or_none(result.threshold_px),
        "leave_one_out_rmse_px": _finite_or_none(result.loo_rmse_px),
        "n_pairs": result.n_pairs,
        "n_inliers": result.n_inliers,
        "start": result.start,
        "per_pair_px": [float(v) for v in result.errors_px],
        "per_pair_leave_one_out_px": [_finite_or_none(v) for v in loo],
        "inlier": [bool(b) for b in result.inliers],
    }
    return extrinsics_to_dict(
        result.T_camera_laser,
        sigma=result.sigma_deg_mm,
        residuals=residuals,
        method="pnp",
        command_line=command_line,
        extra={"pairs_file": pairs, "pixels": "undistorted" if undistorted else "raw"},
    )


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def print_summary(result: PnPResult, p_laser: Array, uv: Array, quiet: bool = False) -> None:
    """The per-pair table (error, leave-one-out error, inlier) and the fit's numbers, on stdout."""
    loo = result.loo_errors_px if result.loo_errors_px is not None else np.full(result.n_pairs, np.nan)
    if not quiet:
        print("   row        x        y        z          u          v   error_px     loo_px")
        for i in range(result.n_pairs):
            flag = "" if result.inliers[i] else "  outlier"
            print(
                f"  {i + 1:4d} {p_laser[i, 0]:8.3f} {p_laser[i, 1]:8.3f} {p_laser[i, 2]:8.3f} "
                f"{uv[i, 0]:10.2f} {uv[i, 1]:10.2f} {result.errors_px[i]:10.3f} {loo[i]:10.3f}{flag}"
            )
    print(
        f"solve-pnp: {result.n_inliers}/{result.n_pairs} pairs inliers (start: {result.start}), reprojection "
        f"RMSE {result.rmse_px:.3f} px (max {np.max(result.errors_px[result.inliers]):.3f} px), "
        f"residual scale sigma {result.sigma_px:.3f} px per axis, leave-one-out RMSE "
        f"{result.loo_rmse_px:.3f} px"
    )
    rvec, tvec = result.T_camera_laser.as_rvec_tvec()
    print(f"  rvec {np.array2string(rvec, precision=5)}  tvec {np.array2string(tvec, precision=4)} m")
    print(
        f"  sigma: rotation {result.sigma_rotation_deg:.3f} deg, translation "
        f"{1000 * result.sigma_translation_m:.1f} mm"
    )
    outliers = np.flatnonzero(~result.inliers)
    if outliers.size:
        print(
            f"  outlier rows (data row numbers from 1; error above {result.threshold_px:.3g} px): "
            f"{', '.join(str(i + 1) for i in outliers)}"
        )


def run(args: argparse.Namespace) -> int:
    from lasertherm.io.extrinsics_yaml import save_extrinsics, static_transform_publisher_line

    camera = load_camera_yaml(args.camera)
    p_laser, uv = read_pairs(args.pairs)
    result = solve_pnp(
        p_laser, uv, camera, undistorted=args.undistorted, config=PnPConfig(outlier_px=args.outlier_px)
    )
    cmd = "lasertherm " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    save_extrinsics(args.output, result_mapping(result, cmd, args.pairs, args.undistorted))
    print_summary(result, p_laser, uv, quiet=args.quiet)
    print(f"wrote {args.output}")
    print(static_transform_publisher_line(result.T_camera_laser))
    return 0


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p: argparse.ArgumentParser = sub.add_parser(
        "solve-pnp",
        help="extrinsic calibration from laser point / pixel pairs (robust PnP)",
        description=(
            "T_camera_laser from PAIRS.csv (columns x,y,u,v with z = 0, or x,y,z,u,v; laser metres, "
            "pixels raw unless --undistorted): all-points start (IPPE for the scan plane), robust "
            "Levenberg-Marquardt with the residuals' own scale, least squares over the pairs that agree; "
            "prints every pair's error and leave-one-out error."
        ),
    )
    p.add_argument("pairs", metavar="PAIRS.csv")
    p.add_argument("--camera", required=True, metavar="camera.yaml", help="camera intrinsics (ROS YAML)")
    p.add_argument("-o", "--output", required=True, metavar="extrinsics.yaml")
    p.add_argument("--undistorted", action="store_true", help="pixels are undistorted (pinhole with K)")
    p.add_argument(
        "--outlier-px",
        "--ransac-px",
        dest="outlier_px",
        type=_positive_float,
        default=None,
        metavar="PX",
        help="fixed outlier threshold in pixels (default: from the residuals' scale)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no per-pair table")
    p.set_defaults(func=run)
    return p


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from err
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive finite number of pixels, got {text!r}")
    return v
