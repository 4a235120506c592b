"""Figures of the demo report that no other report module provides (PNG bytes, matplotlib Agg).

The per-command figures come from their own modules (``intrinsics_figures``, ``extrinsics_figures``,
``overlay``, ``agreement_plot``, written by the commands' ``--report`` / ``--overlay-dir`` / ``--plot``
options). This module draws what only the demo knows: the calibration error of both extrinsic methods
against the simulator's truth, the nearest-person range over time (truth against fused; in clear air and at
each smoke density), and the time spent per stage. Every function returns the PNG file content as ``bytes``.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt
from matplotlib.figure import Figure

#: Colours shared by the demo figures (target method, NoIR method, truth, measured).
COLOURS = {"target": "#d9480f", "noir": "#1c7ed6", "truth": "#343a40", "measured": "#d9480f"}
STATUS_COLOURS = {"ok": "#2b8a3e", "failed": "#c92a2a", "missing": "#adb5bd", "skipped": "#ced4da"}


def figure_png(fig: Figure, dpi: int = 110) -> bytes:
    """Render ``fig`` to PNG bytes and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return buf.getvalue()


def image_png(image: npt.NDArray[np.generic]) -> bytes:
    """PNG bytes of an (H, W) or (H, W, 3) BGR uint8 image (OpenCV's order)."""
    import cv2

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(image))
    if not ok:
        raise ValueError("image could not be encoded as PNG")
    return bytes(buf.tobytes())


@dataclass(frozen=True)
class MethodError:
    """Error of one extrinsic calibration against the truth.

    Attributes:
        method: method name (``target``, ``noir``).
        rotation_deg: angle of ``R_est^T R_true``, degrees.
        translation_mm: ``|t_est - t_true|``, millimetres.
        rotation_goal_deg, translation_goal_mm: the acceptance goal drawn as a tick (None: none).
    """

    method: str
    rotation_deg: float
    translation_mm: float
    rotation_goal_deg: float | None = None
    translation_goal_mm: float | None = None


def calibration_error_chart(errors: Sequence[MethodError]) -> bytes:
    """Two bar panels (rotation error in °, translation error in mm), one bar per method, goals marked."""
    fig, axes = plt.subplots(1, 2, figsize=(7.6, 3.0), dpi=110)
    names = [e.method for e in errors]
    x = np.arange(len(errors))
    colours = [COLOURS.get(n, "#868e96") for n in names]
    panels = (
        ("rotation error [°]", [e.rotation_deg for e in errors], [e.rotation_goal_deg for e in errors]),
        (
            "translation error [mm]",
            [e.translation_mm for e in errors],
            [e.translation_goal_mm for e in errors],
        ),
    )
    for ax, (label, values, goals) in zip(axes, panels, strict=True):
        bars = ax.bar(x, values, color=colours, width=0.55)
        for xi, g in zip(x, goals, strict=True):
            if g is not None:
                ax.hlines(g, xi - 0.38, xi + 0.38, colors="#212529", linestyles="--", lw=1.2)
                ax.text(xi + 0.4, g, "goal", va="center", fontsize=7.5, color="#495057")
        top = max([*values, *[g for g in goals if g is not None], 1e-9])
        for b, v in zip(bars, values, strict=True):
            ax.text(
                b.get_x() + b.get_width() / 2,
                v + 0.02 * top,
                f"{v:.3g}",
                ha="center",
                va="bottom",
                fontsize=8.5,
            )
        ax.set_xticks(x, names)
        ax.set_ylim(0, top * 1.25)
        ax.set_title(label, fontsize=10)
        ax.grid(axis="y", alpha=0.25)
        ax.spines[["top", "right"]].set_visible(False)
    fig.suptitle("Extrinsic calibration error against the simulator's truth", fontsize=10.5)
    fig.tight_layout()
    return figure_png(fig)


def range_timeline_chart(
    t_s: npt.ArrayLike,
    truth_m: npt.ArrayLike,
    measured_m: npt.ArrayLike,
    blind_zone_m: float | None = None,
) -> bytes:
    """Nearest-person range over time: truth (line) and fused (dots), missed frames as crosses; below, the
    difference fused − truth in cm.

    ``t_s`` (N,) seconds since the first frame; ``truth_m`` / ``measured_m`` (N,) metres, NaN where there is
    no person in view / none detected.
    """
    t = np.asarray(t_s, dtype=np.float64)
    tr = np.asarray(truth_m, dtype=np.float64)
    me = np.asarray(measured_m, dtype=np.float64)
    fig, (ax, ax_err) = plt.subplots(
        2, 1, figsize=(7.6, 4.2), dpi=110, sharex=True, gridspec_kw={"height_ratios": [3, 1.2]}
    )
    ax.plot(t, tr, color=COLOURS["truth"], lw=1.3, label="truth (nearest person)")
    ax.scatter(t, me, s=8, color=COLOURS["measured"], zorder=3, label="fused (nearest person)")
    missed = np.isfinite(tr) & ~np.isfinite(me)
    if np.any(missed):
        ax.scatter(t[missed], tr[missed], marker="x", s=18, color="#c92a2a", zorder=4, label="missed")
    if blind_zone_m is not None and np.isfinite(blind_zone_m):
        ax.axhspan(0, blind_zone_m, color="#868e96", alpha=0.15, lw=0, label="blind zone")
    ax.set_ylabel("range [m]")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8, loc="best", frameon=False)
    both = np.isfinite(tr) & np.isfinite(me)
    ax_err.axhline(0.0, color="#343a40", lw=0.8)
    ax_err.scatter(t[both], 100.0 * (me[both] - tr[both]), s=6, color=COLOURS["measured"])
    ax_err.set_ylabel("fused − truth\n[cm]", fontsize=8.5)
    ax_err.set_xlabel("time [s]")
    for a in (ax, ax_err):
        a.grid(alpha=0.25)
        a.spines[["top", "right"]].set_visible(False)
    fig.tight_layout()
    return figure_png(fig)


def stage_timings_chart(names: Sequence[str], seconds: Sequence[float], statuses: Sequence[str]) -> bytes:
    """Horizontal bars of the wall time per stage, coloured by status (ok / failed / missing / skipped)."""
    n = len(names)
    fig, ax = plt.subplots(figsize=(7.6, 0.34 * n + 0.9), dpi=110)
    y = np.arange(n)[::-1]
    colours = [STATUS_COLOURS.get(s, "#868e96") for s in statuses]
    ax.barh(y, seconds, color=colours, height=0.6)
    top = max([*seconds, 1e-9])
    for yi, s, st in zip(y, seconds, statuses, strict=True):
        label = f"{s:.1f} s" if st == "ok" else f"{s:.1f} s · {st}"
        ax.text(s + 0.01 * top, yi, label, va="center", fontsize=8)
    ax.set_yticks(y, names, fontsize=8.5)
    ax.set_xlim(0, top * 1.22)
    ax.set_xlabel("wall time [s]")
    ax.grid(axis="x", alpha=0.25)
    ax.spines[["top", "right"]].set_visible(False)
    fig.tight_layout()
    return figure_png(fig)


def compact_image(data: bytes, max_bytes: int = 1_000_000, quality: int = 88) -> bytes:
    """``data`` (PNG) unchanged if it has at most ``max_bytes``, else re-encoded as JPEG (``quality``).

    For embedding big photo-like figures (mosaics of camera frames compress badly as PNG) in a page.
    """
    if len(data) <= max_bytes:
        return data
    import cv2

    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        return data
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    return bytes(buf.tobytes()) if ok and len(buf) < len(data) else data


def smoke_range_chart(series: Mapping[str, Sequence[Mapping[str, object]]]) -> bytes:
    """The nearest standing person's range over time, one panel per smoke density.

    ``series``: density name -> frames, each a mapping with ``t_s`` (s since the first frame),
    ``truth_range_m`` (NaN: no person in view), ``range_m`` (the range reported for that person, NaN: none
    or no range), ``body_echoes`` (the share of the scan's beams on the person returning from the body; NaN
    without a person) and ``visibility_m``. Truth as a line, reported ranges as dots, frames with the person
    in view but no range as open circles at the truth, frames without an echo from the body as a grey band;
    the visibility on the right axis.
    """
    names = list(series)
    fig, axes = plt.subplots(
        1,
        max(len(names), 1),
        figsize=(3.0 * max(len(names), 1) + 1.2, 3.0),
        dpi=110,
        sharey=True,
        squeeze=False,
    )
    for ax, name in zip(axes[0], names, strict=False):
        fr = series[name]
        t = np.array([float(str(f["t_s"])) for f in fr])
        tr = np.array([float(str(f["truth_range_m"])) for f in fr])
        me = np.array([float(str(f["range_m"])) for f in fr])
        vis = np.array([float(str(f["visibility_m"])) for f in fr])
        blind = np.array([float(str(f.get("body_echoes", "nan"))) == 0.0 for f in fr])
        dt = float(np.median(np.diff(t))) if t.size > 1 else 0.1
        for tk in t[blind]:
            ax.axvspan(tk - dt / 2, tk + dt / 2, color="#adb5bd", alpha=0.35, lw=0)
        ax.plot(t, tr, color=COLOURS["truth"], lw=1.3, label="truth")
        ax.scatter(t, me, s=12, color=COLOURS["measured"], zorder=3, label="fused range")
        none = np.isfinite(tr) & ~np.isfinite(me)
        if np.any(none):
            ax.scatter(
                t[none], tr[none], s=22, facecolors="none", edgecolors="#1c7ed6", zorder=4, label="no range"
            )
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax2 = ax.twinx()
        ax2.plot(t, vis, color="#2b8a3e", lw=0.9, ls="--", label="visibility")
        ax2.set_ylim(bottom=0, top=max(12.0, float(np.nanmax(vis)) * 1.1) if vis.size else 12.0)
        ax2.tick_params(labelsize=7, colors="#2b8a3e")
        if name == names[-1]:
            ax2.set_ylabel("visibility [m]", color="#2b8a3e", fontsize=8)
        if name == names[0]:
            h1, l1 = ax.get_legend_handles_labels()
            h2, l2 = ax2.get_legend_handles_labels()
            ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper left", frameon=False)
    axes[0][0].set_ylabel("range [m]")
    fig.tight_layout()
    return figure_png(fig)
