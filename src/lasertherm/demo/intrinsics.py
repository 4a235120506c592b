"""Intrinsics: the thermal and the NoIR camera calibrated from their circle-grid bags.

:func:`lasertherm.calibrate_intrinsics` on each bag; the camera YAML and the report folder (figures,
``intrinsics.json``) are written as ``calibrate-intrinsics -o ... --report ...`` writes them, and the numbers
are read back from those files and compared with the simulator's true camera YAML.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from lasertherm.api.calibrations import calibrate_intrinsics
from lasertherm.calibration.intrinsics import IntrinsicsConfig
from lasertherm.calibration.patterns import PatternSpec
from lasertherm.demo.core import (
    GOALS,
    INTRINSICS_KIND,
    Context,
    DemoSection,
    ReportInputs,
    Stage,
    StageRecord,
)
from lasertherm.demo.page import (
    SECTION_IDS,
    command_figures,
    fmt_pct,
    fmt_px,
    na_tile,
    show_output,
    stage_state,
    status,
)
from lasertherm.io.camera_yaml import load_camera_yaml
from lasertherm.report.html import Cell, Report, Section
from lasertherm.sim import BoardSpec

__all__ = ["SECTION", "pattern_of_board", "pngs"]


def pngs(folder: Path) -> list[Path]:
    """The PNG figures a stage wrote into ``folder`` (sorted; none if it is not there)."""
    return sorted(folder.glob("*.png")) if folder.is_dir() else []


def pattern_of_board(board: BoardSpec | None) -> PatternSpec:
    """The circle grid of the simulated board (:class:`lasertherm.sim.BoardSpec`; default its defaults)."""
    b = BoardSpec() if board is None else board
    return PatternSpec("circles", int(b.rows), int(b.cols), float(b.spacing))


def stage(ctx: Context, rec: StageRecord, camera: str = "thermal") -> None:
    """Calibrate ``camera`` (``thermal`` or ``noir``) from its circle-grid bag."""
    kind = INTRINSICS_KIND[camera]
    files = ctx.need(kind, "circle-grid bag")
    out = ctx.fresh(ctx.out / kind)
    cam_yaml = out / f"{camera}.yaml"
    report_dir = out / "report"
    grid = pattern_of_board(ctx.data.get("board"))
    topic = f"/{camera}/image_raw"
    max_views = ctx.settings.max_views
    rec.command = [
        "lasertherm", "calibrate-intrinsics", str(files.bag), "--pattern", grid.kind,
        "--rows", str(grid.rows), "--cols", str(grid.cols), "--spacing", repr(grid.spacing), "--topic", topic,
        "--max-views", str(max_views), "--camera-name", camera,
        "-o", str(cam_yaml), "--report", str(report_dir),
    ]  # fmt: skip
    cal = calibrate_intrinsics(
        files.bag,
        grid,
        IntrinsicsConfig(max_views=max_views, min_views=min(5, max_views)),
        topic=topic,
        camera_name=camera,
        keep_frames=True,
    )
    cal.save(cam_yaml, command_line=rec.command_line)
    cal.save_report(report_dir)
    rec.result, rec.stdout = cal, cal.summary()
    rec.outputs.update({"camera_yaml": cam_yaml, "report_dir": report_dir})
    est = load_camera_yaml(cam_yaml)
    summary = json.loads((report_dir / "intrinsics.json").read_text(encoding="utf-8"))
    truth_path = files.thermal_yaml if camera == "thermal" else files.noir_yaml
    rec.outputs["truth_camera_yaml"] = Path(truth_path)
    truth_cam = load_camera_yaml(truth_path)
    ctx.data[kind] = {
        "camera_yaml": str(cam_yaml),
        "summary": summary,
        "params": _intrinsic_rows(est, truth_cam, summary.get("sigma", {})),
        "figures": pngs(report_dir),
    }
    n, pre = ctx.numbers, f"{kind}_"
    n[pre + "rms_px"] = float(summary["rms_px"])
    n[pre + "fx_err_pct"] = 100.0 * (est.fx - truth_cam.fx) / truth_cam.fx
    n[pre + "fy_err_pct"] = 100.0 * (est.fy - truth_cam.fy) / truth_cam.fy
    n[pre + "cx_err_px"] = est.cx - truth_cam.cx
    n[pre + "cy_err_px"] = est.cy - truth_cam.cy
    views = summary.get("views", [])
    n[pre + "views_used"] = float(sum(v.get("status") == "used" for v in views))
    n[pre + "frames"] = float(summary.get("n_frames", 0))
    n[pre + "found"] = float(summary.get("n_found", 0))


def _intrinsic_rows(est: Any, truth: Any, sigma: dict[str, float]) -> list[dict[str, Any]]:
    names = ["fx", "fy", "cx", "cy"]
    values = [est.fx, est.fy, est.cx, est.cy]
    true_values = [truth.fx, truth.fy, truth.cx, truth.cy]
    dnames = {"plumb_bob": ["k1", "k2", "p1", "p2", "k3"]}.get(
        est.distortion_model, [f"d{i}" for i in range(len(est.D))]
    )
    for i, nm in enumerate(dnames):
        names.append(nm)
        values.append(float(est.D[i]) if i < len(est.D) else math.nan)
        true_values.append(float(truth.D[i]) if i < len(truth.D) else math.nan)
    rows = []
    for nm, v, t in zip(names, values, true_values, strict=True):
        s = sigma.get(nm)
        rows.append(
            {"name": nm, "estimate": float(v), "sigma": None if s is None else float(s), "truth": float(t)}
        )
    return rows


def render(rep: Report, inp: ReportInputs) -> None:
    recs, data = inp.recs, inp.data
    sec = rep.section("Intrinsics: thermal and NoIR cameras", SECTION_IDS["intrinsics"])
    sec.paragraph(
        "lasertherm.calibrate_intrinsics (calibrate-intrinsics) on simulated bags of a heated 9×6 circle "
        "grid (3.75 cm spacing), seen by the "
        "thermal camera (16-bit frames, hot circles) and by the NoIR camera (8-bit): blob detection, view "
        "selection for coverage, OpenCV calibration with outlier-view rejection. Parameters against the "
        "simulator's true cameras."
    )
    ok = []
    for camera, title in (("thermal", "Thermal camera"), ("noir", "NoIR camera")):
        kind = INTRINSICS_KIND[camera]
        sec.heading(title)
        ok.append(_intrinsics_camera(sec, recs[kind], data, kind))
    sec.available = any(ok)


def _intrinsics_camera(sec: Section, rec: StageRecord, data: dict[str, Any], kind: str) -> bool:
    if not stage_state(sec, rec):
        return False
    d = data[kind]
    s = d["summary"]
    views = s.get("views", [])
    used = sum(v.get("status") == "used" for v in views)
    sec.key_values(
        {
            "frames read": s.get("n_frames"),
            "grid found in": f"{s.get('n_found')} frames",
            "distinct views": len(views),
            "views used": used,
            "views rejected (outliers)": sum(v.get("status") == "rejected" for v in views),
            "RMS reprojection error": f"{float(s['rms_px']):.3f} px",
            "camera file": d["camera_yaml"],
        }
    )
    rows: list[list[Cell]] = []
    for p in d["params"]:
        err = p["estimate"] - p["truth"]
        rel = 100.0 * err / p["truth"] if p["name"] in ("fx", "fy") and p["truth"] else None
        rows.append([p["name"], p["estimate"], p["sigma"], p["truth"], err, rel])
    sec.table(
        ["parameter", "estimate", "σ (1σ)", "truth", "error", "error [%]"],
        rows,
        caption="Estimated intrinsics (px; distortion unitless) with OpenCV's standard deviations",
        precision=4,
    )
    command_figures(sec, d["figures"], "intrinsics", kind.replace("_", "-"))
    bad = [v for v in views if v.get("status") != "used"]
    if views:
        sec.table(
            ["view", "status", "RMS [px]", "reason"],
            [[v.get("name"), v.get("status"), v.get("error_px"), v.get("reason")] for v in views],
            caption=f"Per-view reprojection error ({used} used, {len(bad)} not used)",
            precision=3,
            summary=f"per-view table ({len(views)} views)",
        )
    show_output(sec, rec)
    return True


def score(rep: Report, inp: ReportInputs) -> None:
    n, g = inp.numbers, GOALS
    if "intrinsics_fx_err_pct" not in n:
        na_tile(rep, inp.recs["intrinsics"], "Intrinsics error", SECTION_IDS["intrinsics"])
        return
    fx, fy, cx, cy = (n[f"intrinsics_{k}"] for k in ("fx_err_pct", "fy_err_pct", "cx_err_px", "cy_err_px"))
    ok = max(abs(fx), abs(fy)) <= g["focal_rel_pct"] and max(abs(cx), abs(cy)) <= g["principal_px"]
    rep.score(
        "Intrinsics fx / fy error",
        f"{fmt_pct(fx)} / {fmt_pct(fy)}",
        f"cx {fmt_px(cx)}, cy {fmt_px(cy)} · RMS {n['intrinsics_rms_px']:.3f} px · goal ±0.3 %, ±1 px",
        status=status(ok, inp.quick),
        target=SECTION_IDS["intrinsics"],
    )


def headline(n: dict[str, float]) -> list[str]:
    if "intrinsics_fx_err_pct" not in n:
        return []
    return [
        (
            f"intrinsics: fx {n['intrinsics_fx_err_pct']:+.3f} %, fy {n['intrinsics_fy_err_pct']:+.3f} %, "
            f"cx {n['intrinsics_cx_err_px']:+.2f} px, cy {n['intrinsics_cy_err_px']:+.2f} px vs truth; "
            f"RMS {n['intrinsics_rms_px']:.3f} px"
        )
    ]


SECTION = DemoSection(
    "intrinsics",
    stages=(
        Stage("intrinsics", "calibrate-intrinsics", stage),
        Stage("intrinsics_noir", "calibrate-intrinsics (NoIR)", lambda c, r: stage(c, r, "noir")),
    ),
    render=render,
    score=score,
    headline=headline,
)
