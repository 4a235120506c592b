"""Persons in smoke: one short session per density (light, medium, dense), fused, scored against the truth.

Stages, per density ``D`` (``light``, ``medium``, ``dense``: visibility 10, 4 and 1.5 m for the laser):

- ``sim_smoke_D`` simulates the room in smoke (:func:`lasertherm.sim.smoke.simulate_smoke`, its own sessions
  so the other sections' numbers do not change): one person walking from 1.4 m to 3.4 m while the smoke
  drifts, a second one lying on the floor (below the scan plane: the laser can never range them), the
  55 °C radiator in view; the same persons and paths at every density; and a short session of the same room
  and smoke without anyone (the empty stretch). Written as bags with their truth (``truth.jsonl``: per scan
  every person's bearing, the standing ones' ranges, the visibility);
- ``fuse_smoke_D`` runs :func:`lasertherm.fuse` with the calibrated camera and extrinsics on both, writes
  every result with :class:`lasertherm.JsonlSink` (``smoke/D/detections.jsonl``,
  ``smoke/D/empty/detections.jsonl``) and the overlay pictures of a few walk frames
  (:func:`lasertherm.report.overlay.render_overlay`, what ``fuse --overlay-dir`` draws for every frame,
  named like it ``overlay_<line>.png``), then reads the JSONL back and scores it against
  ``truth.jsonl`` with :func:`lasertherm.evaluation.smoke.score_smoke` (the definitions of
  ``benchmarks/smoke.py``: person seen within 3°, right range within 0.3 m, wrong range, false persons) and
  measures how much of the walking person the laser saw through the smoke: the share of the fused scan's
  beams on the body that returned from it (:func:`lasertherm.evaluation.smoke.body_echo_fraction`; at 0 a
  range could only be invented).

The page shows the table per density, the nearest person's range over time at each density and the
overlays. The sessions are short (the benchmark measures the rates on many seeds); the table is what this
run did, not a rate.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

import lasertherm as lt
from lasertherm.demo.core import Context, DemoSection, ReportInputs, Stage, StageFailedError, StageRecord
from lasertherm.demo.data import _rig
from lasertherm.demo.extrinsics import thermal_camera
from lasertherm.demo.fusion import _extrinsics_for_fusion
from lasertherm.demo.page import SECTION_IDS, embed, na_tile, show_output, stage_state, status
from lasertherm.evaluation.smoke import (
    SEEN_DEG,
    SmokeTally,
    angle_diff_deg,
    body_echo_fraction,
    score_smoke_frame,
)
from lasertherm.fusion.pipeline import FusionResult
from lasertherm.io.files import atomic_write
from lasertherm.io.sessions import read_truth_jsonl, write_session
from lasertherm.report.figures import smoke_range_chart
from lasertherm.report.html import Cell, Report, Section
from lasertherm.report.overlay import render_overlay
from lasertherm.sim.sessions import PersonPath
from lasertherm.sim.smoke import SMOKE_DENSITIES, LyingPerson, simulate_smoke

__all__ = [
    "DENSITIES",
    "GOAL_RIGHT_PCT",
    "GOAL_SEEN_PCT",
    "GOAL_WRONG_PCT",
    "SECTION",
    "SmokeDensityResult",
    "SmokeFrame",
    "read_detections",
    "smoke_table",
]

#: The densities of the section, in order.
DENSITIES = ("light", "medium", "dense")

#: Issue 16's goals (on hidden recordings): persons seen ≥ 95 % at every density, right range per density,
#: wrong ranges ≤ 1 % of the frames, no false person.
GOAL_SEEN_PCT = 95.0
GOAL_RIGHT_PCT = {"light": 98.0, "medium": 90.0, "dense": 40.0}
GOAL_WRONG_PCT = 1.0

#: The walking person's path (range m, bearing °) and the lying person (the same at every density).
#: The lying body (1.6 m across the view at 4 m: -23° to -1°) stays in the image and apart from the walker.
WALK = PersonPath(((1.4, 16.0), (3.4, 8.0)), speed=1.4, pause_s=0.2)
LYING = LyingPerson(4.0, -12.0)


def sim_smoke(ctx: Context, rec: StageRecord, density: str) -> None:
    rig = _rig(ctx)
    if ctx.quick:  # coarser edge supersampling of the static room (the persons are rendered as always)
        rig = replace(rig, thermal_spec=replace(rig.thermal_spec, supersample=4))
    session = simulate_smoke(
        rig, density, paths=[WALK], lying=[LYING], seed=ctx.seed, duration_s=ctx.settings.smoke_duration_s
    )
    kind = f"smoke_{density}"
    files = write_session(session, ctx.fresh(ctx.out / "data" / kind), fmt="bag", name=kind)
    ctx.files[kind] = files
    rec.result = files
    for name in ("bag", "thermal_yaml", "truth_yaml", "truth_csv", "truth_jsonl"):
        p = getattr(files, name)
        if p is not None:
            rec.outputs[name] = Path(p)
    # the empty stretch: the same room and smoke without anyone (its own short session)
    empty = simulate_smoke(
        rig, density, paths=[], lying=[], seed=ctx.seed, duration_s=ctx.settings.smoke_empty_s
    )
    empty_files = write_session(
        empty, ctx.fresh(ctx.out / "data" / f"{kind}_empty"), fmt="bag", name=f"{kind}_empty"
    )
    ctx.files[f"{kind}_empty"] = empty_files
    rec.outputs["empty_bag"] = Path(empty_files.bag)
    if empty_files.truth_jsonl is not None:
        rec.outputs["empty_truth_jsonl"] = Path(empty_files.truth_jsonl)
    vis = [float(r["visibility_m"]) for r in session.truth_rows]
    rec.message = (
        f"{len(session.scans)} scans, {len(session.thermal)} thermal frames, visibility "
        f"{min(vis):.1f}–{max(vis):.1f} m → {Path(files.bag).name}; the empty room: {len(empty.thermal)} "
        f"frames → {Path(empty_files.bag).name}"
    )
    ctx.data.setdefault("sessions", {})[kind] = {
        "scans": len(session.scans),
        "thermal": len(session.thermal),
        "visibility_m": f"{min(vis):.2f}–{max(vis):.2f}",
        "bag": str(files.bag),
    }


def read_detections(path: Path) -> list[dict[str, Any]]:
    """The JSON lines of a ``detections.jsonl``."""
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]


def _truth_of(rows: list[dict[str, Any]], truth: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The truth row of each fused frame: the scan whose stamp is the result's (within 1 µs)."""
    by_ns = {int(t["stamp_ns"]): t for t in truth}
    out = []
    for r in rows:
        ns = round(float(r["stamp"]) * 1e9)
        t = by_ns.get(ns) or min(truth, key=lambda t: abs(int(t["stamp_ns"]) - ns))
        if abs(int(t["stamp_ns"]) - ns) > 1000:
            raise StageFailedError(f"no truth row for the fused frame at {r['stamp']:.6f} s")
        out.append(t)
    return out


def smoke_table(rows: list[dict[str, Any]], truth: list[dict[str, Any]]) -> SmokeTally:
    """The tally of the fused frames ``rows`` (JSONL records) against their scans' truth rows."""
    tally = SmokeTally()
    for r, t in zip(rows, _truth_of(rows, truth), strict=True):
        tally.add(score_smoke_frame([(p["bearing_deg"], p["range_m"]) for p in r["persons"]], t))
    return tally


def _pick_frames(n: int, k: int) -> list[int]:
    """``k`` frames spread over the session: the first, the last and evenly between."""
    if n <= 0:
        return []
    return sorted({round(x) for x in np.linspace(0, n - 1, min(k, n))})


@dataclass
class SmokeFrame:
    """One fused frame of a smoke session against its truth (for the chart and the tests).

    Attributes:
        t_s: seconds since the session's first fused frame. truth_range_m / truth_bearing_deg: the walking
            person's nearest point (NaN: not in view). range_m: the range reported for that person (the
            person within 3° of its bearing nearest to it; NaN: none, or no range). visibility_m: the
            truth's visibility. smoke_detected: fuse's smoke indicator. body_echoes: the share of the fused
            scan's beams on the person that returned from the body (:func:`body_echo_fraction`; NaN
            without a person in view).
    """

    t_s: float
    truth_range_m: float
    truth_bearing_deg: float
    range_m: float
    visibility_m: float
    smoke_detected: bool
    body_echoes: float


@dataclass
class SmokeDensityResult:
    """What ``fuse_smoke_<density>`` found (``rec.result``; also ``ctx.data["smoke"][density]``).

    Attributes:
        density: ``light``, ``medium`` or ``dense``. tally: the :class:`SmokeTally` of both sessions' JSONL
            against their truth (walk_tally, empty_tally: of each; empty_detections / empty_rows: the empty
            room's JSONL and records).
        summary: the run's :class:`lasertherm.FuseSummary`. detections: the JSONL file; rows: its records.
        overlays: ``(JSONL line, PNG path)`` of the overlay pictures written. frames: one
        :class:`SmokeFrame` per JSONL line. camera, extrinsics: the YAML files fused with.
    """

    density: str
    tally: SmokeTally
    summary: Any
    detections: Path
    rows: list[dict[str, Any]]
    overlays: list[tuple[int, Path]]
    frames: list[SmokeFrame]
    camera: Path
    extrinsics: Path
    walk_tally: SmokeTally | None = None
    empty_tally: SmokeTally | None = None
    empty_detections: Path | None = None
    empty_rows: list[dict[str, Any]] | None = None

    @property
    def visibility_m(self) -> tuple[float, float]:
        v = [f.visibility_m for f in self.frames]
        return (min(v), max(v)) if v else (math.nan, math.nan)

    @property
    def body_echoes_median(self) -> float:
        """Median over the frames with the walking person in view of :attr:`SmokeFrame.body_echoes`."""
        v = [f.body_echoes for f in self.frames if math.isfinite(f.body_echoes)]
        return float(np.median(v)) if v else math.nan

    @property
    def blind_frames(self) -> int:
        """Frames whose fused scan has no beam returning from the walking person (body_echoes 0)."""
        return sum(f.body_echoes == 0.0 for f in self.frames)

    @property
    def smoke_frames(self) -> int:
        return sum(f.smoke_detected for f in self.frames)

    @property
    def ranged_blind(self) -> int:
        """Frames with a range for the person although the fused scan has no echo from the body."""
        return sum(f.body_echoes == 0.0 and math.isfinite(f.range_m) for f in self.frames)


def _fuse(bag: Path, camera: Path, extrinsics: Path, detections: Path) -> tuple[Any, list[FusionResult]]:
    """``lasertherm.fuse`` with a :class:`lasertherm.JsonlSink`; the results kept for the overlays."""
    run = lt.fuse(bag, lt.load_camera(camera), lt.load_extrinsics(extrinsics))
    sink = lt.JsonlSink(detections)
    results = []
    try:
        for res in run:
            sink.write(res)
            results.append(res)
    except BaseException:
        sink.abort()
        raise
    sink.close()
    return run.summary, results


def _write_overlays(results: list[FusionResult], folder: Path, k: int) -> list[tuple[int, Path]]:
    """Overlays (``render_overlay``, as ``fuse --overlay-dir``) of ``k`` frames: ``overlay_<line>.png``."""
    folder.mkdir()
    out = []
    for i in _pick_frames(len(results), k):
        res = results[i]
        if res.frame is None:
            continue
        ok, buf = cv2.imencode(".png", render_overlay(res.frame, res))
        if ok:
            path = folder / f"overlay_{i:06d}.png"
            with atomic_write(path, "wb") as fh:
                fh.write(buf.tobytes())
            out.append((i, path))
    return out


def _frames(
    rows: list[dict[str, Any]], truth_rows: list[dict[str, Any]], results: list[FusionResult]
) -> list[SmokeFrame]:
    t0 = float(rows[0]["stamp"]) if rows else 0.0
    out = []
    for row, t, res in zip(rows, truth_rows, results, strict=True):
        r, b = _nan(t.get("nearest_range_m")), _nan(t.get("nearest_bearing_deg"))
        echoes = math.nan
        if math.isfinite(r) and res.scan is not None:
            echoes = body_echo_fraction(res.scan, r, b)
        out.append(
            SmokeFrame(
                t_s=float(row["stamp"]) - t0,
                truth_range_m=r,
                truth_bearing_deg=b,
                range_m=_reported_range(row, b),
                visibility_m=_nan(t.get("visibility_m")),
                smoke_detected=bool((row.get("smoke") or {}).get("detected", False)),
                body_echoes=echoes,
            )
        )
    return out


def stage_fuse_smoke(ctx: Context, rec: StageRecord, density: str) -> None:
    files = ctx.need(f"smoke_{density}", f"{density}-smoke bag")
    camera = thermal_camera(ctx, rec)
    extrinsics = _extrinsics_for_fusion(ctx, rec)
    out = ctx.fresh(ctx.out / "smoke" / density)
    detections, overlay_dir = out / "detections.jsonl", out / "overlays"
    rec.command = [
        "lasertherm", "fuse", str(files.bag), "--camera", str(camera), "--extrinsics", str(extrinsics),
        "-o", str(detections), "--overlay-dir", str(overlay_dir),
    ]  # fmt: skip
    summary, results = _fuse(Path(files.bag), camera, extrinsics, detections)
    overlays = _write_overlays(results, overlay_dir, ctx.settings.smoke_overlays)
    rows = read_detections(detections)  # the numbers on the page are the file's
    truth = read_truth_jsonl(files.truth_jsonl)
    empty_files = ctx.need(f"smoke_{density}_empty", f"{density}-smoke empty-room bag")
    empty_dir = ctx.fresh(out / "empty")
    empty_det = empty_dir / "detections.jsonl"
    _fuse(Path(empty_files.bag), camera, extrinsics, empty_det)
    empty_rows = read_detections(empty_det)
    walk_tally = smoke_table(rows, truth)
    empty_tally = smoke_table(empty_rows, read_truth_jsonl(empty_files.truth_jsonl))
    tally = SmokeTally()
    tally.add(walk_tally)
    tally.add(empty_tally)
    res = SmokeDensityResult(
        density,
        tally,
        summary,
        detections,
        rows,
        overlays,
        _frames(rows, _truth_of(rows, truth), results),
        camera,
        extrinsics,
        walk_tally,
        empty_tally,
        empty_det,
        empty_rows,
    )
    rec.result, rec.stdout = res, summary.format()
    rec.outputs.update({"detections": detections, "overlay_dir": overlay_dir})
    rec.message = f"overlays of {len(overlays)} of {len(rows)} frames (the command draws every frame)"
    ctx.data.setdefault("smoke", {})[density] = res
    for k, v in res.tally.to_dict().items():
        ctx.numbers[f"smoke_{density}_{k}"] = v
    ctx.numbers[f"smoke_{density}_body_echoes_pct"] = 100.0 * res.body_echoes_median
    ctx.numbers[f"smoke_{density}_smoke_frames"] = float(res.smoke_frames)


def _nan(v: Any) -> float:
    return math.nan if v is None else float(v)


def _reported_range(row: dict[str, Any], bearing_deg: float) -> float:
    """The range reported for the person at ``bearing_deg`` (the person within 3° of it nearest to it), NaN
    if none or no range."""
    if not math.isfinite(bearing_deg):
        return math.nan
    close = [(angle_diff_deg(p["bearing_deg"], bearing_deg), p) for p in row["persons"]]
    close = [c for c in close if c[0] <= SEEN_DEG]
    if not close:
        return math.nan
    p = min(close, key=lambda c: float(c[0]))[1]
    return math.nan if p["range_m"] is None else float(p["range_m"])


def _pct(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{x:.0f} %"


INTRO = (
    "The room in light, medium and dense smoke (laser visibility 10, 4 and 1.5 m, drifting): a 905 nm "
    "laser gets echoes from the smoke before the body, or nothing, while the thermal camera sees the "
    "persons almost unchanged. One person walks from 1.4 m to 3.4 m, a second lies on the floor below the"
    " scan plane, the 55 °C radiator is in view; then the same room and smoke without anyone (the empty "
    "stretch). lasertherm.fuse reports every person found in the thermal image with a bearing and its "
    "extent, and a range only from a solid surface of returns (range_m null otherwise, never a guess). "
    "Scored against the simulator's truth with the definitions of benchmarks/smoke.py "
    "(lasertherm.evaluation.smoke): seen = a person reported within 3° of a true one; right range = the "
    "nearest standing person's range within 0.3 m; wrong = a range more than 0.3 m from every standing "
    "person within 5° of its bearing (the lying person can have none); false = a person more than 5° from"
    " every true one. Short sessions: docs/fusion.md gives the benchmark's rates over many."
)

HEADERS = [
    "density",
    "visibility (truth)",
    "frames (walk + empty room)",
    "persons seen",
    "right range",
    "no range",
    "wrong range",
    "false persons",
    "body beams echoing",
    "smoke flagged",
    "false in the empty room",
]

CAPTION = (
    "Per density: persons seen (of the persons in view, summed over frames); right range and no range (of "
    "the frames with the walking person in view); wrong range and false persons (frames, of all frames); "
    "body beams echoing: the median share of the fused scan's beams on the walking person that return within "
    "0.3 m of its nearest point (how much of the body the laser saw through the smoke; frames with none: a "
    "range there could only be invented); smoke flagged: fuse's smoke indicator (walk frames); false in the "
    "empty room: frames of the same room and smoke without anyone (the radiator in view) with a person."
)


def _row(res: SmokeDensityResult) -> list[Cell]:
    t = res.tally
    lo, hi = res.visibility_m
    return [
        res.density,
        f"{lo:.1f}–{hi:.1f} m",
        f"{len(res.frames)} + {t.empty_frames}",
        f"{_pct(t.seen_pct)} ({t.seen}/{t.persons})",
        f"{_pct(t.right_pct)} ({t.right}/{t.range_frames})",
        f"{_pct(t.no_range_pct)} ({t.no_range})",
        f"{_pct(t.wrong_pct)} ({t.wrong})",
        f"{_pct(t.false_pct)} ({t.false})",
        _pct(100.0 * res.body_echoes_median) + f" ({res.blind_frames} frames none)",
        f"{res.smoke_frames} of {len(res.frames)}",
        f"{t.false_empty} of {t.empty_frames}",
    ]


def _not_run(inp: ReportInputs, density: str) -> StageRecord | None:
    """The first of the density's stages that is not ok (None if both are)."""
    for key in (f"sim_smoke_{density}", f"fuse_smoke_{density}"):
        r = inp.recs.get(key)
        if r is None or r.status != "ok":
            return r or StageRecord(key, key, message="not in this run")
    return None


def _person_text(p: dict[str, Any]) -> str:
    rng = "no range" if p["range_m"] is None else f"{p['range_m']:.2f} m"
    ext = p.get("bearing_extent_deg")
    span = f" ({ext[0]:+.1f}…{ext[1]:+.1f}°)" if ext else ""
    return f"{p['bearing_deg']:+.1f}°{span} {rng}"


def _overlays(sec: Section, res: SmokeDensityResult) -> None:
    for i, path in res.overlays:
        row, fr = res.rows[i], res.frames[i]
        persons = ", ".join(_person_text(p) for p in row["persons"]) or "none"
        truth = "not in view" if not math.isfinite(fr.truth_range_m) else f"at {fr.truth_range_m:.2f} m"
        smoke = row.get("smoke") or {}
        embed(
            sec,
            path,
            f"{path.name}: the walking person {truth} (truth), the lying one at {LYING.bearing_deg:+.0f}°; "
            f"reported: {persons}; smoke {'flagged' if smoke.get('detected') else 'not flagged'} "
            f"({100 * float(smoke.get('fraction', 0.0)):.0f} % of the beams)",
            fig_id=f"overlay-smoke-{res.density}-{i}",
            size="half",
        )


def render(rep: Report, inp: ReportInputs) -> None:
    data: dict[str, SmokeDensityResult] = inp.data.get("smoke", {})
    sec = rep.section("Persons in smoke", SECTION_IDS["smoke"])
    sec.paragraph(INTRO)
    rows: list[list[Cell]] = []
    ran = []
    for density in DENSITIES:
        bad = _not_run(inp, density)
        if bad is None and density in data:
            ran.append(density)
            rows.append(_row(data[density]))
        else:
            state = bad.status if bad is not None else "skipped"
            why = bad.message if bad is not None else "no result"
            rows.append([density, f"{state}: {why}", *([None] * (len(HEADERS) - 2))])
    if not ran:
        bad = next((b for b in (_not_run(inp, d) for d in DENSITIES) if b is not None), None)
        if bad is not None:
            stage_state(sec, bad)
        sec.available = False
        return
    sec.table(HEADERS, rows, caption=CAPTION)
    for density in ran:
        n = data[density].ranged_blind
        if n:
            sec.notice(
                f"{density}: a range in {n} frame(s) whose scan has no echo from the body (it came from "
                "the frame's other scans)",
                "info",
            )
    sec.figure(
        smoke_range_chart({d: [asdict(f) for f in data[d].frames] for d in ran}),
        "The walking person's range over time at each density: the truth (line), the range fuse reported "
        "(dots), frames with the person seen but without a range (open circles at the truth), frames whose "
        "scan had no echo from the body (grey band), the visibility (dashed, right axis).",
        fig_id="smoke-ranges",
        size="wide",
    )
    for density in ran:
        res = data[density]
        sec.heading(f"{density.capitalize()} smoke (visibility {SMOKE_DENSITIES[density]:g} m)")
        sec.key_values({"camera used": res.camera, "extrinsics used": res.extrinsics})
        _overlays(sec, res)
        show_output(sec, inp.recs[f"fuse_smoke_{density}"])


def _meets_goals(n: dict[str, float], density: str) -> bool:
    return (
        n[f"smoke_{density}_seen_pct"] >= GOAL_SEEN_PCT
        and n[f"smoke_{density}_right_pct"] >= GOAL_RIGHT_PCT[density]
        and n[f"smoke_{density}_wrong_pct"] <= GOAL_WRONG_PCT
        and n[f"smoke_{density}_false"] == 0
    )


def score(rep: Report, inp: ReportInputs) -> None:
    n = inp.numbers
    ran = [d for d in DENSITIES if f"smoke_{d}_frames" in n]
    if not ran:
        bad = next((b for b in (_not_run(inp, d) for d in DENSITIES) if b is not None), None)
        if bad is not None:
            na_tile(rep, bad, "Persons in smoke", SECTION_IDS["smoke"])
        return
    ok = len(ran) == len(DENSITIES) and all(_meets_goals(n, d) for d in ran)
    seen = " / ".join(_pct(n[f"smoke_{d}_seen_pct"]) for d in ran)
    right = " / ".join(_pct(n[f"smoke_{d}_right_pct"]) for d in ran)
    wrong = sum(int(n[f"smoke_{d}_wrong"]) for d in ran)
    false = sum(int(n[f"smoke_{d}_false"]) for d in ran)
    rep.score(
        "Persons in smoke",
        f"seen {seen}",
        f"{' / '.join(ran)}: right range {right} · {wrong} wrong, {false} false frames · goal seen ≥ 95 %, "
        "right ≥ 98 / 90 / 40 %, wrong ≤ 1 %, 0 false",
        status=status(ok, inp.quick),
        target=SECTION_IDS["smoke"],
    )


def headline(n: dict[str, float]) -> list[str]:
    ran = [d for d in DENSITIES if f"smoke_{d}_frames" in n]
    if not ran:
        return []
    parts = [
        f"{d} seen {_pct(n[f'smoke_{d}_seen_pct'])}, right range {_pct(n[f'smoke_{d}_right_pct'])}, "
        f"wrong {int(n[f'smoke_{d}_wrong'])}, false {int(n[f'smoke_{d}_false'])} (in the empty room "
        f"{int(n[f'smoke_{d}_false_empty'])} of {int(n[f'smoke_{d}_empty_frames'])})"
        for d in ran
    ]
    return ["smoke: " + "; ".join(parts) + " (frames)"]


def _stages(density: str) -> tuple[Stage, Stage]:
    def sim(c: Context, r: StageRecord) -> None:
        sim_smoke(c, r, density)

    def fuse(c: Context, r: StageRecord) -> None:
        stage_fuse_smoke(c, r, density)

    return (
        Stage(f"sim_smoke_{density}", f"simulate: {density}-smoke session", sim),
        Stage(f"fuse_smoke_{density}", f"fuse ({density} smoke)", fuse),
    )


SECTION = DemoSection(
    "smoke",
    stages=tuple(st for density in DENSITIES for st in _stages(density)),
    render=render,
    score=score,
    headline=headline,
)
