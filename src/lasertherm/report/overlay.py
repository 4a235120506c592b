"""Overlay pictures like the paper's Figures 8–10: the thermal image with the fused scan and person labels.

The thermal frame is drawn with a colour map (``cv2.applyColorMap``, INFERNO, scaled to the frame's 1st to
99.95th temperature percentile or a fixed range), upscaled for legibility. Every in-view beam is a dot at its
projected pixel, coloured by range (TURBO, 0 to ``range_max_m``). Each person gets a box around its beams and
a label ``33.8 °C · 3.02 m  #1`` (``no range`` and a cyan box on its image region when the laser gave none),
and its bearing extent in the thermal image is a bracket along the picture's bottom edge; the paper's hottest
target is marked with a cross; ``SMOKE n %`` in the header is the frame's smoke indicator. Colour bars for
temperature and range, and a header line with the stamp and the blind zone, complete the picture.

OpenCV's Hershey fonts are ASCII only, so the degree sign and the middle dot are drawn as small circles.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.fusion.persons import PersonDetection
from lasertherm.fusion.pipeline import FusionResult
from lasertherm.fusion.thermal_persons import ThermalBlob
from lasertherm.sensors import ThermalFrame

U8Image = npt.NDArray[np.uint8]

_FONT = cv2.FONT_HERSHEY_SIMPLEX
DEG = "\u00b0"
DOT = "\u00b7"


def _text_tokens(text: str) -> list[str]:
    """Split text into ASCII runs and the special glyphs ``°`` and ``·``."""
    tokens: list[str] = []
    buf = ""
    for ch in text:
        if ch in (DEG, DOT):
            if buf:
                tokens.append(buf)
                buf = ""
            tokens.append(ch)
        else:
            buf += ch if ord(ch) < 128 else "?"
    if buf:
        tokens.append(buf)
    return tokens


def text_size(text: str, scale: float, thickness: int = 1) -> tuple[int, int]:
    """(width, height) in pixels of :func:`put_text`'s rendering of ``text``."""
    w = 0
    (_, h), _ = cv2.getTextSize("0", _FONT, scale, thickness)
    for tok in _text_tokens(text):
        if tok in (DEG, DOT):
            w += max(3, round(h * 0.45))
        else:
            w += cv2.getTextSize(tok, _FONT, scale, thickness)[0][0]
    return w, h


def put_text(
    img: U8Image,
    text: str,
    org: tuple[int, int],
    scale: float,
    color: tuple[int, int, int],
    thickness: int = 1,
    outline: tuple[int, int, int] | None = (0, 0, 0),
) -> None:
    """``cv2.putText`` that also draws ``°`` and ``·`` (as circles); ``org`` is the bottom-left corner."""
    (_, h), _ = cv2.getTextSize("0", _FONT, scale, thickness)
    passes = [(outline, thickness + 2)] if outline is not None else []
    passes.append((color, thickness))
    for col, th in passes:
        x, y = org
        for tok in _text_tokens(text):
            if tok == DEG:
                adv = max(3, round(h * 0.45))
                rad = max(1, round(h * 0.16))
                cv2.circle(img, (x + adv // 2, y - h + rad), rad, col, max(1, th), cv2.LINE_AA)
                x += adv
            elif tok == DOT:
                adv = max(3, round(h * 0.45))
                rad = max(1, round(h * 0.1))
                cv2.circle(
                    img, (x + adv // 2, y - h // 2), rad, col, -1 if th <= thickness else th, cv2.LINE_AA
                )
                x += adv
            else:
                cv2.putText(img, tok, (x, y), _FONT, scale, col, th, cv2.LINE_AA)
                x += cv2.getTextSize(tok, _FONT, scale, thickness)[0][0]


def colorize_thermal(
    temperature_c: npt.NDArray[np.float32], t_range: tuple[float, float] | None = None
) -> tuple[U8Image, tuple[float, float]]:
    """BGR image (H, W, 3) of a temperature image with the INFERNO map, and the (lo, hi) °C used."""
    t = np.asarray(temperature_c, dtype=np.float32)
    finite = t[np.isfinite(t)]
    if t_range is None:
        if finite.size:
            lo, hi = (float(v) for v in np.percentile(finite, [1.0, 99.95]))
        else:
            lo, hi = 15.0, 40.0
        hi = max(hi, lo + 5.0)
    else:
        lo, hi = t_range
    norm = np.clip((np.nan_to_num(t, nan=lo) - lo) / (hi - lo), 0.0, 1.0)
    gray = (norm * 255.0 + 0.5).astype(np.uint8)
    return np.asarray(cv2.applyColorMap(gray, cv2.COLORMAP_INFERNO), dtype=np.uint8), (lo, hi)


def _range_colors(r: npt.NDArray[np.float64], r_max: float) -> U8Image:
    g = ((0.12 + 0.88 * np.clip(r / r_max, 0.0, 1.0)) * 255.0 + 0.5).astype(np.uint8).reshape(-1, 1)
    return np.asarray(cv2.applyColorMap(g, cv2.COLORMAP_TURBO), dtype=np.uint8).reshape(-1, 3)


def _colorbar(
    img: U8Image,
    x: int,
    y: int,
    w: int,
    h: int,
    cmap: int,
    lo: float,
    hi: float,
    unit: str,
    fs: float,
    start: float = 0.0,
) -> None:
    ramp = (np.linspace(1.0, start, h) * 255.0 + 0.5).astype(np.uint8).reshape(-1, 1).repeat(w, axis=1)
    img[y : y + h, x : x + w] = cv2.applyColorMap(ramp, cmap)
    cv2.rectangle(img, (x, y), (x + w - 1, y + h - 1), (255, 255, 255), 1, cv2.LINE_AA)
    for frac, val in ((0.0, hi), (0.5, 0.5 * (lo + hi)), (1.0, lo)):
        yy = int(y + frac * (h - 1))
        label = f"{val:.0f}{unit}" if abs(hi - lo) >= 5 else f"{val:.1f}{unit}"
        tw, th = text_size(label, fs)
        put_text(img, label, (x - tw - 4, yy + th // 2), fs, (255, 255, 255))


def _blob_of(p: PersonDetection, blobs: Sequence[ThermalBlob]) -> ThermalBlob | None:
    """The thermal-image region of a person: the blob whose bearing extent is nearest to the person's."""
    ext = p.bearing_extent_rad
    if ext is None:
        return None
    return min(
        blobs, key=lambda b: abs(b.extent_rad[0] - ext[0]) + abs(b.extent_rad[1] - ext[1]), default=None
    )


def _extent_bracket(
    view: U8Image,
    to_px: Callable[[npt.NDArray[np.float64]], npt.NDArray[np.int32]],
    bbox: tuple[int, int, int, int],
    color: tuple[int, int, int],
    scale: int,
) -> None:
    """A bracket ``|____|`` under the columns ``bbox[0]..bbox[2]`` at the bottom of the image."""
    (x0, _), (x1, _) = to_px(np.array([[bbox[0] - 0.5, 0.0], [bbox[2] + 0.5, 0.0]]))
    y = view.shape[0] - 2 - scale
    tick = 5 * scale
    for col, th in (((0, 0, 0), 3), (color, 1)):
        cv2.line(view, (int(x0), y), (int(x1), y), col, th, cv2.LINE_AA)
        cv2.line(view, (int(x0), y), (int(x0), y - tick), col, th, cv2.LINE_AA)
        cv2.line(view, (int(x1), y), (int(x1), y - tick), col, th, cv2.LINE_AA)


def render_overlay(
    frame: ThermalFrame | npt.NDArray[np.float32],
    result: FusionResult,
    *,
    scale: int = 2,
    t_range: tuple[float, float] | None = None,
    range_max_m: float = 10.0,
    title: str | None = None,
) -> U8Image:
    """The overlay picture (BGR uint8, ``(scale*H + header, scale*W + legend, 3)``) of one fused frame.

    Args:
        frame: the thermal frame that was fused (or its (H, W) °C array).
        result: the :class:`FusionResult` of that frame.
        scale: integer upscaling of the thermal image (pixel (u, v) is drawn at ``scale*(u+0.5)-0.5``).
        t_range: fixed colour-map range in °C; default the frame's 1st–99.95th percentile.
        range_max_m: range at the top of the range colour map.
        title: optional text for the header line (default: the stamp).
    """
    temps = frame.temperature_c if isinstance(frame, ThermalFrame) else np.asarray(frame, np.float32)
    h, w = temps.shape
    color, (lo, hi) = colorize_thermal(temps, t_range)
    big = cv2.resize(color, (w * scale, h * scale), interpolation=cv2.INTER_CUBIC)
    fs = 0.42 * scale / 2 + 0.08
    header = int(26 * scale / 2 + 6)
    legend = int(70 * scale / 2 + 10)
    canvas = np.full((h * scale + header, w * scale + legend, 3), 24, dtype=np.uint8)
    canvas[header:, : w * scale] = big
    view = canvas[header:, : w * scale]

    def to_px(uv: npt.NDArray[np.float64]) -> npt.NDArray[np.int32]:
        return np.asarray(np.rint(scale * (uv + 0.5) - 0.5), dtype=np.int32).reshape(-1, 2)

    beams = result.beams
    if beams.size:
        pts = to_px(beams.uv_camera)
        cols = _range_colors(beams.range_m, range_max_m)
        rad = max(1, scale // 2)
        for (x, y), c in zip(pts, cols, strict=True):
            cv2.circle(view, (int(x), int(y)), rad, (int(c[0]), int(c[1]), int(c[2])), -1, cv2.LINE_AA)

    if result.hottest is not None and beams.size:
        k = np.flatnonzero(beams.index == result.hottest.beam_index)
        if k.size:
            x, y = (int(v) for v in to_px(beams.uv_camera[k[0]])[0])
            s = 5 * scale
            cv2.line(view, (x - s, y), (x + s, y), (255, 255, 255), 1, cv2.LINE_AA)
            cv2.line(view, (x, y - s), (x, y + s), (255, 255, 255), 1, cv2.LINE_AA)
            cv2.circle(view, (x, y), s // 2, (255, 255, 255), 1, cv2.LINE_AA)

    fy = float(scale) * 1.0
    blobs = result.thermal_persons.blobs if result.thermal_persons is not None else []
    for p in result.persons:
        pad = 2 * scale
        blob = _blob_of(p, blobs)
        if blob is not None:  # the person's bearing extent in the image: a bracket along the bottom edge
            _extent_bracket(
                view, to_px, blob.bbox, (255, 230, 0) if p.range_m is None else (80, 255, 80), scale
            )
        if p.range_m is None:
            # no range (smoke, below the scan plane): the person's region in the image, in cyan
            if blob is None:
                continue
            u0, v0, u1, v1 = blob.bbox
            (x0, y0b), (x1, y1b) = (
                tuple(int(v) for v in to_px(np.array([[u, v]], float))[0]) for u, v in ((u0, v0), (u1, v1))
            )
            box_col = (255, 230, 0)
            label = f"{p.temperature_c:.1f} {DEG}C {DOT} no range"
        else:
            sel = (beams.index >= p.beam_first) & (beams.index <= p.beam_last)
            if not np.any(sel):
                continue
            px = to_px(beams.uv_camera[sel])
            x0, x1 = int(px[:, 0].min()), int(px[:, 0].max())
            yc = int(np.median(px[:, 1]))
            half_h = int(np.clip(fy * 110.0 / max(p.range_m, 0.3), 8 * scale, view.shape[0] / 2))
            box_col = (80, 255, 80) if not p.in_blind_zone else (0, 200, 255)
            y0b, y1b = max(yc - half_h, 0), min(yc + half_h // 2, view.shape[0] - 1)
            label = f"{p.temperature_c:.1f} {DEG}C {DOT} {p.range_m:.2f} m"
        cv2.rectangle(view, (x0 - pad, y0b), (x1 + pad, y1b), (0, 0, 0), 3, cv2.LINE_AA)
        cv2.rectangle(view, (x0 - pad, y0b), (x1 + pad, y1b), box_col, 1, cv2.LINE_AA)
        tag = f"#{p.track_id}" + (" blind zone" if p.in_blind_zone else "")
        tw, th = text_size(label, fs * 1.15, 1)
        lx = int(np.clip((x0 + x1) // 2 - tw // 2, 2, view.shape[1] - tw - 2))
        ly = max(y0b - 6, th + 4)
        cv2.rectangle(view, (lx - 3, ly - th - 4), (lx + tw + 3, ly + 4), (0, 0, 0), -1)
        put_text(view, label, (lx, ly), fs * 1.15, (255, 255, 255), 1, outline=None)
        put_text(view, tag, (x0 - pad, min(y1b + th + 6, view.shape[0] - 3)), fs, box_col)

    # header line
    text = title if title is not None else f"t = {result.stamp_ns * 1e-9:.3f} s"
    text += f"   persons: {len(result.persons)}"
    if result.hottest is not None:
        ht = result.hottest
        rng = "no range" if ht.range_m is None else f"{ht.range_m:.2f} m"
        text += f"   hottest: {ht.temperature_c:.1f} {DEG}C {DOT} {rng}"
    text += f"   blind zone < {result.blind_zone_m:.2f} m"
    if result.smoke_detected:
        text += f"   SMOKE {100 * result.smoke_fraction:.0f} %"
    put_text(canvas, text, (6, header - 8), fs, (235, 235, 235))

    # colour bars
    bar_h = (h * scale) // 2 - 30
    bx = w * scale + legend - 18
    _colorbar(canvas, bx, header + 12, 12, bar_h, cv2.COLORMAP_INFERNO, lo, hi, f"{DEG}C", fs * 0.85)
    _colorbar(
        canvas,
        bx,
        header + 44 + bar_h,
        12,
        bar_h,
        cv2.COLORMAP_TURBO,
        0.0,
        range_max_m,
        " m",
        fs * 0.85,
        0.12,
    )
    return canvas
