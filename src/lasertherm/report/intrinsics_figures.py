"""Figures of an intrinsic calibration: detected grids drawn on frames, per-view errors, coverage.

Uses matplotlib (Agg) and OpenCV; core modules never import this. Every function returns or writes PNGs.
"""

from __future__ import annotations

import io
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.calibration.intrinsics import IntrinsicsResult, ViewRecord

U8 = npt.NDArray[np.uint8]
_COLOURS = {"used": (60, 200, 60), "rejected": (40, 40, 230)}  # BGR


def draw_detection(frame8: U8, view: ViewRecord, image_size: tuple[int, int], min_side: int = 320) -> U8:
    """The view's grid drawn on its 8-bit frame (BGR, H x W x 3), upscaled so the shorter side ≥ ``min_side``.

    Points are joined in their order (so a wrongly ordered grid shows as a tangle); green = used,
    red = rejected; the first point is ringed; points left out as outliers are ringed red; the view's RMS
    error is written in the corner.
    """
    img: U8 = np.asarray(
        cv2.cvtColor(frame8, cv2.COLOR_GRAY2BGR) if frame8.ndim == 2 else frame8.copy(), dtype=np.uint8
    )
    scale_in = img.shape[1] / image_size[0]
    up = max(1, int(np.ceil(min_side / min(img.shape[:2]))))
    if up > 1:
        img = np.asarray(cv2.resize(img, None, fx=up, fy=up, interpolation=cv2.INTER_NEAREST), dtype=np.uint8)
    s = scale_in * up
    uv = (view.uv + 0.5) * s - 0.5
    colour = _COLOURS.get(view.status, (200, 200, 200))
    pts = np.rint(uv * 4).astype(np.int32)  # 2 fractional bits
    cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, colour, 1, cv2.LINE_AA, shift=2)
    r = max(2, round(1.5 * up))
    for p in pts:
        cv2.circle(img, (int(p[0]), int(p[1])), r * 4, colour, 1, cv2.LINE_AA, shift=2)
    cv2.circle(img, (int(pts[0, 0]), int(pts[0, 1])), r * 12, (0, 200, 255), 1, cv2.LINE_AA, shift=2)
    for k in view.outlier_points:
        cv2.circle(
            img, (int(pts[k, 0]), int(pts[k, 1])), r * 8, _COLOURS["rejected"], 2, cv2.LINE_AA, shift=2
        )
    label = f"{view.name}  {view.error_px:.2f} px" + ("  REJECTED" if view.status == "rejected" else "")
    cv2.putText(img, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def detections_mosaic(result: IntrinsicsResult, max_tiles: int = 12, cols: int = 4) -> U8 | None:
    """Mosaic (BGR) of up to ``max_tiles`` views with their grids: rejected views first, then used views
    spread over the set. None if the result holds no frames."""
    views = [v for v in result.views if v.index in result.frames]
    if not views:
        return None
    rejected = [v for v in views if v.status == "rejected"]
    used = [v for v in views if v.status == "used"]
    n_used = max(0, max_tiles - len(rejected))
    if len(used) > n_used:
        picks = np.linspace(0, len(used) - 1, n_used).round().astype(int).tolist() if n_used else []
        used = [used[int(i)] for i in picks]
    chosen = (rejected + used)[:max_tiles]
    tiles = [draw_detection(result.frames[v.index], v, result.image_size) for v in chosen]
    h = max(t.shape[0] for t in tiles)
    w = max(t.shape[1] for t in tiles)
    cols = min(cols, len(tiles))
    rows = int(np.ceil(len(tiles) / cols))
    canvas = np.full((rows * (h + 4), cols * (w + 4), 3), 255, np.uint8)
    for k, t in enumerate(tiles):
        r, c = divmod(k, cols)
        canvas[r * (h + 4) : r * (h + 4) + t.shape[0], c * (w + 4) : c * (w + 4) + t.shape[1]] = t
    return canvas


def _fig_png(fig: object) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")  # type: ignore[attr-defined]
    return buf.getvalue()


def per_view_errors_png(result: IntrinsicsResult) -> bytes:
    """Bar chart of the RMS reprojection error per view (used green, rejected red), PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    views = [v for v in result.views if v.status in ("used", "rejected")]
    fig, ax = plt.subplots(figsize=(max(5.0, 0.18 * len(views) + 2), 3.0))
    x = np.arange(len(views))
    errs = np.array([v.error_px for v in views])
    colours = ["#3c3" if v.status == "used" else "#e33" for v in views]
    ax.bar(x, errs, color=colours)
    ax.axhline(result.rms, color="k", lw=0.8, ls="--", label=f"overall RMS {result.rms:.3f} px")
    ax.set_xlabel("view")
    ax.set_ylabel("RMS reprojection error [px]")
    if len(views) <= 30:
        labels = [v.name if len(v.name) <= 16 else "…" + v.name[-12:] for v in views]
        ax.set_xticks(x, labels, rotation=90, fontsize=6)
    ax.set_yscale("log" if np.nanmax(errs) > 20 * np.nanmedian(errs) else "linear")
    ax.legend(fontsize=8)
    ax.set_title("per-view error (red: rejected as outlier)", fontsize=9)
    png = _fig_png(fig)
    plt.close(fig)
    return png


def coverage_png(result: IntrinsicsResult) -> bytes:
    """Coverage: grid centres over the image (marker size = board size) and the x/y/size/skew spread."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w, h = result.image_size
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(9, 3.4), gridspec_kw={"width_ratios": [1.3, 1]})
    for v in result.views:
        if v.status not in ("used", "rejected"):
            continue
        colour = "#3a3" if v.status == "used" else "#e33"
        a, b, c, d = (v.uv[i] for i in result.pattern.outer_corner_indices())
        quad = np.array([a, b, c, d, a])
        ax.plot(quad[:, 0], quad[:, 1], color=colour, lw=0.7, alpha=0.7)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_title("boards used (outer quads)", fontsize=9)
    names = ("x", "y", "size", "skew")
    used = np.array([v.coverage for v in result.views if v.status == "used"]).reshape(-1, 4)
    if used.size:
        lo, hi = used.min(axis=0), used.max(axis=0)
        bx.barh(np.arange(4), hi - lo, left=lo, color="#48c")
    bx.set_yticks(np.arange(4), names)
    bx.set_xlim(0, 1)
    bx.invert_yaxis()
    bx.set_title("coverage range of the used views (like ROS camera_calibration)", fontsize=9)
    png = _fig_png(fig)
    plt.close(fig)
    return png


def save_intrinsics_figures(result: IntrinsicsResult, out_dir: str | Path) -> list[Path]:
    """Write ``detections.png`` (if frames were kept), ``per_view_errors.png`` and ``coverage.png``."""
    from lasertherm.io.files import write_bytes_atomic

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    mosaic = detections_mosaic(result)
    if mosaic is not None:
        ok, buf = cv2.imencode(".png", mosaic)
        if ok:
            write_bytes_atomic(out / "detections.png", buf.tobytes())
            paths.append(out / "detections.png")
    write_bytes_atomic(out / "per_view_errors.png", per_view_errors_png(result))
    paths.append(out / "per_view_errors.png")
    write_bytes_atomic(out / "coverage.png", coverage_png(result))
    paths.append(out / "coverage.png")
    return paths
