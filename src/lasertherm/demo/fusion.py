"""Fusion: the persons walking at 0.5–10 m and the empty room with the radiator, fused frame by frame.

:func:`lasertherm.fuse_to_files` (what ``lasertherm fuse -o ... --overlay-dir ...`` runs) on each bag with the
calibrated camera and extrinsics (the simulator's, labelled, where a calibration produced none). The
detections are read back from ``detections.jsonl`` and joined with the simulator's truth CSV per scan;
``measurements.csv`` (truth and fused nearest range per frame) is what the agreement stage uses.
"""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from lasertherm.api.fusion_run import fuse_to_files
from lasertherm.demo.core import (
    GOALS,
    METHODS,
    Context,
    DemoSection,
    ReportInputs,
    Stage,
    StageRecord,
    StageSkippedError,
)
from lasertherm.demo.extrinsics import thermal_camera
from lasertherm.demo.intrinsics import pngs
from lasertherm.demo.page import SECTION_IDS, embed, na_tile, show_output, stage_state, status
from lasertherm.io.camera_yaml import load_camera_yaml
from lasertherm.io.extrinsics_yaml import load_extrinsics
from lasertherm.io.files import atomic_write
from lasertherm.report.figures import range_timeline_chart
from lasertherm.report.html import Report, Section

__all__ = ["SECTION", "join_truth", "read_truth_csv"]


def _extrinsics_for_fusion(ctx: Context, rec: StageRecord) -> Path:
    for method in METHODS:
        d = ctx.data.get(f"extrinsics_{method}")
        if d is not None:
            if method != "target":
                ctx.note(rec, f"uses the {method} method's extrinsics (the target method produced none)")
            ctx.data["fusion_extrinsics_method"] = method
            return Path(d["yaml"])
    truth = ctx.files.get("fusion")
    if truth is None:
        raise StageSkippedError("needs an extrinsic calibration")
    ctx.note(rec, "runs on the simulator's true T_camera_laser (no extrinsic calibration was produced)")
    ctx.data["fusion_extrinsics_method"] = "truth"
    return Path(truth.truth_yaml)


def _run_fuse(
    ctx: Context, rec: StageRecord, session: str, what: str, out_name: str
) -> tuple[Any, Path, Path, Path, Path, list[dict[str, Any]]]:
    """Fuse a simulated session's bag into ``OUT_DIR/<out_name>``; returns ``(files, camera, extrinsics,
    out, overlay_dir, rows)`` with the JSONL rows read back."""
    files = ctx.need(session, what)
    camera = thermal_camera(ctx, rec)
    extrinsics = _extrinsics_for_fusion(ctx, rec)
    out = ctx.fresh(ctx.out / out_name)
    detections = out / "detections.jsonl"
    overlay_dir = out / "overlays"
    rec.command = [
        "lasertherm", "fuse", str(files.bag), "--camera", str(camera), "--extrinsics", str(extrinsics),
        "-o", str(detections), "--overlay-dir", str(overlay_dir),
    ]  # fmt: skip
    summary = fuse_to_files(
        files.bag, load_camera_yaml(camera), load_extrinsics(extrinsics), detections, overlay_dir=overlay_dir
    )
    rec.result, rec.stdout = summary, summary.format()
    rec.outputs.update({"detections": detections, "overlay_dir": overlay_dir})
    rows = [json.loads(line) for line in detections.read_text(encoding="utf-8").splitlines() if line.strip()]
    return files, camera, extrinsics, out, overlay_dir, rows


def stage_fuse(ctx: Context, rec: StageRecord) -> None:
    """The persons walking: detections joined with the truth, the detection rate, ``measurements.csv``."""
    files, camera, extrinsics, out, overlay_dir, rows = _run_fuse(ctx, rec, "fusion", "persons bag", "fusion")
    pairs = join_truth(rows, read_truth_csv(Path(files.truth_csv)))
    ctx.data["fusion"] = {
        "detections": rows,
        "pairs": pairs,
        "overlays": pngs(overlay_dir),
        "extrinsics": str(extrinsics),
        "camera": str(camera),
    }
    with_person = [p for p in pairs if p["truth_n"] > 0]
    found = [p for p in with_person if p["n_detected"] > 0]
    empty = [p for p in pairs if p["truth_n"] == 0]
    false_frames = [p for p in empty if p["n_detected"] > 0]
    ctx.numbers["fusion_frames"] = float(len(rows))
    ctx.numbers["fusion_blind_zone_m"] = float(rec.result.blind_zone_m)
    ctx.numbers["fusion_frames_with_person"] = float(len(with_person))
    if with_person:
        ctx.numbers["fusion_detection_pct"] = 100.0 * len(found) / len(with_person)
    ctx.numbers["fusion_empty_frames"] = float(len(empty))
    ctx.numbers["fusion_false_frames"] = float(len(false_frames))
    measurements = out / "measurements.csv"
    _write_measurements(measurements, pairs)
    rec.outputs["measurements"] = measurements


def stage_fuse_radiator(ctx: Context, rec: StageRecord) -> None:
    """The empty room with the 55 °C radiator: the hottest object, and no person may be reported."""
    _files, _camera, _extrinsics, _out, overlay_dir, rows = _run_fuse(
        ctx, rec, "radiator", "radiator-only bag", "fusion_radiator"
    )
    hottest = [r["hottest"] for r in rows if r.get("hottest")]
    ctx.data["fusion_radiator"] = {"detections": rows, "overlays": pngs(overlay_dir), "hottest": hottest}
    ctx.numbers["radiator_frames"] = float(len(rows))
    ctx.numbers["radiator_false_frames"] = float(sum(bool(r.get("persons")) for r in rows))
    if hottest:
        ctx.numbers["radiator_hottest_c"] = float(np.median([h["temperature_c"] for h in hottest]))
        ranged = [h["range_m"] for h in hottest if h["range_m"] is not None]
        ctx.numbers["radiator_hottest_range_m"] = float(np.median(ranged)) if ranged else math.nan


def read_truth_csv(path: Path) -> list[dict[str, float]]:
    with path.open(newline="", encoding="utf-8") as fh:
        out = []
        for row in csv.DictReader(fh):
            out.append({k: _float(v) for k, v in row.items() if k is not None})
        return out


def _float(text: str | None) -> float:
    try:
        return float(text) if text not in (None, "") else math.nan
    except ValueError:
        return math.nan


def join_truth(rows: list[dict[str, Any]], truth_rows: list[dict[str, float]]) -> list[dict[str, Any]]:
    """Pair each fused frame with the truth row of the same scan (nearest stamp within 1 ms).

    Returns dicts: ``index`` (line of the JSONL file), ``stamp`` (s), ``truth_range_m`` (nearest person in
    view, NaN if none), ``range_m`` (the nearest reported person, NaN if none), ``truth_n``, ``n_detected``.
    """
    if not truth_rows:
        return []
    stamps = np.array([t["stamp"] for t in truth_rows], dtype=np.float64)
    pairs = []
    for index, r in enumerate(rows):
        s = float(r["stamp"])
        i = int(np.argmin(np.abs(stamps - s)))
        if abs(stamps[i] - s) > 1e-3:
            continue
        t = truth_rows[i]
        persons = r.get("persons") or []
        nearest = min((float(p["range_m"]) for p in persons if p["range_m"] is not None), default=math.nan)
        n_true = t.get("n_persons", math.nan)
        pairs.append(
            {
                "index": index,
                "stamp": s,
                "truth_range_m": float(t.get("nearest_range_m", math.nan)),
                "range_m": nearest,
                "truth_n": int(n_true) if np.isfinite(n_true) else 0,
                "n_detected": len(persons),
            }
        )
    return pairs


def _write_measurements(path: Path, pairs: list[dict[str, Any]]) -> None:
    with atomic_write(path, "w") as fh:
        w = csv.writer(fh)
        w.writerow(["stamp", "truth_range_m", "range_m", "truth_n_persons", "n_persons"])
        for p in pairs:
            w.writerow(
                [
                    f"{p['stamp']:.9f}",
                    "" if not np.isfinite(p["truth_range_m"]) else repr(p["truth_range_m"]),
                    "" if not np.isfinite(p["range_m"]) else repr(p["range_m"]),
                    p["truth_n"],
                    p["n_detected"],
                ]
            )


def _pick_overlays(
    pairs: list[dict[str, Any]], overlays: list[Path], k: int
) -> list[tuple[Path, dict[str, Any]]]:
    """Overlay pictures of frames with a detected person, spread over the true distances (``k`` of them).

    ``fuse --overlay-dir`` names the picture of the ``i``-th fused frame ``overlay_<i:06d>.png`` (the ``i``-th
    line of the JSONL file).
    """
    by_index: dict[int, Path] = {}
    for f in overlays:
        m = re.fullmatch(r"overlay_(\d+)", f.stem)
        if m:
            by_index[int(m.group(1))] = f
    cands = []
    for p in pairs:
        pic = by_index.get(int(p["index"]))
        if pic is not None and p["n_detected"] > 0 and np.isfinite(p["truth_range_m"]):
            cands.append((float(p["truth_range_m"]), pic, p))
    if not cands:
        return []
    cands.sort(key=lambda c: c[0])
    ranges = np.array([c[0] for c in cands])
    chosen: list[int] = []
    for g in np.linspace(ranges.min(), ranges.max(), min(k, len(cands))):
        for o in np.argsort(np.abs(ranges - g), kind="stable"):
            if int(o) not in chosen:
                chosen.append(int(o))
                break
    return [(cands[j][1], cands[j][2]) for j in sorted(chosen)]


def render(rep: Report, inp: ReportInputs) -> None:
    recs, data, n, k = inp.recs, inp.data, inp.numbers, inp.settings.n_overlays
    sec = rep.section("Fusion: persons at several distances", SECTION_IDS["fusion"])
    persons_ok = _fusion_persons(sec, recs["fuse"], data, n, k)
    sec.heading("The empty room with the radiator")
    sec.paragraph(
        "lasertherm.fuse on a recording of the room with only the 55 °C radiator in view: the paper's "
        "hottest-object "
        "rule finds the radiator; no person may be reported."
    )
    radiator_ok = stage_state(sec, recs["fuse_radiator"])
    if radiator_ok:
        d = data["fusion_radiator"]
        sec.key_values(
            {
                "fused frames": int(n.get("radiator_frames", 0)),
                "frames with a (false) person": int(n.get("radiator_false_frames", 0)),
                "hottest object (median)": _hottest_text(n),
            }
        )
        if d["overlays"]:
            f = d["overlays"][len(d["overlays"]) // 2]
            embed(
                sec,
                f,
                f"{f.name}: the radiator is the hottest object, and no person",
                fig_id="overlay-radiator",
                size="half",
            )
        show_output(sec, recs["fuse_radiator"])
    sec.available = persons_ok or radiator_ok


def _hottest_text(n: dict[str, float]) -> str:
    if "radiator_hottest_c" not in n:
        return "–"
    return f"{n['radiator_hottest_c']:.1f} °C at {n['radiator_hottest_range_m']:.2f} m"


def _fusion_persons(
    sec: Section, rec: StageRecord, data: dict[str, Any], n: dict[str, float], k: int
) -> bool:
    """The persons recording: numbers, timeline, overlays. Returns whether the stage ran."""
    sec.paragraph(
        "lasertherm.fuse (the fuse command) on the simulated bag of persons walking at 0.5–10 m: every beam "
        "in the camera's view gets the "
        "temperature of its pixel; warm clusters in the human band with a plausible width are persons, "
        "reported with the distance to the nearest point of the body. Overlays as the command drew them."
    )
    if not stage_state(sec, rec):
        return False
    d = data["fusion"]
    pairs = d["pairs"]
    sec.key_values(
        {
            "fused frames": int(n.get("fusion_frames", 0)),
            "frames with a person in view (truth)": int(n.get("fusion_frames_with_person", 0)),
            "person detected in": f"{n['fusion_detection_pct']:.1f} %"
            if "fusion_detection_pct" in n
            else "–",
            "frames without a person (truth)": int(n.get("fusion_empty_frames", 0)),
            "frames with a false person": int(n.get("fusion_false_frames", 0)),
            "blind zone (reported by fuse)": f"{n['fusion_blind_zone_m']:.2f} m"
            if "fusion_blind_zone_m" in n
            else "–",
            "extrinsics used": d["extrinsics"],
            "camera used": d["camera"],
        }
    )
    if pairs:
        t0 = pairs[0]["stamp"]
        sec.figure(
            range_timeline_chart(
                [p["stamp"] - t0 for p in pairs],
                [p["truth_range_m"] for p in pairs],
                [p["range_m"] for p in pairs],
                n.get("fusion_blind_zone_m"),
            ),
            "Nearest person over time: the simulator's truth (line) and what fuse reported (dots).",
            fig_id="fusion-timeline",
            size="wide",
        )
    picks = _pick_overlays(pairs, d["overlays"], k)
    for j, (f, p) in enumerate(picks, start=1):
        embed(
            sec,
            f,
            f"{f.name}: true range {p['truth_range_m']:.2f} m, reported "
            + (f"{p['range_m']:.2f} m, " if np.isfinite(p["range_m"]) else "no range, ")
            + f"{p['n_detected']} person(s)",
            fig_id=f"overlay-{j}",
            size="half",
        )
    if not picks:
        sec.notice("No overlay picture with a detected person was written.", "warn")
    show_output(sec, rec)
    return True


def score(rep: Report, inp: ReportInputs) -> None:
    n = inp.numbers
    if "fusion_detection_pct" not in n:
        na_tile(rep, inp.recs["fuse"], "Person detection rate", SECTION_IDS["fusion"])
        return
    d = n["fusion_detection_pct"]
    false = int(n.get("fusion_false_frames", 0) + n.get("radiator_false_frames", 0))
    empty = int(n.get("fusion_empty_frames", 0) + n.get("radiator_frames", 0))
    rep.score(
        "Person detection rate",
        f"{d:.1f} %",
        f"of {int(n['fusion_frames_with_person'])} frames with a person in view · {false} false in "
        f"{empty} frames without a person · goal ≥ 99 %, 0 false",
        status=status(d >= GOALS["detection_pct"] and false == 0, inp.quick),
        target=SECTION_IDS["fusion"],
    )


def headline(n: dict[str, float]) -> list[str]:
    if "fusion_detection_pct" not in n:
        return []
    false = int(n.get("fusion_false_frames", 0) + n.get("radiator_false_frames", 0))
    empty = int(n.get("fusion_empty_frames", 0) + n.get("radiator_frames", 0))
    return [
        (
            f"fusion: person detected in {n['fusion_detection_pct']:.1f} % of frames with a person in view; "
            f"a false person in {false} of {empty} frames without one"
        )
    ]


SECTION = DemoSection(
    "fusion",
    stages=(
        Stage("fuse", "fuse", stage_fuse),
        Stage("fuse_radiator", "fuse (radiator only)", stage_fuse_radiator),
    ),
    render=render,
    score=score,
    headline=headline,
)
