"""Steps 1–2 of the intrinsic calibration: the grid in a stream of frames, then the rest.

:func:`calibrate_from_frames` (``(name, pixels)`` pairs, pixels (H, W) or (H, W, 3) in 8/16-bit counts or
°C): detection per frame (:func:`lasertherm.calibration.patterns.detect_grid`), near-duplicate views kept
once (the sharper), optional 8-bit thumbnails, then :func:`calibrate_views` /
:func:`calibrate_views_refined`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import replace
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.calibration.intrinsics.config import IntrinsicsConfig
from lasertherm.calibration.intrinsics.models import View, calibrate_views, calibrate_views_refined
from lasertherm.calibration.intrinsics.result import IntrinsicsResult
from lasertherm.calibration.intrinsics.selection import coverage_params
from lasertherm.calibration.patterns import (
    DetectorConfig,
    GridDetection,
    PatternSpec,
    detect_grid,
    normalize_frame,
)
from lasertherm.errors import DetectionError, InputError


def _thumbnail(img8: npt.NDArray[np.uint8], max_side: int = 640) -> npt.NDArray[np.uint8]:
    longer = max(img8.shape[:2])
    if longer <= max_side:
        return img8
    f = max_side / longer
    return np.asarray(cv2.resize(img8, None, fx=f, fy=f, interpolation=cv2.INTER_AREA), dtype=np.uint8)


_Kept = tuple[int, str, GridDetection, tuple[float, float, float, float]]


def _frame_size(arr: npt.NDArray[Any], name: str) -> tuple[int, int]:
    """``(width, height)`` px of a frame (H, W) or (H, W, 3); :class:`InputError` if it is not an image."""
    if arr.ndim not in (2, 3) or 0 in arr.shape[:2]:
        raise InputError(f"{name} is not an image (array of shape {arr.shape})")
    return (int(arr.shape[1]), int(arr.shape[0]))


def _keep_view(
    kept: list[_Kept],
    thumbs: dict[int, npt.NDArray[np.uint8]],
    full: dict[int, npt.NDArray[np.uint8]],
    view: _Kept,
    cfg: IntrinsicsConfig,
) -> bool:
    """Add ``(frame index, name, detection, coverage)`` to ``kept``, or let it replace the view it
    duplicates (points on average within ``duplicate_fraction`` of the grid spacing) if it is sharper (the
    replaced view's frames dropped). False if it is a duplicate and not sharper (not kept)."""
    det = view[2]
    dup = -1
    for k, (_, _, other, _) in enumerate(kept):
        shift = float(np.mean(np.linalg.norm(other.uv - det.uv, axis=1)))
        if shift < cfg.duplicate_fraction * det.spacing_px:
            dup = k
            break
    if dup >= 0:
        if det.sharpness <= kept[dup][2].sharpness:
            return False
        thumbs.pop(kept[dup][0], None)
        full.pop(kept[dup][0], None)
        kept[dup] = view
    else:
        kept.append(view)
    return True


def _store_frame(
    arr: npt.NDArray[Any],
    idx: int,
    thumbs: dict[int, npt.NDArray[np.uint8]] | None,
    full: dict[int, npt.NDArray[np.uint8]],
    cfg: IntrinsicsConfig,
    det_cfg: DetectorConfig,
) -> None:
    """Keep frame ``idx`` of a kept view as 8 bit: its thumbnail in ``thumbs`` (if given), the whole frame
    in ``full`` for the control-point refinement (``refine_rounds > 0``)."""
    img8 = normalize_frame(arr, det_cfg.low_percentile, det_cfg.high_percentile)
    if thumbs is not None:
        thumbs[idx] = _thumbnail(img8)
    if cfg.refine_rounds > 0:
        full[idx] = img8


def _calibrate_kept(
    kept: list[_Kept],
    full: dict[int, npt.NDArray[np.uint8]],
    size: tuple[int, int],
    pattern: PatternSpec,
    cfg: IntrinsicsConfig,
    *,
    n_frames: int,
    n_found: int,
    camera_name: str,
) -> IntrinsicsResult:
    """Steps 2–5 on the kept views (in frame order): :func:`calibrate_views`, or
    :func:`calibrate_views_refined` with their 8-bit frames when ``refine_rounds > 0``."""
    views = [View(name, det.uv, det.sharpness) for (_, name, det, _) in kept]
    if cfg.refine_rounds > 0:
        res, _ = calibrate_views_refined(
            views, [full[k[0]] for k in kept], [k[2].polarity for k in kept], size, pattern, cfg,
            n_frames=n_frames, n_found=n_found, camera_name=camera_name,
        )  # fmt: skip
        return res
    return calibrate_views(
        views, size, pattern, cfg, n_frames=n_frames, n_found=n_found, camera_name=camera_name
    )


def calibrate_from_frames(
    frames: Iterable[tuple[str, npt.ArrayLike]],
    pattern: PatternSpec,
    config: IntrinsicsConfig | None = None,
    detector: DetectorConfig | None = None,
    *,
    keep_frames: bool = False,
    camera_name: str = "camera",
    on_frame: Callable[[int, bool], None] | None = None,
) -> IntrinsicsResult:
    """Detect the grid in a stream of frames and calibrate (the whole pipeline, module docstring).

    Args:
        frames: ``(name, pixels)`` pairs; pixels (H, W) or (H, W, 3): 8-/16-bit counts or °C floats.
            Consumed once, streaming: only distinct detections (and, with ``keep_frames``, their 8-bit
            thumbnails, longer side ≤ 640 px) are kept.
        pattern, config, detector: settings.
        keep_frames: keep thumbnails of the used and rejected views in ``result.frames``.
        on_frame: called after each frame with ``(frame_index, found)`` (progress display).
    Raises:
        InputError: frames of different sizes. DetectionError: the grid is never found.
        CalibrationError: too few good views.
    """
    cfg = config or IntrinsicsConfig()
    det_cfg = detector or DetectorConfig()
    size: tuple[int, int] | None = None
    first_name = ""
    kept: list[_Kept] = []
    thumbs: dict[int, npt.NDArray[np.uint8]] = {}
    full: dict[int, npt.NDArray[np.uint8]] = {}  # 8-bit frames of the kept views, for the refinement
    n_frames = n_found = 0
    prefer: Any = None
    for idx, (name, pixels) in enumerate(frames):
        arr = np.asarray(pixels)
        n_frames += 1
        fsize = _frame_size(arr, name)
        if size is None:
            size, first_name = fsize, name
        elif fsize != size:
            raise InputError(
                f"{name} is {fsize[0]}x{fsize[1]} but {first_name} is {size[0]}x{size[1]}; "
                "calibrate one camera (one image size) at a time"
            )
        det = detect_grid(arr, pattern, det_cfg, prefer=prefer)
        if on_frame is not None:
            on_frame(idx, det is not None)
        if det is None:
            continue
        n_found += 1
        prefer = det.polarity if det.polarity in ("hot", "cold") else None
        cov = coverage_params(det.uv, pattern, size)
        if not _keep_view(kept, thumbs, full, (idx, name, det, cov), cfg):
            continue
        if keep_frames or cfg.refine_rounds > 0:
            _store_frame(arr, idx, thumbs if keep_frames else None, full, cfg, det_cfg)
    if size is None:
        raise InputError("no frames to calibrate from; check the source path or topic")
    if n_found == 0:
        raise DetectionError(
            f"the {pattern.cols}x{pattern.rows} {pattern.kind} pattern was not found in any of the "
            f"{n_frames} frames; check --pattern, --cols (points per row) and --rows (points per column), "
            "and that the whole board is in view"
        )
    kept.sort(key=lambda k: k[0])
    res = _calibrate_kept(
        kept, full, size, pattern, cfg, n_frames=n_frames, n_found=n_found, camera_name=camera_name
    )
    # re-index records by frame number; keep thumbnails of used/rejected views only
    records = [replace(r, index=kept[r.index][0]) for r in res.views]
    frames_out = {
        r.index: thumbs[r.index] for r in records if r.status in ("used", "rejected") and r.index in thumbs
    }
    return IntrinsicsResult(
        camera=res.camera,
        rms=res.rms,
        sigma=res.sigma,
        views=records,
        n_frames=n_frames,
        n_found=n_found,
        image_size=size,
        pattern=pattern,
        config=cfg,
        frames=frames_out,
        model_scores=res.model_scores,
        model_choice=res.model_choice,
        outlier_threshold_px=res.outlier_threshold_px,
    )
