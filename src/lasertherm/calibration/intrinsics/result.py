"""The intrinsic calibration's result: the camera model, σ of every parameter, and every view's fate.

:class:`IntrinsicsResult` (``camera``: K (3, 3) and D in pixels, the distortion model; RMS reprojection
error in pixels; per-parameter σ; held-out errors of the distortion models tried) and :class:`ViewRecord`
(one detected view: name, coverage parameters, status ``used`` / ``rejected`` / ``unselected`` /
``blurred``, its points (N, 2) px and residuals).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.intrinsics.config import IntrinsicsConfig, ViewStatus
from lasertherm.calibration.patterns import (
    PatternSpec,
)
from lasertherm.geometry.camera import CameraModel

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ViewRecord:
    """One detected view and what became of it.

    Attributes:
        index: frame number in the input order. name: file name or ``topic@stamp``.
        status: ``used``, ``rejected`` (reprojection outlier), ``unselected`` (coverage selection) or
            ``blurred``.
        reason: why it is not used (empty if used).
        error_px: RMS reprojection error (px) under the final model, over the inlier points of a used view
            and over all points of a rejected one (NaN if not evaluated).
        coverage: ``(x, y, size, skew)`` in [0, 1].
        sharpness: see :func:`lasertherm.calibration.patterns.board_sharpness`.
        uv: (N, 2) detected points, pixels.
        outlier_points: indices of the view's points left out as outliers (step 4 of the module doc).
    """

    index: int
    name: str
    status: ViewStatus
    reason: str
    error_px: float
    coverage: tuple[float, float, float, float]
    sharpness: float
    uv: Array = field(repr=False)
    outlier_points: tuple[int, ...] = ()


@dataclass(frozen=True)
class IntrinsicsResult:
    """The calibration and its evidence.

    Attributes:
        camera: the calibrated camera (ROS ``P = [K | 0]``, ``R = I``).
        rms: overall RMS reprojection error of the used views, px.
        sigma: standard deviation of each estimated parameter (``fx fy cx cy k1 ...``); for a fixed aspect
            ratio ``σ_fx = σ_fy · fx / fy``; NaN where OpenCV gives none (``equidistant``).
        views: every detected view (kept after de-duplication), in frame order.
        n_frames: frames read. n_found: frames with a complete grid (before de-duplication).
        image_size: ``(width, height)``. pattern, config: what was used.
        frames: 8-bit frames of the used and rejected views, by view index (for figures; may be empty).
        model_scores: held-out (cross-validated) RMS, px, of each distortion model tried (step 5; empty if
            none was chosen). model_choice: the chosen one (``plumb_bob k3=0``, ``plumb_bob``, ...).
        outlier_threshold_px: the point-outlier threshold of the last rejection round (NaN if off).
    """

    camera: CameraModel
    rms: float
    sigma: dict[str, float]
    views: list[ViewRecord]
    n_frames: int
    n_found: int
    image_size: tuple[int, int]
    pattern: PatternSpec
    config: IntrinsicsConfig
    frames: dict[int, npt.NDArray[np.uint8]] = field(default_factory=dict, repr=False)
    model_scores: dict[str, float] = field(default_factory=dict)
    model_choice: str = ""
    outlier_threshold_px: float = float("nan")

    @property
    def used(self) -> list[ViewRecord]:
        return [v for v in self.views if v.status == "used"]

    @property
    def rejected(self) -> list[ViewRecord]:
        return [v for v in self.views if v.status == "rejected"]

    def summary(self) -> str:
        """A short human report (what the CLI prints)."""
        c, s = self.camera, self.sigma
        errs = np.array([v.error_px for v in self.used])
        n_blur = sum(v.status == "blurred" for v in self.views)
        n_unsel = sum(v.status == "unselected" for v in self.views)
        lines = [
            f"frames read: {self.n_frames}, grid found: {self.n_found}, distinct views: {len(self.views)}",
            (
                f"views used: {len(self.used)}, rejected as outliers: {len(self.rejected)}, "
                f"blurred: {n_blur}, not selected (coverage): {n_unsel}"
            ),
            f"RMS reprojection error: {self.rms:.3f} px ({c.distortion_model}, {c.width}x{c.height})",
            (
                f"fx = {c.fx:.2f} ± {s['fx']:.2f}   fy = {c.fy:.2f} ± {s['fy']:.2f}   "
                f"cx = {c.cx:.2f} ± {s['cx']:.2f}   cy = {c.cy:.2f} ± {s['cy']:.2f}   (px, 1σ)"
            ),
            "D = [" + ", ".join(f"{d:.5f}" for d in c.D) + "]",
        ]
        if errs.size:
            worst = max(self.used, key=lambda v: v.error_px)
            lines.append(
                f"per-view RMS: median {np.median(errs):.3f} px, max {worst.error_px:.3f} px ({worst.name})"
            )
        n_out = sum(len(v.outlier_points) for v in self.used)
        if n_out:
            n_views = sum(bool(v.outlier_points) for v in self.used)
            lines.append(
                f"outlier points left out: {n_out} in {n_views} views (residual > "
                f"{self.outlier_threshold_px:.2f} px)"
            )
        if self.model_scores:
            tried = ", ".join(f"{k} {v:.4f} px" for k, v in self.model_scores.items())
            lines.append(f"distortion terms by held-out RMS ({tried}): {self.model_choice}")
        lines.extend(f"rejected {v.name}: {v.reason}" for v in self.rejected)
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON/YAML-able summary (numbers the report shows); NaN (not evaluated) becomes None."""
        c = self.camera
        return {
            "image_size": list(self.image_size),
            "pattern": {
                "kind": self.pattern.kind,
                "rows": self.pattern.rows,
                "cols": self.pattern.cols,
                "spacing": self.pattern.spacing,
            },
            "distortion_model": c.distortion_model,
            "K": c.K.tolist(),
            "D": c.D.tolist(),
            "rms_px": self.rms,
            "sigma": {k: _finite_or_none(v) for k, v in self.sigma.items()},
            "n_frames": self.n_frames,
            "n_found": self.n_found,
            "views": [
                {
                    "index": v.index,
                    "name": v.name,
                    "status": v.status,
                    "reason": v.reason,
                    "error_px": _finite_or_none(v.error_px),
                    "coverage": list(v.coverage),
                    "sharpness": _finite_or_none(v.sharpness),
                    "outlier_points": list(v.outlier_points),
                }
                for v in self.views
            ],
            "model_choice": self.model_choice,
            "heldout_rms_px": {k: _finite_or_none(v) for k, v in self.model_scores.items()},
        }


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None
