"""Extrinsics: ``T_camera_laser`` by the target method and by the paper's NoIR method, and their error.

:func:`lasertherm.calibrate_extrinsics` on the V-target bag with the calibrated cameras (the simulator's true
ones, labelled, if a calibration stage produced none); the extrinsics YAML and the report figures are
written as ``calibrate-extrinsics -o ... --report ...`` writes them, and the errors against the truth are
computed from the written YAML and the simulator's truth file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from lasertherm.api.calibrations import calibrate_extrinsics
from lasertherm.demo.core import (
    GOALS,
    METHODS,
    Context,
    DemoSection,
    ReportInputs,
    Stage,
    StageFailedError,
    StageRecord,
    StageSkippedError,
)
from lasertherm.demo.intrinsics import pngs
from lasertherm.demo.page import (
    SECTION_IDS,
    STATUS_BADGE,
    command_figures,
    fmt_deg,
    fmt_mm,
    na_tile,
    show_output,
    stage_state,
    status,
)
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.camera_yaml import load_camera_yaml
from lasertherm.io.files import load_yaml
from lasertherm.io.target_yaml import load_target
from lasertherm.report.figures import MethodError, calibration_error_chart
from lasertherm.report.html import Badge, Cell, Report, Section

__all__ = ["SECTION", "thermal_camera"]


def _truth_camera_yaml(ctx: Context) -> Path | None:
    for kind in ("extrinsics", "fusion", "intrinsics"):
        f = ctx.files.get(kind)
        if f is not None:
            return Path(f.thermal_yaml)
    return None


def thermal_camera(ctx: Context, rec: StageRecord) -> Path:
    """The calibrated thermal camera YAML, or (labelled) the simulator's if the calibration produced none."""
    cal = ctx.data.get("intrinsics", {}).get("camera_yaml")
    if cal is not None:
        return Path(cal)
    truth = _truth_camera_yaml(ctx)
    if truth is None:
        raise StageSkippedError("needs a thermal camera model")
    ctx.note(
        rec, "runs on the simulator's true thermal intrinsics (calibrate-intrinsics did not produce a camera)"
    )
    return truth


def _transform(value: Any) -> RigidTransform:
    return RigidTransform.from_matrix(np.asarray(value, dtype=np.float64))


def stage(ctx: Context, rec: StageRecord, method: str) -> None:
    """Calibrate ``T_camera_laser`` with ``method`` (``target`` or ``noir``) from the V-target bag."""
    files = ctx.need("extrinsics", "V-target bag")
    camera = thermal_camera(ctx, rec)
    out = ctx.fresh(ctx.out / f"extrinsics_{method}")
    result_yaml = out / "extrinsics.yaml"
    report_dir = out / "report"
    noir_yaml = None
    if method == "noir":
        noir_yaml = ctx.data.get("intrinsics_noir", {}).get("camera_yaml")
        if noir_yaml is None:
            noir_yaml = files.noir_yaml
            ctx.note(
                rec,
                "runs on the simulator's true NoIR intrinsics (calibrate-intrinsics (NoIR) produced none)",
            )
    rec.command = [
        "lasertherm", "calibrate-extrinsics", str(files.bag), "--method", method, "--camera", str(camera),
        *(["--noir-camera", str(noir_yaml)] if noir_yaml is not None else []),
        "--target", str(files.target_yaml), "-o", str(result_yaml), "--report", str(report_dir),
    ]  # fmt: skip
    cal = calibrate_extrinsics(
        files.bag,
        load_camera_yaml(camera),
        load_target(files.target_yaml),
        method,
        noir_camera=None if noir_yaml is None else load_camera_yaml(noir_yaml),
    )
    cal.save_report(report_dir)
    cal.save(result_yaml, command_line=rec.command_line)
    rec.result, rec.stdout = cal, cal.summary()
    rec.outputs.update({"extrinsics_yaml": result_yaml, "report_dir": report_dir})
    mapping = load_yaml(result_yaml, "extrinsics file")
    if "T_camera_laser" not in mapping:
        raise StageFailedError(f"{result_yaml} has no T_camera_laser")
    T_camera_laser_est = _transform(mapping["T_camera_laser"])
    T_true = _transform(ctx.truth["extrinsics"]["T_camera_laser"])
    rot_deg = math.degrees(T_camera_laser_est.rotation_angle_to(T_true))
    trans_mm = 1000.0 * T_camera_laser_est.translation_distance_to(T_true)
    dt_mm = 1000.0 * (np.asarray(T_camera_laser_est.t) - np.asarray(T_true.t))
    # rotation error about the camera axes: R_est = exp([δ]×) R_true
    drot_deg = np.degrees(
        Rotation.from_matrix(np.asarray(T_camera_laser_est.R) @ np.asarray(T_true.R).T).as_rotvec()
    )
    ctx.data[f"extrinsics_{method}"] = {
        "yaml": str(result_yaml),
        "mapping": mapping,
        "T": T_camera_laser_est,
        "dt_mm": [float(v) for v in dt_mm],
        "drot_deg": [float(v) for v in drot_deg],
        "figures": pngs(report_dir),
        "camera_source": str(camera),
    }
    ctx.numbers[f"{method}_rotation_err_deg"] = rot_deg
    ctx.numbers[f"{method}_translation_err_mm"] = trans_mm


def _mapping_blocks(sec: Section, mapping: dict[str, Any]) -> None:
    """Show an extrinsics YAML mapping (lasertherm.io.extrinsics_yaml schema; unknown keys listed as text)."""
    T = np.asarray(mapping["T_camera_laser"], dtype=np.float64)
    sec.table(
        ["", "col 1", "col 2", "col 3", "col 4"],
        [[f"row {i + 1}", *map(float, T[i])] for i in range(4)],
        caption="T_camera_laser (p_camera = T_camera_laser · p_laser; translation in metres)",
        precision=6,
    )
    shown = {"T_camera_laser"}
    rows: list[list[Cell]] = []
    for key, label in (
        ("laser_in_camera", "laser in the camera frame"),
        ("camera_in_laser", "camera in the laser frame"),
    ):
        v = mapping.get(key)
        if isinstance(v, dict) and "xyz" in v and "rpy" in v:
            shown.add(key)
            xyz, rpy = (list(map(float, v["xyz"])), list(map(float, v["rpy"])))
            rows.append([label, *[1000.0 * x for x in xyz], *[math.degrees(r) for r in rpy]])
    if rows:
        sec.table(
            ["URDF pose", "x [mm]", "y [mm]", "z [mm]", "roll [°]", "pitch [°]", "yaw [°]"],
            rows,
            caption="xyz / rpy of the child frame in its parent (fixed axes, R = Rz·Ry·Rx)",
            precision=3,
        )
    sigma = mapping.get("sigma")
    if isinstance(sigma, dict) and "rotation_deg_about_camera_xyz" in sigma:
        shown.add("sigma")
        r = list(map(float, sigma["rotation_deg_about_camera_xyz"]))
        t = list(map(float, sigma.get("translation_mm_camera_xyz", [math.nan] * 3)))
        sec.table(
            ["σ (1σ)", "about / along x", "y", "z"],
            [["rotation [°]", *r], ["translation [mm]", *t]],
            caption="Standard deviations of the six parameters (camera axes), as the command estimated them",
            precision=4,
        )
    residuals = mapping.get("residuals")
    if isinstance(residuals, dict):
        shown.add("residuals")
        sec.table(
            ["residual", "value"],
            [[k, _cell(v)] for k, v in residuals.items()],
            caption="Residual statistics of the fit",
            precision=4,
        )
    used = mapping.get("poses_used")
    rejected = mapping.get("poses_rejected")
    if isinstance(used, list) or isinstance(rejected, list):
        shown.update({"poses_used", "poses_rejected"})
        prow: list[list[Cell]] = [[str(p), Badge("used", "good"), ""] for p in used or []]
        for item in rejected or []:
            pose, reason = (item.get("pose"), item.get("reason")) if isinstance(item, dict) else (item, "")
            prow.append([str(pose), Badge("rejected", "warn"), str(reason)])
        sec.table(
            ["still pose", "status", "reason"],
            prow,
            summary=f"still poses: {len(used or [])} used, {len(rejected or [])} rejected",
        )
    stp = mapping.get("static_transform_publisher")
    if isinstance(stp, dict):
        shown.add("static_transform_publisher")
        sec.pre(
            "\n".join(f"# {k}\n{v}" for k, v in stp.items()), summary="static_transform_publisher", open=True
        )
    rest = {k: _short(v) for k, v in mapping.items() if k not in shown}
    if rest:
        sec.key_values(rest, caption="other fields of the output file")


def _cell(v: Any) -> Any:
    if isinstance(v, bool) or v is None:
        return v
    if isinstance(v, int | float):
        return float(v) if isinstance(v, float) else v
    return _short(v)


def _short(v: Any, limit: int = 400) -> str:
    if isinstance(v, list) and v and all(isinstance(x, int | float) for x in v):
        text = "[" + ", ".join(f"{x:.6g}" if isinstance(x, float) else str(x) for x in v) + "]"
    else:
        text = json.dumps(v, default=str) if not isinstance(v, str) else v
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _render_method(rep: Report, rec: StageRecord, data: dict[str, Any], method: str) -> None:
    title = {"target": "Extrinsics: target method", "noir": "Extrinsics: NoIR method (the paper's)"}[method]
    sec = rep.section(title, SECTION_IDS[f"extrinsics_{method}"])
    sec.paragraph(
        {
            "target": "lasertherm.calibrate_extrinsics(method='target') (calibrate-extrinsics --method "
            "target): still poses of the V target found in the "
            "recording; per pose the V fitted in the scan and the target's outline in the thermal image; one "
            "joint robust least-squares over all poses. Below: the scan with the fitted V per pose, the "
            "residuals and the parameters' standard deviations, as the command reported them.",
            "noir": "lasertherm.calibrate_extrinsics(method='noir') (calibrate-extrinsics --method noir): "
            "the scan line found in the NoIR image, its "
            "intersections with the triangle edges mapped into the thermal image, and solvePnP against the "
            "laser's edge points (paper §3.3.2–3.3.3, automated).",
        }[method]
    )
    if not stage_state(sec, rec):
        return
    d = data[f"extrinsics_{method}"]
    _mapping_blocks(sec, d["mapping"])
    command_figures(sec, d["figures"], "extrinsics", f"extrinsics-{method}")
    show_output(sec, rec)


def render_error(rep: Report, inp: ReportInputs) -> None:
    """The estimated transforms of both methods against the truth."""
    recs, data, n = inp.recs, inp.data, inp.numbers
    sec = rep.section("Calibration error against the truth", SECTION_IDS["calibration_error"])
    sec.paragraph(
        "The estimated T_camera_laser of each method (read from its output YAML) against the simulator's "
        "true transform: the angle of R_est·R_trueᵀ and the distance between the translations. Per axis "
        "(camera frame: x right, y down, z forward) the error next to the σ the command reported: an honest "
        "σ has |error| < 2σ about 95 % of the time."
    )
    rows: list[list[Cell]] = []
    detail: list[list[Cell]] = []
    errors = []
    for m in METHODS:
        r = recs[f"extrinsics_{m}"]
        goal = f"≤ {GOALS[f'{m}_rotation_deg']}° · ≤ {GOALS[f'{m}_translation_mm']:g} mm"
        if f"{m}_rotation_err_deg" not in n:
            rows.append([m, None, None, goal, Badge(r.status, STATUS_BADGE[r.status])])
            continue
        d = data[f"extrinsics_{m}"]
        rot, tr = n[f"{m}_rotation_err_deg"], n[f"{m}_translation_err_mm"]
        met = rot <= GOALS[f"{m}_rotation_deg"] and tr <= GOALS[f"{m}_translation_mm"]
        rows.append(
            [m, fmt_deg(rot), fmt_mm(tr), goal, Badge("met" if met else "not met", "good" if met else "warn")]
        )
        errors.append(MethodError(m, rot, tr, GOALS[f"{m}_rotation_deg"], GOALS[f"{m}_translation_mm"]))
        sigma = d["mapping"].get("sigma") if isinstance(d["mapping"].get("sigma"), dict) else {}
        s_rot = sigma.get("rotation_deg_about_camera_xyz") or [math.nan] * 3
        s_tr = sigma.get("translation_mm_camera_xyz") or [math.nan] * 3
        for what, unit, err, sig in (
            ("rotation", "°", d["drot_deg"], s_rot),
            ("translation", "mm", d["dt_mm"], s_tr),
        ):
            for axis, e, sg in zip("xyz", err, sig, strict=True):
                sgf = float(sg)
                ratio = abs(e) / sgf if sgf > 0 else math.nan
                within = Badge("yes", "good") if ratio <= 2.0 else Badge("no", "warn")
                detail.append([m, f"{what} {axis} [{unit}]", e, sgf, ratio, within])
    sec.table(["method", "rotation error", "translation error", "goal", "goal met"], rows)
    if errors:
        sec.figure(
            calibration_error_chart(errors),
            "Error of each method against the truth; dashed: the goal.",
            fig_id="calibration-error-chart",
        )
        sec.table(
            ["method", "axis", "error", "reported σ", "|error| / σ", "within 2σ"],
            detail,
            caption="Error per axis against the reported standard deviation",
            precision=3,
        )
    else:
        sec.available = False
        sec.notice("No extrinsic calibration was produced (see the pipeline above).", "missing")


def render(rep: Report, inp: ReportInputs) -> None:
    for m in METHODS:
        _render_method(rep, inp.recs[f"extrinsics_{m}"], inp.data, m)


def score(rep: Report, inp: ReportInputs) -> None:
    n = inp.numbers
    for m, label in (("target", "Extrinsics · target method"), ("noir", "Extrinsics · NoIR method")):
        if f"{m}_rotation_err_deg" not in n:
            na_tile(rep, inp.recs[f"extrinsics_{m}"], label, SECTION_IDS[f"extrinsics_{m}"])
            continue
        r, t = n[f"{m}_rotation_err_deg"], n[f"{m}_translation_err_mm"]
        gr, gt = GOALS[f"{m}_rotation_deg"], GOALS[f"{m}_translation_mm"]
        rep.score(
            label,
            f"{fmt_deg(r)} · {fmt_mm(t)}",
            f"error vs truth · goal ≤ {gr}° · ≤ {gt:g} mm",
            status=status(r <= gr and t <= gt, inp.quick),
            target=SECTION_IDS["calibration_error"],
        )


def headline(n: dict[str, float]) -> list[str]:
    return [
        f"extrinsics ({m}): rotation error {n[f'{m}_rotation_err_deg']:.3f}°, "
        f"translation error {n[f'{m}_translation_err_mm']:.1f} mm vs truth"
        for m in METHODS
        if f"{m}_rotation_err_deg" in n
    ]


def _method_stage(method: str) -> Stage:
    def run(ctx: Context, rec: StageRecord) -> None:
        stage(ctx, rec, method)

    return Stage(f"extrinsics_{method}", f"calibrate-extrinsics --method {method}", run)


SECTION = DemoSection(
    "extrinsics",
    stages=tuple(_method_stage(m) for m in METHODS),
    render=render,
    score=score,
    headline=headline,
)

#: The calibration error of both methods against the truth (no stage of its own).
ERROR_SECTION = DemoSection("calibration_error", render=render_error)
