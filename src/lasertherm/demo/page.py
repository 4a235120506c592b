"""The report's frame and shared drawing: number formats, badges, a stage's state, embedded figures, the
pipeline table and the run's metadata (the sections themselves are in the topic modules).

Number formats are fixed here and used for the scorecard, the tables and the printed headline alike, so a
test can find a stage's number in the page by formatting it the same way.
"""

from __future__ import annotations

import os
from pathlib import Path

from lasertherm.demo.core import ReportInputs, StageRecord
from lasertherm.report.figures import compact_image, stage_timings_chart
from lasertherm.report.html import Badge, Cell, FigureSize, Report, Section, Status

__all__ = [
    "FIGURE_CAPTIONS",
    "FIGURE_ORDER",
    "SECTION_IDS",
    "STATUS_BADGE",
    "command_figures",
    "embed",
    "fmt_cm",
    "fmt_deg",
    "fmt_mm",
    "fmt_pct",
    "fmt_px",
    "metadata_section",
    "na_tile",
    "pipeline_section",
    "show_output",
    "stage_state",
    "status",
]


def fmt_pct(x: float) -> str:
    return f"{x:+.3f} %"


def fmt_px(x: float) -> str:
    return f"{x:+.2f} px"


def fmt_deg(x: float) -> str:
    return f"{x:.3f}°"


def fmt_mm(x: float) -> str:
    return f"{x:.1f} mm"


def fmt_cm(x: float) -> str:
    return f"{x:+.2f} cm"


def status(ok: bool | None, quick: bool) -> Status:
    if ok is None:
        return "na"
    if ok:
        return "good"
    return "warn" if quick else "bad"


STATUS_BADGE: dict[str, Status] = {"ok": "good", "failed": "bad", "skipped": "warn"}

SECTION_IDS = {
    "pipeline": "pipeline",
    "intrinsics": "intrinsics",
    "extrinsics_target": "extrinsics-target",
    "extrinsics_noir": "extrinsics-noir",
    "calibration_error": "calibration-error",
    "fusion": "fusion",
    "smoke": "smoke",
    "latency": "latency",
    "agreement": "agreement",
    "metadata": "metadata",
}

FIGURE_CAPTIONS = {
    "detections.png": "Detected circle grids (used views green, rejected red).",
    "per_view_errors.png": "RMS reprojection error per view; rejected views marked.",
    "coverage.png": "Coverage of the views: position, size and skew of the boards in the image.",
    "scan_fits.png": "The scan with the fitted V per still pose (the two wings, apex ×, end points ○), in "
    "the laser frame; the title gives the fitted opening angle.",
    "residuals.png": "Residuals of the joint fit in units of their noise σ: laser points to their triangle's "
    "plane, scan end points to the triangle edges, image edge points to the projected outline.",
}

#: Order of a command's figures in the report (others follow by name); the first of each list is wide.
FIGURE_ORDER = {
    "intrinsics": ["detections.png", "per_view_errors.png", "coverage.png"],
    "extrinsics": ["scan_fits.png", "residuals.png"],
}


def show_output(sec: Section, rec: StageRecord) -> None:
    """The stage's command (what does the same from a shell) and the summary it prints."""
    if rec.command or rec.stdout:
        text = f"$ {rec.command_line}\n{rec.stdout}" if rec.command else rec.stdout
        sec.pre(text.rstrip(), summary=f"what `{rec.title}` reports")
    if rec.stderr.strip() and rec.status != "ok":
        sec.pre(rec.stderr.rstrip()[-6000:], summary="error output", open=True)


def stage_state(sec: Section, rec: StageRecord) -> bool:
    """Fill ``sec`` for a stage that is not ok; return True if the stage is ok."""
    if rec.status == "ok":
        if rec.message:
            sec.notice(rec.message, "warn" if "simulator's" in rec.message else "info")
        return True
    if rec.status == "skipped":
        sec.notice(f"Skipped: {rec.message}", "warn")
        sec.available = False
    else:
        sec.notice(f"Failed: {rec.message}", "warn")
        show_output(sec, rec)
    return False


def embed(
    sec: Section, path: str | os.PathLike[str], caption: str, fig_id: str, size: FigureSize = "auto"
) -> None:
    """Embed an image file a stage wrote; one over 1 MB is shown as JPEG (the file itself is unchanged)."""
    data = Path(path).read_bytes()
    shown = compact_image(data)
    if shown is not data:
        caption = caption.rstrip(".") + f" (shown as JPEG; the original PNG is {path})."
    sec.figure(shown, caption, fig_id, size=size)


def command_figures(sec: Section, figures: list[Path], kind: str, prefix: str) -> None:
    """Embed the PNGs a stage wrote (its report folder), known ones first, with their captions."""
    order = FIGURE_ORDER[kind]
    figs = sorted(figures, key=lambda f: (order.index(f.name) if f.name in order else len(order), f.name))
    n_rest = sum(f.name != order[0] for f in figs)
    for f in figs:
        size: FigureSize = "wide" if f.name == order[0] else ("half" if n_rest > 1 else "auto")
        caption = FIGURE_CAPTIONS.get(f.name, f.stem.replace("_", " "))
        embed(sec, f, caption, fig_id=f"{prefix}-{f.stem}", size=size)


def na_tile(rep: Report, rec: StageRecord, label: str, target: str) -> None:
    """A scorecard tile for a number its stage did not produce (skipped or failed)."""
    why = {"skipped": "skipped", "failed": "failed"}.get(rec.status, rec.status)
    rep.score(label, "n/a", why, status="bad" if rec.status == "failed" else "na", target=target)


def pipeline_section(rep: Report, inp: ReportInputs) -> None:
    records, notes = inp.records, inp.data.get("notes", [])
    sec = rep.section("Pipeline", SECTION_IDS["pipeline"])
    sec.paragraph(
        "The demo simulated recordings with known truth, wrote them as ROS bags, and ran lasertherm's "
        "calibration and fusion (the library functions the commands wrap) on those bags exactly as on a "
        "real recording, writing the files the commands write. Every number below is read back from "
        "those files; the errors against the truth are computed from them and the simulator's truth files."
    )
    rows: list[list[Cell]] = []
    for i, r in enumerate(records, start=1):
        badge = Badge(r.status, STATUS_BADGE[r.status])
        seconds = None if r.key == "report" else round(r.seconds, 1)  # still running while it is drawn
        rows.append([i, r.title, badge, seconds, r.message])
    sec.table(["#", "stage", "status", "time [s]", "note"], rows, precision=1)
    for note in notes:
        sec.notice(note, "warn")
    cmds = [r.command_line for r in records if r.command]
    if cmds:
        sec.pre("\n".join(f"$ {c}" for c in cmds), summary="the same steps as commands, ready to re-run")


def metadata_section(rep: Report, inp: ReportInputs) -> None:
    records, data, seed, quick, settings = inp.records, inp.data, inp.seed, inp.quick, inp.settings
    environment = inp.environment
    sec = rep.section("Run metadata", SECTION_IDS["metadata"])
    meta: dict[str, object] = {
        "seed": seed,
        "mode": "quick" if quick else "full",
        "started": data.get("started", ""),
        "total time": f"{sum(r.seconds for r in records):.1f} s",
    }
    meta.update({f"{k} version" if k not in ("platform", "cpus") else k: v for k, v in environment.items()})
    sec.key_values(meta)
    sec.key_values(
        {
            "intrinsics views simulated": settings.intrinsics_views,
            "extrinsics still poses": settings.extrinsics_poses,
            "still / move time per pose": f"{settings.still_s} s / {settings.move_s} s",
            "fusion walk": "the simulator's persons scenario"
            if settings.fusion_walk_speed is None
            else f"the persons scenario's waypoints at {settings.fusion_walk_speed} m/s",
        },
        caption="session sizes",
    )
    for kind, s in (data.get("sessions") or {}).items():
        sec.key_values(s, caption=f"{kind} session")
    timed = [r for r in records if r.key != "report"]  # the page is drawn while its own stage runs
    sec.figure(
        stage_timings_chart([r.title for r in timed], [r.seconds for r in timed], [r.status for r in timed]),
        "Wall time per stage.",
        fig_id="stage-timings",
    )
