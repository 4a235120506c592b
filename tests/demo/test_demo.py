"""The demo end to end on a SMALL simulated session (quick mode; data simulated by lasertherm.sim).

One run of :func:`lasertherm.demo.run_demo` (module fixture) renders the report; the tests check that every
section and figure is there, that the figures are the files the stages wrote, and that the numbers in the
page are the ones in the stages' result objects and output files (read here from the files and the results,
independently of the demo's own bookkeeping). A stage that failed or was skipped must be shown as such,
never faked; each stage's command line is one the CLI accepts.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import math
import re
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import yaml

from lasertherm.demo import (
    SECTION_IDS,
    STAGES,
    DemoResult,
    fmt_cm,
    fmt_deg,
    fmt_mm,
    fmt_pct,
    fmt_px,
    run_demo,
)

STAGE_SECTION = {
    "intrinsics": "intrinsics",
    "intrinsics_noir": "intrinsics",
    "extrinsics_target": "extrinsics-target",
    "extrinsics_noir": "extrinsics-noir",
    "fuse": "fusion",
    "time_offset": "latency",
    "fuse_turning": "latency",
    "agreement": "agreement",
}


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> DemoResult:
    return run_demo(tmp_path_factory.mktemp("demo"), seed=0, quick=True, progress=False)


@pytest.fixture(scope="module")
def page(demo: DemoResult) -> str:
    assert demo.report is not None, demo.stage("report").stderr
    return demo.report.read_text(encoding="utf-8")


def text_of(fragment: str) -> str:
    """Visible text of an HTML fragment (tags dropped, entities decoded, whitespace collapsed)."""
    return re.sub(r"\s+", " ", html.unescape(re.sub(r"<[^>]+>", " ", fragment)))


def section(page: str, sid: str) -> str:
    m = re.search(rf'<section class="([^"]*)" id="{re.escape(sid)}">(.*?)</section>', page, re.S)
    assert m, f"section {sid!r} missing"
    return m.group(0)


def tiles(page: str) -> dict[str, str]:
    """Scorecard tile text by the section it links to (several tiles may link to one section)."""
    out: dict[str, str] = {}
    for target, inner in re.findall(r'<a class="score [^"]*" href="#([^"]+)">(.*?)</a>', page, re.S):
        out[target] = out.get(target, "") + " | " + text_of(inner)
    return out


def embedded(page: str, fig_id: str) -> bytes:
    m = re.search(
        rf'<figure class="[^"]*" id="{re.escape(fig_id)}"><img src="data:image/(?:png|jpeg);base64,([^"]+)"',
        page,
    )
    assert m, f"figure {fig_id!r} missing"
    return base64.b64decode(m.group(1))


def same_picture(shown: bytes, path: Path) -> bool:
    """The page shows the file: the same bytes, or (files over 1 MB) a JPEG of the same picture."""
    data = path.read_bytes()
    if shown == data:
        return True
    if len(data) <= 1_000_000 or not shown.startswith(b"\xff\xd8\xff"):
        return False
    a = cv2.imdecode(np.frombuffer(shown, np.uint8), cv2.IMREAD_COLOR).astype(float)
    b = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR).astype(float)
    return a.shape == b.shape and float(np.mean(np.abs(a - b))) < 3.0


def test_no_stage_failed_and_report_written(demo: DemoResult, page: str) -> None:
    bad = {s.key: (s.message, s.stderr[-2000:]) for s in demo.stages if s.status == "failed"}
    assert not bad, bad
    assert [s.key for s in demo.stages] == [k for k, _ in STAGES]
    assert demo.report == demo.out_dir / "report.html"
    assert page.startswith("<!DOCTYPE html>")
    # self-contained: no scripts, no external references
    assert "<script" not in page
    assert not re.search(r"""(src|href)=["'](https?:|//|file:)""", page)


def test_every_section_present(demo: DemoResult, page: str) -> None:
    for sid in SECTION_IDS.values():
        section(page, sid)
        assert f'href="#{sid}"' in page  # table of contents
    for key, sid in STAGE_SECTION.items():
        assert demo.stage(key).status == "ok"
        assert "unavailable" not in section(page, sid).split(">", 1)[0]
        assert "Skipped:" not in text_of(section(page, sid))
    # the pipeline table lists every stage with its status
    pipe = text_of(section(page, "pipeline"))
    for s in demo.stages:
        assert s.title in pipe
    # metadata: seed, versions, timings
    meta = text_of(section(page, "metadata"))
    assert re.search(r"\bseed 0\b", meta)
    assert "lasertherm version" in meta
    assert "numpy version" in meta
    assert embedded(page, "stage-timings").startswith(b"\x89PNG")


@pytest.mark.parametrize(("key", "sim_key", "truth_file"), [
    ("intrinsics", "sim_intrinsics", "thermal_yaml"), ("intrinsics_noir", "sim_intrinsics_noir", "noir_yaml"),
])  # fmt: skip
def test_intrinsics_numbers_are_the_written_ones(
    demo: DemoResult, page: str, key: str, sim_key: str, truth_file: str
) -> None:
    st = demo.stage(key)
    # every module is in this build: a stage that did not run is a failure, not a skip
    assert st.status == "ok", f"intrinsics stage {st.status}: {st.message}"
    cal = st.result  # the library's IntrinsicsCalibration
    sec = text_of(section(page, "intrinsics"))
    summary = json.loads((st.outputs["report_dir"] / "intrinsics.json").read_text())
    assert summary["rms_px"] == pytest.approx(cal.rms_px)
    assert f"{cal.rms_px:.3f} px" in sec
    est = yaml.safe_load(st.outputs["camera_yaml"].read_text())
    K = np.reshape(est["camera_matrix"]["data"], (3, 3))
    assert pytest.approx(cal.camera.K, rel=1e-9) == K  # the YAML holds the result
    for value in (K[0, 0], K[1, 1], K[0, 2], K[1, 2]):
        assert f"{value:.4f}" in sec  # and the report shows the YAML's value
    assert sum(v["status"] == "used" for v in summary["views"]) == cal.views_used
    # scorecard: error against the truth, from the written camera YAML and the simulator's camera YAML
    true = yaml.safe_load(demo.stage(sim_key).outputs[truth_file].read_text())
    Kt = np.reshape(true["camera_matrix"]["data"], (3, 3))
    shown = tiles(page)["intrinsics"] if key == "intrinsics" else sec  # the scorecard shows the thermal one
    fmt4 = "{:.4f}".format
    checks = (
        (fmt_pct, fmt4)[key != "intrinsics"](100 * (K[0, 0] - Kt[0, 0]) / Kt[0, 0]),
        (fmt_pct, fmt4)[key != "intrinsics"](100 * (K[1, 1] - Kt[1, 1]) / Kt[1, 1]),
        (fmt_px, fmt4)[key != "intrinsics"](K[0, 2] - Kt[0, 2]),
        (fmt_px, fmt4)[key != "intrinsics"](K[1, 2] - Kt[1, 2]),
    )
    for text in checks:
        assert text in shown
    # every figure the command wrote is embedded unchanged
    figs = sorted(st.outputs["report_dir"].glob("*.png"))
    assert figs
    for f in figs:
        assert same_picture(embedded(page, f"{key.replace('_', '-')}-{f.stem}"), f)


def _rotation_deg(A: np.ndarray, B: np.ndarray) -> float:
    c = (np.trace(A[:3, :3].T @ B[:3, :3]) - 1) / 2
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


@pytest.mark.parametrize("method", ["target", "noir"])
def test_extrinsics_numbers_are_the_written_ones(demo: DemoResult, page: str, method: str) -> None:
    st = demo.stage(f"extrinsics_{method}")
    # every module is in this build: a stage that did not run is a failure, not a skip
    assert st.status == "ok", f"extrinsics {method} stage {st.status}: {st.message}"
    out = yaml.safe_load(st.outputs["extrinsics_yaml"].read_text())
    T = np.asarray(out["T_camera_laser"], dtype=float)
    sec = text_of(section(page, f"extrinsics-{method}"))
    for v in T[:3].ravel():
        assert f"{v:.6f}" in sec
    truth = yaml.safe_load(demo.stage("sim_extrinsics").outputs["truth_yaml"].read_text())
    Tt = np.asarray(truth["T_camera_laser"], dtype=float)
    rot = fmt_deg(_rotation_deg(T, Tt))
    trans = fmt_mm(1000 * float(np.linalg.norm(T[:3, 3] - Tt[:3, 3])))
    err = text_of(section(page, "calibration-error"))
    assert rot in err
    assert trans in err
    assert rot in tiles(page)["calibration-error"]
    assert trans in tiles(page)["calibration-error"]
    assert embedded(page, "calibration-error-chart").startswith(b"\x89PNG")
    for f in sorted(st.outputs["report_dir"].glob("*.png")):
        assert same_picture(embedded(page, f"extrinsics-{method}-{f.stem}"), f)


def _truth_rows(path: Path) -> list[dict[str, Any]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_fusion_section_numbers_and_overlays(demo: DemoResult, page: str) -> None:
    st = demo.stage("fuse")
    # every module is in this build: a stage that did not run is a failure, not a skip
    assert st.status == "ok", f"fuse stage {st.status}: {st.message}"
    sec_html = section(page, "fusion")
    sec = text_of(sec_html)
    summary = st.result  # the library's FuseSummary
    assert f"{summary.blind_zone_m:.2f} m" in sec
    # detection rate recomputed here from detections.jsonl and the simulator's truth CSV
    rows = [json.loads(line) for line in st.outputs["detections"].read_text().splitlines() if line.strip()]
    assert len(rows) == summary.frames_fused > 0
    assert sum(bool(r["persons"]) for r in rows) == summary.frames_with_person
    truth = {
        round(float(r["stamp"]), 3): r for r in _truth_rows(demo.stage("sim_fusion").outputs["truth_csv"])
    }
    seen = found = 0
    for r in rows:
        t = truth.get(round(float(r["stamp"]), 3))
        if t is not None and int(float(t["n_persons"])) > 0:
            seen += 1
            found += bool(r["persons"])
    assert seen > 0
    assert f"{100 * found / seen:.1f} %" in tiles(page)["fusion"]
    # overlay pictures at several distances: files written by fuse --overlay-dir, embedded unchanged
    overlay_files = sorted(st.outputs["overlay_dir"].glob("overlay_*.png"))
    ids = re.findall(r'id="(overlay-\d+)"', sec_html)
    assert len(ids) >= min(3, len(overlay_files))
    for fid in ids:
        assert any(same_picture(embedded(page, fid), f) for f in overlay_files)
    assert embedded(page, "fusion-timeline").startswith(b"\x89PNG")


def test_latency_section_numbers_are_the_written_ones(demo: DemoResult, page: str) -> None:
    """The turning rig: the delay on the page is offset.yaml's, within 5 ms of the truth file's; with it,
    the persons in view are found (recomputed here from detections.jsonl and truth.yaml) and none is false;
    with the delay ignored fewer are found or false ones appear; the score curve and before/after overlays
    are embedded."""
    from lasertherm.demo.latency import score_persons

    st, fz = demo.stage("time_offset"), demo.stage("fuse_turning")
    assert st.status == fz.status == "ok", (st.message, fz.message)
    written = yaml.safe_load(st.outputs["offset"].read_text())
    truth = yaml.safe_load(demo.stage("sim_turning").outputs["truth_yaml"].read_text())
    est_ms = 1e3 * written["thermal_latency_s"]
    assert abs(est_ms - 1e3 * truth["thermal_latency_s"]) <= 5.0
    sec = text_of(section(page, "latency"))
    assert f"{est_ms:.2f} ms" in sec
    with_rows = [json.loads(x) for x in fz.outputs["detections"].read_text().splitlines() if x]
    ign_path = Path(fz.result["ignored"]["detections"])
    ign_rows = [json.loads(x) for x in ign_path.read_text().splitlines() if x]
    w = score_persons(with_rows, truth["frames"], "exposure_ns")
    i = score_persons(ign_rows, truth["scans"], "stamp_ns")
    assert w["n_in_view"] >= 10 and w["found_pct"] >= 95.0 and w["false"] == 0
    assert i["found_pct"] < w["found_pct"] or i["false"] > 0
    assert f"{w['found_pct']:.1f} %" in sec and f"{i['found_pct']:.1f} %" in sec
    for fid in ("latency-score", "latency-before", "latency-after"):
        assert embedded(page, fid).startswith(b"\x89PNG")
    assert "Thermal delay" in tiles(page)["latency"]


def test_agreement_numbers_are_the_written_ones(demo: DemoResult, page: str) -> None:
    st = demo.stage("agreement")
    # every module is in this build: a stage that did not run is a failure, not a skip
    assert st.status == "ok", f"agreement stage {st.status}: {st.message}"
    summary = json.loads(st.outputs["json"].read_text())
    assert summary == json.loads(json.dumps(st.result.to_dict()))  # the file holds the result
    # the measurements the agreement is of: the fusion stage's CSV, recomputed here
    with st.outputs["json"].parent.parent.joinpath("fusion", "measurements.csv").open() as fh:
        pairs = [r for r in csv.DictReader(fh) if r["truth_range_m"] and r["range_m"]]
    d = [float(r["range_m"]) - float(r["truth_range_m"]) for r in pairs]
    assert summary["n"] == len(d)
    assert summary["bias"] == pytest.approx(float(np.mean(d)), abs=1e-12)
    tile = tiles(page)["agreement"]
    sec = text_of(section(page, "agreement"))
    for v in (summary["bias"], summary["loa_low"], summary["loa_high"]):
        assert fmt_cm(100 * v) in tile
        assert fmt_cm(100 * v) in sec
    assert same_picture(embedded(page, "bland-altman"), st.outputs["plot"])
    assert f"pairs {summary['n']}" in sec


def test_headline_printed_by_the_command(demo: DemoResult) -> None:
    from lasertherm.demo import headline

    lines = headline(demo)
    assert len(lines) == 7  # intrinsics, two extrinsic methods, fusion, smoke, thermal delay, agreement
    delay = 1e3 * yaml.safe_load(demo.stage("time_offset").outputs["offset"].read_text())["thermal_latency_s"]
    assert any(ln.startswith(f"thermal delay: {delay:.1f} ms estimated") for ln in lines)
    bias = json.loads(demo.stage("agreement").outputs["json"].read_text())["bias"]
    assert any(f"bias {fmt_cm(100 * bias)}" in ln for ln in lines)
    rot = demo.numbers["target_rotation_err_deg"]
    assert any(f"rotation error {rot:.3f}°" in ln for ln in lines)


def test_each_stage_names_a_command_the_cli_accepts(demo: DemoResult) -> None:
    """The pipeline's "ready to re-run" commands parse with the CLI's own parser, with the stage's files."""
    from lasertherm.cli.main import build_parser

    parser = build_parser()
    commands = [s for s in demo.stages if s.command]
    assert {s.key for s in commands} >= set(STAGE_SECTION)
    for s in commands:
        assert s.command[0] == "lasertherm"
        args = parser.parse_args(s.command[1:])
        assert args.command == s.command[1]
        for name, path in s.outputs.items():
            if not name.startswith("truth") and path.suffix in (".yaml", ".jsonl", ".json", ".png"):
                assert str(path) in s.command, (s.key, path)


def test_every_stage_ran_in_this_build(demo: DemoResult) -> None:
    # all modules of the demo are in the build: nothing may be missing or skipped
    assert {s.key: s.status for s in demo.stages} == {k: "ok" for k, _ in STAGES}


def test_missing_and_failed_stages_are_shown_not_faked(tmp_path: Path) -> None:
    from lasertherm.demo import DemoSettings, StageRecord, build_report, environment

    records = [StageRecord(k, title, status="skipped", message=f"{k} had no input") for k, title in STAGES]
    (intr,) = (r for r in records if r.key == "intrinsics")
    intr.status, intr.message, intr.stderr = "failed", "boom", "Traceback: boom"
    rep = build_report(
        records=records,
        data={},
        numbers={},
        seed=7,
        quick=True,
        settings=DemoSettings.for_mode(True),
        environment=environment(),
    )
    page = rep.render()
    for key, sid in STAGE_SECTION.items():
        sec = text_of(section(page, sid))
        if key == "intrinsics":
            assert "Failed: boom" in sec
            assert "Traceback: boom" in sec
        else:
            assert f"Skipped: {key} had no input" in sec
    t = tiles(page)
    assert "n/a" in t["intrinsics"]
    assert "failed" in t["intrinsics"]
    assert "skipped" in t["agreement"]
    assert "score-bad" in page  # the failed stage's tile is red
    assert "No extrinsic calibration was produced" in text_of(section(page, "calibration-error"))


def test_radiator_only_recording(demo: DemoResult, page: str) -> None:
    st = demo.stage("fuse_radiator")
    assert st.status == "ok", st.message
    rows = [json.loads(line) for line in st.outputs["detections"].read_text().splitlines() if line.strip()]
    assert rows
    false = sum(bool(r["persons"]) for r in rows)
    sec = text_of(section(page, "fusion"))
    assert f"frames with a (false) person {false}" in sec
    temps = [r["hottest"]["temperature_c"] for r in rows if r["hottest"]]
    assert f"{float(np.median(temps)):.1f} °C" in sec
    pictures = sorted(st.outputs["overlay_dir"].glob("overlay_*.png"))
    assert any(same_picture(embedded(page, "overlay-radiator"), f) for f in pictures)
    assert f"false in {len(rows) + int(demo.numbers['fusion_empty_frames'])} frames" in tiles(page)["fusion"]


def test_cli_prints_report_and_headline(
    demo: DemoResult, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The thin `lasertherm demo` wrapper on the module's run (run_demo is not run a second time)."""
    import lasertherm.cli.demo as cli_demo
    from lasertherm.cli.main import main
    from lasertherm.demo import headline

    calls: list[tuple[Any, ...]] = []

    def fake_run_demo(out: Path, seed: int, quick: bool, progress: bool) -> DemoResult:
        calls.append((out, seed, quick, progress))
        return demo

    monkeypatch.setattr(cli_demo, "run_demo", fake_run_demo)
    assert main(["demo", str(tmp_path / "out"), "--seed", "3", "--quick", "-q"]) == 0
    assert calls == [(tmp_path / "out", 3, True, False)]
    out = capsys.readouterr().out
    assert f"report: {demo.report}" in out
    for line in headline(demo):
        assert line in out


def test_out_dir_must_be_new_empty_or_a_demo_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from lasertherm.cli.main import main

    (tmp_path / "notes.txt").write_text("mine")
    assert main(["demo", str(tmp_path), "--quick", "-q"]) == 2
    err = capsys.readouterr().err
    assert "not a lasertherm demo folder" in err
    assert len(err.strip().splitlines()) == 1
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]  # nothing touched
    assert main(["demo", str(tmp_path / "notes.txt"), "-q"]) == 2
    assert "is not a folder" in capsys.readouterr().err


def test_second_run_in_the_same_folder_replaces_the_first(demo: DemoResult, tmp_path: Path) -> None:
    from lasertherm.demo import MARKER, Context, check_inputs
    from lasertherm.errors import InputError

    # the module's run marked its folder, so a new run may go there
    assert (demo.out_dir / MARKER).is_file()
    assert check_inputs(demo.out_dir) == demo.out_dir
    # a stage's folder is emptied before the stage writes into it (no stale overlays or figures)
    ctx = Context(tmp_path, seed=0, quick=True, progress=False)
    stale = tmp_path / "fusion" / "overlays" / "overlay_000999.png"
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"old")
    assert ctx.fresh(tmp_path / "fusion") == tmp_path / "fusion"
    assert list((tmp_path / "fusion").iterdir()) == []
    with pytest.raises(InputError):
        ctx.fresh(tmp_path.parent / "elsewhere")


# ---- persons in smoke (lasertherm.demo.smoke) ------------------------------------------------------------


def _smoke_files(demo: DemoResult, density: str) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The detections the fuse stage wrote and the truth rows the simulate stage wrote (read here)."""
    det = demo.stage(f"fuse_smoke_{density}").outputs["detections"]
    truth = demo.stage(f"sim_smoke_{density}").outputs["truth_jsonl"]
    rows = [json.loads(line) for line in det.read_text().splitlines() if line.strip()]
    return rows, [json.loads(line) for line in truth.read_text().splitlines() if line.strip()]


def _truth_for(rows: list[dict[str, Any]], truth: list[dict[str, Any]]) -> list[dict[str, Any]]:
    by_ns = {t["stamp_ns"]: t for t in truth}
    return [by_ns[round(r["stamp"] * 1e9)] for r in rows]  # every fused frame is a simulated scan's stamp


@pytest.mark.parametrize("density", ["light", "medium", "dense"])
def test_smoke_table_is_the_jsonl_against_the_truth_file(demo: DemoResult, page: str, density: str) -> None:
    """Simulated smoke sessions: the table's numbers are the written JSONL scored against truth.jsonl."""
    from lasertherm.demo.smoke import SmokeDensityResult
    from lasertherm.evaluation.smoke import score_smoke

    st = demo.stage(f"fuse_smoke_{density}")
    assert st.status == "ok", st.message
    res = st.result
    assert isinstance(res, SmokeDensityResult) and res.density == density
    rows, truth = _smoke_files(demo, density)
    matched = _truth_for(rows, truth)
    pairs = [
        ([(p["bearing_deg"], p["range_m"]) for p in r["persons"]], t)
        for r, t in zip(rows, matched, strict=True)
    ]
    tally = score_smoke(pairs)
    assert tally == res.walk_tally
    assert tally.frames == len(rows) == st.result.summary.frames_fused > 0
    assert tally.persons == sum(len(t["bearings_deg"]) for t in matched) == 2 * len(rows)  # walker + lying
    assert tally.range_frames == sum(t["nearest_range_m"] is not None for t in matched)
    # the empty stretch: the same room and smoke without anyone, its own bag and JSONL
    empty_det = st.outputs["detections"].parent / "empty" / "detections.jsonl"
    empty_rows = [json.loads(line) for line in empty_det.read_text().splitlines() if line.strip()]
    etruth_path = demo.stage(f"sim_smoke_{density}").outputs["empty_truth_jsonl"]
    etruth = [json.loads(line) for line in etruth_path.read_text().splitlines() if line.strip()]
    ematched = _truth_for(empty_rows, etruth)
    assert empty_rows and all(not t["bearings_deg"] and t["n_persons_total"] == 0 for t in ematched)
    empty = score_smoke(
        ([(p["bearing_deg"], p["range_m"]) for p in r["persons"]], t)
        for r, t in zip(empty_rows, ematched, strict=True)
    )
    assert empty == res.empty_tally and empty.empty_frames == len(empty_rows)
    assert empty.false_empty == sum(bool(r["persons"]) for r in empty_rows)
    both = score_smoke(
        [
            *pairs,
            *(
                ([(p["bearing_deg"], p["range_m"]) for p in r["persons"]], t)
                for r, t in zip(empty_rows, ematched, strict=True)
            ),
        ]
    )
    assert both == res.tally
    # the row of the page's table, formatted from the files' tallies
    table = text_of(section(page, "smoke"))
    lo = min(t["visibility_m"] for t in matched)
    hi = max(t["visibility_m"] for t in matched)
    assert f"{density} {lo:.1f}–{hi:.1f} m {len(rows)} + {len(empty_rows)} " in table
    for c in (f"({tally.seen}/{tally.persons})", f"({tally.right}/{tally.range_frames})"):
        assert c in table
    row = table.split(f"{density} {lo:.1f}", 1)[1].split(" m ", 1)[1]
    for c in (
        f"({tally.no_range})",
        f"({both.wrong})",
        f"({both.false})",
        f"{empty.false_empty} of {len(empty_rows)}",
    ):
        assert c in row
    smoke_flagged = sum(r["smoke"]["detected"] for r in rows)
    assert f"{smoke_flagged} of {len(rows)}" in table
    assert demo.numbers[f"smoke_{density}_seen_pct"] == pytest.approx(100 * tally.seen / tally.persons)


def test_smoke_densities_and_json_contract(demo: DemoResult) -> None:
    """Three densities, thinner to thicker by the truth's visibility; every person in every JSONL line has a
    bearing and its extent, and a range exactly when its source is the laser; a smoke indicator per frame."""
    vis = {}
    for density in ("light", "medium", "dense"):
        rows, truth = _smoke_files(demo, density)
        truth_yaml = yaml.safe_load(demo.stage(f"sim_smoke_{density}").outputs["truth_yaml"].read_text())
        assert truth_yaml["smoke"]["name"] == density
        vis[density] = float(np.mean([t["visibility_m"] for t in truth]))
        for r in rows:
            assert 0.0 <= r["smoke"]["fraction"] <= 1.0 and isinstance(r["smoke"]["detected"], bool)
            for p in r["persons"]:
                lo, hi = p["bearing_extent_deg"]
                assert lo <= p["bearing_deg"] <= hi
                assert (p["range_m"] is None) == (p["range_source"] == "none")
                assert p["range_source"] in ("laser", "none")
    assert vis["light"] > vis["medium"] > vis["dense"]
    assert set(demo.data["smoke"]) == {"light", "medium", "dense"}


def test_smoke_no_range_for_the_person_the_laser_cannot_see(demo: DemoResult) -> None:
    """The person lying on the floor is below the scan plane (truth: in view, not among the standing ones):
    whatever is reported at their bearing has no range, at every density; a reported range is never far
    from the standing person at its bearing."""
    n_lying = 0
    for density in ("light", "medium", "dense"):
        rows, truth = _smoke_files(demo, density)
        for r, t in zip(rows, _truth_for(rows, truth), strict=True):
            lying = [b for b in t["bearings_deg"] if b not in t["standing_bearings_deg"]]
            assert len(lying) == 1 and t["n_below_plane"] == 1
            near_lying = [p for p in r["persons"] if abs(p["bearing_deg"] - lying[0]) <= 3.0]
            n_lying += len(near_lying)
            assert all(p["range_m"] is None for p in near_lying), (density, r)
    assert n_lying > 0  # the lying person was reported (without a range)


def test_smoke_overlays_are_pngs_shown_on_the_page(demo: DemoResult, page: str) -> None:
    """A few overlays per density, PNGs of the overlay's size for the camera (2x the image, header, legend),
    named after their JSONL line, embedded in the smoke section."""
    cam = yaml.safe_load(demo.stage("sim_smoke_light").outputs["thermal_yaml"].read_text())
    w, h = int(cam["image_width"]), int(cam["image_height"])
    for density in ("light", "medium", "dense"):
        st = demo.stage(f"fuse_smoke_{density}")
        files = sorted(st.outputs["overlay_dir"].glob("overlay_*.png"))
        rows, _ = _smoke_files(demo, density)
        assert 2 <= len(files) < len(rows)
        for f in files:
            data = f.read_bytes()
            assert data.startswith(b"\x89PNG\r\n\x1a\n")
            img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
            assert img.shape == (2 * h + 32, 2 * w + 80, 3)
            i = int(f.stem.split("_")[1])
            assert i < len(rows)
            assert same_picture(embedded(page, f"overlay-smoke-{density}-{i}"), f)
    assert embedded(page, "smoke-ranges").startswith(b"\x89PNG")
    assert "Persons in smoke" in tiles(page)["smoke"]


def test_smoke_section_skipped_is_shown_not_faked() -> None:
    from lasertherm.demo import DemoSettings, StageRecord, build_report, environment

    records = [StageRecord(k, title, status="skipped", message=f"{k} had no input") for k, title in STAGES]
    rep = build_report(records=records, data={}, numbers={}, seed=1, quick=True,
                       settings=DemoSettings.for_mode(True), environment=environment())  # fmt: skip
    page = rep.render()
    sec = section(page, "smoke")
    assert "unavailable" in sec.split(">", 1)[0]
    assert "Skipped: sim_smoke_light had no input" in text_of(sec)
    assert "n/a" in tiles(page)["smoke"]


def test_fusion_consumers_take_null_ranges(
    demo: DemoResult, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The medium-smoke JSONL (the lying person has range null), with the walking person's range nulled in
    every other frame as in denser smoke, through the demo's truth join and measurements CSV and the
    agreement command (--json, --plot): null ranges are left out and counted, never read as numbers."""
    from lasertherm.cli.main import main
    from lasertherm.demo.fusion import _write_measurements, join_truth, read_truth_csv

    rows, _ = _smoke_files(demo, "medium")
    assert any(p["range_m"] is None for r in rows for p in r["persons"])
    rows = [
        r
        if i % 2
        else {**r, "persons": [{**p, "range_m": None, "range_source": "none"} for p in r["persons"]]}
        for i, r in enumerate(rows)
    ]
    pairs = join_truth(rows, read_truth_csv(demo.stage("sim_smoke_medium").outputs["truth_csv"]))
    assert len(pairs) == len(rows)
    no_range = sum(not math.isfinite(p["range_m"]) and math.isfinite(p["truth_range_m"]) for p in pairs)
    ranged = sum(math.isfinite(p["range_m"]) and math.isfinite(p["truth_range_m"]) for p in pairs)
    assert no_range >= len(rows) // 2 and ranged >= 3
    measurements = tmp_path / "measurements.csv"
    _write_measurements(measurements, pairs)
    out_json, plot = tmp_path / "agreement.json", tmp_path / "agreement.png"
    argv = ["agreement", str(measurements), "--reference", "truth_range_m", "--measured", "range_m"]
    assert main([*argv, "--json", str(out_json), "--plot", str(plot)]) == 0
    assert (
        f"{no_range} row(s) with a reference but no measured value (range null) left out"
        in capsys.readouterr().out
    )
    summary = json.loads(out_json.read_text())
    assert summary["n"] == ranged and summary["rows_without_measurement"] == no_range
    assert math.isfinite(summary["bias"]) and plot.read_bytes().startswith(b"\x89PNG")
