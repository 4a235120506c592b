"""Steps 4–5 of the intrinsic calibration on detected views: outliers, model selection, result.

:func:`calibrate_views` (named point sets :class:`View` → :class:`IntrinsicsResult`): blurred views out,
coverage selection, the solve with point- and view-level outlier rejection, and the choice of the
distortion terms by k-fold held-out error (:func:`heldout_rms`): the model with fewer terms wins unless the
richer one predicts held-out views better by more than ``select_margin``.
:func:`calibrate_views_refined` adds rounds of control-point refinement
(:mod:`lasertherm.calibration.control_points`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.calibration.intrinsics.config import IntrinsicsConfig, ViewStatus
from lasertherm.calibration.intrinsics.result import IntrinsicsResult, ViewRecord
from lasertherm.calibration.intrinsics.selection import coverage_params, select_views
from lasertherm.calibration.intrinsics.solve import (
    _pose,
    _project,
    _Solution,
    _solve,
    _view_error,
    point_threshold,
)
from lasertherm.calibration.patterns import (
    PatternSpec,
)
from lasertherm.errors import CalibrationError, InputError
from lasertherm.geometry.camera import CameraModel, DistortionModel

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class View:
    """Input of :func:`calibrate_views`: a named set of detected points (N, 2) px, OpenCV order."""

    name: str
    uv: Array
    sharpness: float = float("nan")


# (model, k3 fixed, label), simplest first
_Candidate = tuple[DistortionModel, bool, str]


def _candidates(cfg: IntrinsicsConfig) -> list[_Candidate]:
    if cfg.distortion_model == "equidistant":
        return [("equidistant", False, "equidistant")]
    if cfg.distortion_model == "rational_polynomial":
        return [("rational_polynomial", False, "rational_polynomial")]
    out: list[_Candidate] = [("plumb_bob", False, "plumb_bob")]
    if cfg.select_distortion:
        out.insert(0, ("plumb_bob", True, "plumb_bob k3=0"))
    if cfg.distortion_model == "auto":
        out.append(("rational_polynomial", False, "rational_polynomial"))
    return out


def heldout_rms(
    obj: Array,
    views: Sequence[Array],
    masks: Sequence[npt.NDArray[np.bool_]],
    image_size: tuple[int, int],
    cfg: IntrinsicsConfig,
    model: DistortionModel,
    fix_k3: bool = False,
    folds: int = 5,
) -> float:
    """k-fold cross-validated reprojection RMS (px): view ``i`` is in fold ``i mod k``; each fold is
    calibrated from the others and its views are posed by ``solvePnP`` under that model; RMS over their
    ``masks`` points. ``inf`` if a fold cannot be calibrated."""
    n = len(views)
    k = max(2, min(folds, n))
    sq: list[Array] = []
    for f in range(k):
        train = [i for i in range(n) if i % k != f]
        try:
            sol = _solve(
                obj,
                [views[i] for i in train],
                image_size,
                cfg,
                model,
                [masks[i] for i in train],
                fix_k3,
                True,
            )
        except CalibrationError:
            return float("inf")
        for i in range(f, n, k):
            m = masks[i]
            pose = _pose(obj[m], views[i][m], sol.K, sol.D, model)
            if pose is None:
                return float("inf")
            pr = _project(obj[m], pose[0], pose[1], sol.K, sol.D, model)
            sq.append(np.sum((pr - views[i][m]) ** 2, axis=1))
    return math.sqrt(float(np.mean(np.concatenate(sq))))


#: What to do when too few good views remain.
_HINT = "record more views of the whole board at different positions, distances and tilts"


def _mark_blurred(sharp: Array, cfg: IntrinsicsConfig, status: list[ViewStatus], reason: list[str]) -> None:
    """Step 2: views whose sharpness is below ``blur_ratio`` × the median (of at least 3 known) are marked
    ``blurred`` in ``status`` / ``reason``."""
    if np.isfinite(sharp).sum() >= 3:
        limit = cfg.blur_ratio * float(np.nanmedian(sharp))
        for i in range(sharp.shape[0]):
            if np.isfinite(sharp[i]) and sharp[i] < limit:
                status[i], reason[i] = "blurred", f"sharpness {sharp[i]:.3f} < {limit:.3f} (blurred)"


def _select_for_coverage(
    cover: Array, cfg: IntrinsicsConfig, status: list[ViewStatus], reason: list[str]
) -> list[int]:
    """Step 3: at most ``max_views`` of the views still ``used`` (coverage parameters (n, 4)), by
    :func:`select_views`; the others marked ``unselected``. Returns the selected indices, sorted."""
    good = [i for i in range(len(status)) if status[i] == "used"]
    picked = set(np.asarray(good)[select_views(cover[good], cfg.max_views)].tolist()) if good else set()
    for i in good:
        if i not in picked:
            status[i], reason[i] = "unselected", "not needed for coverage (max_views reached)"
    return sorted(picked)


def _reject_outliers(
    obj: Array,
    views: Sequence[View],
    used: list[int],
    image_size: tuple[int, int],
    pattern: PatternSpec,
    cfg: IntrinsicsConfig,
    *,
    status: list[ViewStatus],
    reason: list[str],
) -> tuple[dict[int, npt.NDArray[np.bool_]], float]:
    """Step 4: solve, drop the points beyond :func:`point_threshold` and reject a view with more than
    ``max_outlier_fraction`` of its points out (at most ``max_rejections`` views; removed from ``used``,
    marked ``rejected``), solve again until no point changes. Returns the inlier mask (n_points,) of every
    used view and the last threshold (px)."""
    # outliers are found with the full model of the family (cv2.fisheye diverges on a grossly wrong view:
    # plumb_bob for equidistant)
    reject_model: DistortionModel = (
        "rational_polynomial" if cfg.distortion_model == "rational_polynomial" else "plumb_bob"
    )
    masks = {i: np.ones(pattern.n_points, bool) for i in used}

    def solve(model: DistortionModel, fix_k3: bool = False, fast: bool = False) -> _Solution:
        uvs = [views[i].uv for i in used]
        return _solve(obj, uvs, image_size, cfg, model, [masks[i] for i in used], fix_k3, fast)

    sol = solve(reject_model, fast=True)  # the rejection rounds need no σ; the final solve gives it
    n_rejected, thr = 0, float("nan")
    for _ in range(pattern.n_points + cfg.max_rejections if cfg.max_rejections > 0 else 0):
        res = {
            i: np.linalg.norm(_project(obj, r, t, sol.K, sol.D, reject_model) - views[i].uv, axis=1)
            for i, r, t in zip(used, sol.rvecs, sol.tvecs, strict=True)
        }
        thr = point_threshold(np.concatenate([res[i][masks[i]] for i in used]), cfg)
        new = {i: res[i] <= thr for i in used}
        frac = {i: 1.0 - float(np.mean(new[i])) for i in used}
        worst = max(used, key=lambda i: (frac[i], float(np.sqrt(np.mean(res[i] ** 2)))))
        if frac[worst] > cfg.max_outlier_fraction and n_rejected < cfg.max_rejections:
            k_out = int(np.sum(~new[worst]))
            if len(used) - 1 < cfg.min_views:
                raise CalibrationError(
                    f"too many inconsistent views: rejecting {views[worst].name} ({k_out} of "
                    f"{pattern.n_points} points off by more than {thr:.2f} px) would leave fewer than "
                    f"{cfg.min_views}; {_HINT}"
                )
            used.remove(worst)
            masks.pop(worst)
            status[worst] = "rejected"
            reason[worst] = (
                f"{k_out} of {pattern.n_points} points off by more than {thr:.2f} px (5 sigma): "
                "a wrong detection (points out of order or a spurious blob)"
            )
            n_rejected += 1
        elif all(np.array_equal(new[i] & masks[i], masks[i]) for i in used):
            break  # no further point beyond the threshold
        else:
            masks = {i: masks[i] & new[i] for i in used}  # once out, a point stays out: this terminates
        sol = solve(reject_model, fast=True)
    return masks, thr


def _choose_model(
    obj: Array,
    views: Sequence[View],
    used: list[int],
    masks: dict[int, npt.NDArray[np.bool_]],
    image_size: tuple[int, int],
    cfg: IntrinsicsConfig,
) -> tuple[_Candidate, dict[str, float]]:
    """Step 5: the distortion terms by held-out error (:func:`heldout_rms` per candidate, fewest terms first:
    a richer model must predict better by ``select_margin``). Returns the choice and the scores (empty when
    there is nothing to choose or fewer than 4 views)."""
    candidates = _candidates(cfg)
    scores: dict[str, float] = {}
    choice = candidates[-1]
    if len(candidates) > 1 and len(used) >= 4:
        scores = {
            label: heldout_rms(
                obj,
                [views[i].uv for i in used],
                [masks[i] for i in used],
                image_size,
                cfg,
                model,
                fix_k3,
                cfg.select_folds,
            )
            for model, fix_k3, label in candidates
        }
        choice = candidates[0]
        for cand in candidates[1:]:
            if scores[cand[2]] < scores[choice[2]] * (1.0 - cfg.select_margin):
                choice = cand
    return choice, scores


def calibrate_views(
    views: Sequence[View],
    image_size: tuple[int, int],
    pattern: PatternSpec,
    config: IntrinsicsConfig | None = None,
    *,
    n_frames: int | None = None,
    n_found: int | None = None,
    camera_name: str = "camera",
) -> IntrinsicsResult:
    """Select, solve, reject outlier points (and wrong views), choose the distortion terms, solve again
    (steps 2–5 of the module docstring).

    Args:
        views: detected views (each ``uv`` (N, 2) px in the pattern's point order).
        image_size: ``(width, height)`` px.
        pattern: the grid (gives the object points, metres).
        config: settings.
        n_frames, n_found: for the report (default ``len(views)``).
    Raises:
        CalibrationError: fewer than ``min_views`` good views, or the solver fails.
    """
    cfg = config or IntrinsicsConfig()
    obj = pattern.object_points()
    n = len(views)
    for v in views:
        if v.uv.shape != (pattern.n_points, 2):
            raise InputError(f"view {v.name} has {v.uv.shape[0]} points, the pattern has {pattern.n_points}")
    cover = np.array([coverage_params(v.uv, pattern, image_size) for v in views]).reshape(-1, 4)
    status: list[ViewStatus] = ["used"] * n
    reason = [""] * n
    sharp = np.array([v.sharpness for v in views], dtype=np.float64)
    _mark_blurred(sharp, cfg, status, reason)
    used = _select_for_coverage(cover, cfg, status, reason)
    hint = _HINT
    if len(used) < cfg.min_views:
        raise CalibrationError(
            f"only {len(used)} good views of the {pattern.cols}x{pattern.rows} {pattern.kind} pattern "
            f"(need at least {cfg.min_views}); {hint}"
        )
    masks, thr = _reject_outliers(obj, views, used, image_size, pattern, cfg, status=status, reason=reason)
    choice, scores = _choose_model(obj, views, used, masks, image_size, cfg)
    sol = _solve(
        obj, [views[i].uv for i in used], image_size, cfg, choice[0], [masks[i] for i in used], choice[1]
    )
    final_model = choice[0]
    errors = np.full(n, np.nan)
    errors[used] = sol.per_view
    for i in range(n):
        if status[i] == "rejected":
            errors[i] = _view_error(obj, views[i].uv, sol.K, sol.D, final_model)
    K = sol.K.copy()
    K[0, 1] = 0.0
    try:
        camera = CameraModel(image_size[0], image_size[1], K, final_model, sol.D, camera_name)
    except InputError as err:
        raise CalibrationError(f"the calibration is implausible ({err}); {hint}") from err
    records = [
        ViewRecord(
            index=i,
            name=views[i].name,
            status=status[i],
            reason=reason[i],
            error_px=float(errors[i]),
            coverage=(float(cover[i, 0]), float(cover[i, 1]), float(cover[i, 2]), float(cover[i, 3])),
            sharpness=float(sharp[i]),
            uv=views[i].uv,
            outlier_points=tuple(int(k) for k in np.flatnonzero(~masks[i])) if i in masks else (),
        )
        for i in range(n)
    ]
    return IntrinsicsResult(
        camera=camera,
        rms=sol.rms,
        sigma=sol.sigma,
        views=records,
        n_frames=n if n_frames is None else n_frames,
        n_found=n if n_found is None else n_found,
        image_size=image_size,
        pattern=pattern,
        config=cfg,
        model_scores=scores,
        model_choice=choice[2],
        outlier_threshold_px=thr,
    )


def calibrate_views_refined(
    views: Sequence[View],
    frames: Sequence[npt.ArrayLike],
    polarities: Sequence[str],
    image_size: tuple[int, int],
    pattern: PatternSpec,
    config: IntrinsicsConfig | None = None,
    **kwargs: Any,
) -> tuple[IntrinsicsResult, list[View]]:
    """:func:`calibrate_views`, then ``config.refine_rounds`` rounds of: measure the control points of every
    used view again on its fronto-parallel undistorted resampling under the current model and pose
    (:func:`lasertherm.calibration.control_points.refine_view`), calibrate again from the refined points.

    Args:
        views: detections; frames: the frame of each view (same order); polarities: ``hot``/``cold``/
            ``dark-light`` per view. Others: as :func:`calibrate_views` (``kwargs`` passed on).
    Returns:
        The last result and the views it was calibrated from (refined points for the used views).
    """
    from lasertherm.calibration.control_points import refine_view

    cfg = config or IntrinsicsConfig()
    res = calibrate_views(views, image_size, pattern, cfg, **kwargs)
    obj = pattern.object_points()
    current = list(views)
    for _ in range(cfg.refine_rounds):
        cam = res.camera
        nxt = list(views)
        for i, rec in enumerate(res.views):
            if rec.status != "used":
                continue
            pose = _pose(obj, current[i].uv, cam.K, cam.D, cam.distortion_model)
            if pose is None:
                continue
            uv = refine_view(
                frames[i], views[i].uv, pattern, cam.K, cam.D, pose[0], pose[1], polarities[i],
                fisheye=cam.distortion_model == "equidistant",
            )  # fmt: skip
            nxt[i] = View(views[i].name, uv, views[i].sharpness)
        current = nxt
        res = calibrate_views(current, image_size, pattern, cfg, **kwargs)
    return res, current
