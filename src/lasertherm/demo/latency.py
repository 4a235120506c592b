"""Late thermal stamps on a turning rig: the delay estimated, and fusion with and without it.

Stages: ``sim_turning`` simulates the rig turning to and fro at up to 63 °/s with frames stamped 65 ms after
their exposure (:func:`lasertherm.sim.turning.simulate_turning`, its own session so the other sections'
numbers do not change); ``time_offset`` runs :func:`lasertherm.api.latency.time_offset_bag` (``lasertherm
time-offset``) with the calibrated camera and extrinsics and writes ``offset.yaml``; ``fuse_turning`` runs
:func:`lasertherm.fuse_to_files` twice, with the delay ignored and with ``--thermal-latency offset.yaml``,
and compares both with the truth file (persons in view per scan and per exposure). The page shows the
alignment score against the delay and the overlays of one frame before and after.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from lasertherm.api.fusion_run import fuse_to_files
from lasertherm.api.latency import time_offset_bag
from lasertherm.demo.core import Context, DemoSection, ReportInputs, Stage, StageRecord
from lasertherm.demo.data import _rig, _write
from lasertherm.demo.extrinsics import thermal_camera
from lasertherm.demo.fusion import _extrinsics_for_fusion
from lasertherm.demo.intrinsics import pngs
from lasertherm.demo.page import SECTION_IDS, embed, na_tile, show_output, stage_state, status
from lasertherm.io.camera_yaml import load_camera_yaml
from lasertherm.io.extrinsics_yaml import load_extrinsics
from lasertherm.io.files import dump_yaml, load_yaml, write_text_atomic
from lasertherm.report.figures import figure_png
from lasertherm.report.html import Report

__all__ = ["SECTION", "score_persons"]

TURN_DEG_S = 63.0
LATENCY_S = 0.065
GOAL_ERR_MS = 5.0
GOAL_FOUND_PCT = 95.0


def sim_turning(ctx: Context, rec: StageRecord) -> None:
    rig = _rig(ctx)
    kw: dict[str, Any] = {"duration_s": 6.0}
    if ctx.quick:  # a small session: 1.5 s, 0.2° beams, coarser edge supersampling
        rig = replace(rig, laser=replace(rig.laser, n_beams=1800, footprint=rig.laser.footprint * 2))
        kw = {"duration_s": 1.5, "thermal_supersample": 2}
    from lasertherm.sim.turning import simulate_turning

    session = simulate_turning(rig, turn_deg_s=TURN_DEG_S, thermal_latency_s=LATENCY_S, seed=ctx.seed, **kw)
    _write(ctx, rec, "turning", session)


def stage_time_offset(ctx: Context, rec: StageRecord) -> None:
    files = ctx.need("turning", "turning-rig bag")
    camera = thermal_camera(ctx, rec)
    extrinsics = _extrinsics_for_fusion(ctx, rec)
    out = ctx.fresh(ctx.out / "latency")
    offset = out / "offset.yaml"
    rec.command = [
        "lasertherm", "time-offset", str(files.bag), "--camera", str(camera), "--extrinsics", str(extrinsics),
        "-o", str(offset),
    ]  # fmt: skip
    est = time_offset_bag(files.bag, load_camera_yaml(camera), load_extrinsics(extrinsics))
    data = est.to_dict()
    data["bag"] = str(files.bag)
    write_text_atomic(offset, "# lasertherm time-offset (demo)\n" + dump_yaml(data))
    rec.result, rec.outputs["offset"] = est, offset
    rec.stdout = (
        f"thermal latency: {est.thermal_latency_s * 1e3:.1f} ms ± {est.sigma_s * 1e3:.1f} ms from "
        f"{est.n_frames} frames; rig turned up to {est.peak_turn_deg_s:.0f} deg/s (yaw from {est.yaw_source})"
    )
    written = load_yaml(offset)  # the numbers on the page are the file's
    truth = float(load_yaml(files.truth_yaml)["thermal_latency_s"])
    ctx.numbers["latency_ms"] = 1e3 * float(written["thermal_latency_s"])
    ctx.numbers["latency_sigma_ms"] = 1e3 * float(written["thermal_latency_sigma_s"])
    ctx.numbers["latency_truth_ms"] = 1e3 * truth
    ctx.numbers["latency_err_ms"] = ctx.numbers["latency_ms"] - 1e3 * truth
    ctx.data["latency"] = {
        "offset": str(offset),
        "delays_ms": [1e3 * float(d) for d in est.delays_s],
        "score": [float(v) for v in est.score],
        "camera": str(camera),
        "extrinsics": str(extrinsics),
    }


def _xy(r: float, b_deg: float) -> np.ndarray:
    b = math.radians(b_deg)
    return np.array([r * math.cos(b), r * math.sin(b)])


def score_persons(rows: list[dict[str, Any]], truth: list[dict[str, Any]], key: str) -> dict[str, float]:
    """Persons in view found (a laser range within 0.3 m of the true nearest point), false detections (no
    person within 0.5 m; one without a range: bearing farther from every person than its half-width, 0.25 m,
    plus 1°) and the nearest-person bias, against the truth row nearest in time (``key``: ``exposure_ns``
    for results at the exposure instant, ``stamp_ns`` for results at the scan's stamp)."""
    times = np.array([t[key] for t in truth], dtype=np.int64)
    n_truth = n_found = n_false = 0
    bias: list[float] = []
    per_frame: list[int] = []
    for row in rows:
        t = truth[int(np.argmin(np.abs(times - round(float(row["stamp"]) * 1e9))))]
        ranged = [p for p in row["persons"] if p["range_m"] is not None]
        dets = [_xy(p["range_m"], p["bearing_deg"]) for p in ranged]
        found_here = 0
        for r, b in t["persons"]:
            n_truth += 1
            hit = any(float(np.linalg.norm(d - _xy(r, b))) < 0.3 for d in dets)
            n_found += hit
            found_here += hit
        false_here = sum(
            all(float(np.linalg.norm(d - _xy(r, b))) > 0.5 for r, b in t["all_persons"]) for d in dets
        ) + sum(
            all(
                abs(p["bearing_deg"] - b) > math.degrees(math.atan2(0.25, r)) + 1.0
                for r, b in t["all_persons"]
            )
            for p in row["persons"]
            if p["range_m"] is None
        )
        n_false += false_here
        per_frame.append(found_here - false_here - len(t["persons"]))
        if t["persons"] and ranged:
            k = int(np.argmin([r for r, _ in t["persons"]]))
            near = min(ranged, key=lambda p: float(p["range_m"]))
            if float(np.linalg.norm(_xy(near["range_m"], near["bearing_deg"]) - _xy(*t["persons"][k]))) < 0.3:
                bias.append(float(near["range_m"]) - float(t["persons"][k][0]))
    return {
        "found_pct": 100.0 * n_found / max(n_truth, 1),
        "n_in_view": float(n_truth),
        "false": float(n_false),
        "bias_cm": 100.0 * float(np.mean(bias)) if bias else math.nan,
        "per_frame": per_frame,  # type: ignore[dict-item]
    }


def stage_fuse_turning(ctx: Context, rec: StageRecord) -> None:
    files = ctx.need("turning", "turning-rig bag")
    lat = ctx.data.get("latency")
    if lat is None:
        from lasertherm.demo.core import StageSkippedError

        raise StageSkippedError("needs the estimated delay (time-offset)")
    camera, extrinsics = load_camera_yaml(lat["camera"]), load_extrinsics(lat["extrinsics"])
    truth = load_yaml(files.truth_yaml)
    out = ctx.out / "latency"
    results: dict[str, Any] = {}
    summaries = []
    for mode, latency in (("ignored", None), ("with_delay", lat["offset"])):
        d = ctx.fresh(out / mode)
        det, ov = d / "detections.jsonl", d / "overlays"
        summary = fuse_to_files(
            files.bag,
            camera,
            extrinsics,
            det,
            overlay_dir=ov,
            thermal_latency=None if latency is None else float(load_yaml(latency)["thermal_latency_s"]),
        )
        rows = [json.loads(line) for line in det.read_text(encoding="utf-8").splitlines() if line.strip()]
        sc = score_persons(rows, truth["scans"] if latency is None else truth["frames"],
                           "stamp_ns" if latency is None else "exposure_ns")  # fmt: skip
        results[mode] = {"score": sc, "overlays": [str(p) for p in pngs(ov)], "detections": str(det)}
        summaries.append(f"[{mode}] " + summary.format())
        if latency is not None:  # the command of this stage; the run without the delay is in rec.result
            rec.outputs["detections"] = det
        for k in ("found_pct", "false", "bias_cm", "n_in_view"):
            ctx.numbers[f"turning_{mode}_{k}"] = float(sc[k])
    rec.command = [
        "lasertherm", "fuse", str(files.bag), "--camera", lat["camera"], "--extrinsics", lat["extrinsics"],
        "-o", str(out / "with_delay" / "detections.jsonl"),
        "--overlay-dir", str(out / "with_delay" / "overlays"), "--thermal-latency", lat["offset"],
    ]  # fmt: skip
    rec.stdout = "\n".join(summaries)
    rec.result = results
    ctx.data["latency_fusion"] = results


def _score_chart(delays_ms: list[float], score: list[float], est_ms: float, truth_ms: float) -> bytes:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 2.8))
    ax = fig.add_subplot(111)
    ax.plot(delays_ms, score, color="#1f6feb", lw=1.5, label="alignment score")
    ax.axvline(truth_ms, color="#2da44e", ls="--", lw=1.2, label=f"truth {truth_ms:.1f} ms")
    ax.axvline(est_ms, color="#cf222e", ls=":", lw=1.5, label=f"estimate {est_ms:.1f} ms")
    ax.set_xlabel("thermal delay τ [ms] (frame exposed τ before its stamp)")
    ax.set_ylabel("mean |∂T/∂u| at depth edges [K/px]")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return figure_png(fig)


def render(rep: Report, inp: ReportInputs) -> None:
    recs, data, n = inp.recs, inp.data, inp.numbers
    sec = rep.section("Late thermal stamps on a turning rig", SECTION_IDS["latency"])
    sec.paragraph(
        f"The rig turns to and fro at up to {TURN_DEG_S:g} °/s and the thermal driver stamps each frame "
        f"{LATENCY_S * 1e3:g} ms after its exposure (the simulator's truth). lasertherm time-offset turns "
        "the scans to each candidate exposure instant (the rig's yaw from scan-to-scan matching) and scores "
        "how well depth edges of the scan meet temperature edges of the image; fuse --thermal-latency then "
        "pairs each frame with the scan turned to its exposure instant."
    )
    ok = stage_state(sec, recs["time_offset"])
    if ok:
        lat = data["latency"]
        sec.key_values(
            {
                "true delay": f"{n['latency_truth_ms']:.1f} ms",
                "estimated (offset.yaml)": f"{n['latency_ms']:.2f} ms ± {n['latency_sigma_ms']:.2f} ms",
                "error": f"{n['latency_err_ms']:+.2f} ms (goal |error| ≤ {GOAL_ERR_MS:g} ms)",
                "camera / extrinsics used": f"{lat['camera']} / {lat['extrinsics']}",
            }
        )
        sec.figure(
            _score_chart(lat["delays_ms"], lat["score"], n["latency_ms"], n["latency_truth_ms"]),
            "The alignment score against the assumed delay: it peaks where the silhouettes of warm things in "
            "the scan fall on their temperature edges.",
            fig_id="latency-score",
            size="wide",
        )
        show_output(sec, recs["time_offset"])
    sec.heading("Fusion with the delay ignored and with it")
    fused = stage_state(sec, recs["fuse_turning"])
    if fused:
        res = data["latency_fusion"]
        rows: list[list[str | int | float | None]] = []
        for mode, label in (
            ("ignored", "delay ignored (stamps as they are)"),
            ("with_delay", "with the delay"),
        ):
            sc = res[mode]["score"]
            bias = "–" if not math.isfinite(sc["bias_cm"]) else f"{sc['bias_cm']:+.2f}"
            rows.append([label, f"{sc['found_pct']:.1f} %", int(sc["n_in_view"]), int(sc["false"]), bias])
        sec.table(["fusion", "persons in view found", "persons in view", "false persons", "bias [cm]"], rows)
        _before_after(sec, res)
        show_output(sec, recs["fuse_turning"])
    sec.available = ok or fused


def _before_after(sec: Any, res: dict[str, Any]) -> None:
    """The overlays of one frame: the one where ignoring the delay went most wrong."""
    a, b = res["ignored"], res["with_delay"]
    n = min(len(a["overlays"]), len(b["overlays"]), len(a["score"]["per_frame"]))
    if n == 0:
        sec.notice("No overlay pictures were written.", "warn")
        return
    k = int(np.argmin(a["score"]["per_frame"][:n]))
    embed(sec, Path(a["overlays"][k]), f"frame {k}, the delay ignored", fig_id="latency-before", size="half")
    embed(sec, Path(b["overlays"][k]), f"frame {k}, with the delay", fig_id="latency-after", size="half")


def score(rep: Report, inp: ReportInputs) -> None:
    n = inp.numbers
    if "latency_err_ms" not in n:
        na_tile(rep, inp.recs["time_offset"], "Thermal delay", SECTION_IDS["latency"])
        return
    found = n.get("turning_with_delay_found_pct", math.nan)
    false = n.get("turning_with_delay_false", math.nan)
    ok = abs(n["latency_err_ms"]) <= GOAL_ERR_MS and found >= GOAL_FOUND_PCT and false == 0
    rep.score(
        "Thermal delay",
        f"{n['latency_ms']:.1f} ms",
        f"truth {n['latency_truth_ms']:.1f} ms · with it {found:.0f} % of persons found, {false:.0f} false · "
        f"ignored {n.get('turning_ignored_found_pct', math.nan):.0f} %, "
        f"{n.get('turning_ignored_false', math.nan):.0f} false · goal ≤ {GOAL_ERR_MS:g} ms, ≥ 95 %, 0 false",
        status=status(ok, inp.quick),
        target=SECTION_IDS["latency"],
    )


def headline(n: dict[str, float]) -> list[str]:
    if "latency_err_ms" not in n:
        return []
    return [
        (
            f"thermal delay: {n['latency_ms']:.1f} ms estimated, truth {n['latency_truth_ms']:.1f} ms; "
            f"persons in view found {n.get('turning_with_delay_found_pct', math.nan):.0f} % with it, "
            f"{n.get('turning_ignored_found_pct', math.nan):.0f} % with the delay ignored"
        )
    ]


SECTION = DemoSection(
    "latency",
    stages=(
        Stage("sim_turning", "simulate: turning-rig session", sim_turning),
        Stage("time_offset", "time-offset", stage_time_offset),
        Stage("fuse_turning", "fuse (turning rig, without and with the delay)", stage_fuse_turning),
    ),
    render=render,
    score=score,
    headline=headline,
)
