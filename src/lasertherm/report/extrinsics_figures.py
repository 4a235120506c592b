"""Figures of an extrinsic calibration: the scan with the fitted V per pose, residual histograms.

Plotting only (matplotlib, Agg); the calibration core never imports this module.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from lasertherm.calibration.extrinsics import ExtrinsicsResult
from lasertherm.calibration.target import Target
from lasertherm.geometry.camera import CameraModel
from lasertherm.io.files import atomic_write


def write_extrinsics_figures(
    result: ExtrinsicsResult, camera: CameraModel, target: Target, out_dir: Path
) -> list[Path]:
    """Write ``scan_fits.png`` (per pose: wing points, fitted lines, apex, end points, laser frame) and
    ``residuals.png`` (histograms of the normalised residuals by kind). Returns the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    n = len(result.pose_data)
    cols = min(4, max(n, 1))
    rows = max(1, int(np.ceil(n / cols)))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.0 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.set_visible(False)
    for i, pd in enumerate(result.pose_data):
        ax = axes.ravel()[i]
        ax.set_visible(True)
        v = pd.v
        for w, colour in zip(v.wings, ("tab:blue", "tab:orange"), strict=True):
            p = w.points_laser
            ax.plot(p[:, 1], p[:, 0], ".", ms=2, color=colour)
            seg = np.stack([v.apex_laser[:2], w.end_laser[:2]])
            ax.plot(seg[:, 1], seg[:, 0], "-", lw=0.8, color="k")
            ax.plot(w.end_laser[1], w.end_laser[0], "o", mfc="none", color="tab:red", ms=5)
        ax.plot(v.apex_laser[1], v.apex_laser[0], "x", color="tab:red", ms=6)
        ax.set_title(f"{pd.label}: {np.rad2deg(v.opening_angle):.1f}°", fontsize=8)
        ax.set_xlabel("y laser (m)", fontsize=7)
        ax.set_ylabel("x laser (m)", fontsize=7)
        ax.invert_xaxis()
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=6)
    fig.tight_layout()
    p1 = out_dir / "scan_fits.png"
    with atomic_write(p1, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
    paths.append(p1)
    titles = {
        "plane": "laser point to plane (σ units)",
        "end": "scan end to edge (σ units)",
        "edge": "image edge point (σ units)",
        "pnp_px": "PnP reprojection error (px)",
    }
    kinds = [k for k in titles if any(np.size(r.get(k, ())) for r in result.pose_residuals)]
    fig, axes2 = plt.subplots(1, max(len(kinds), 1), figsize=(3.4 * max(len(kinds), 1), 3), squeeze=False)
    if not kinds:
        axes2[0, 0].text(0.5, 0.5, "no residuals", ha="center", va="center")
        axes2[0, 0].set_axis_off()
    for ax, kind in zip(axes2[0], kinds, strict=False):
        vals = np.concatenate([np.asarray(r.get(kind, ()), dtype=np.float64) for r in result.pose_residuals])
        ax.hist(vals, bins=40, color="tab:gray")
        ax.set_title(titles[kind], fontsize=9)
    fig.tight_layout()
    p2 = out_dir / "residuals.png"
    with atomic_write(p2, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)
    paths.append(p2)
    return paths
