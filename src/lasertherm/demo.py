"""The demo: simulate a full session, run every command on the written bags, and report (``lasertherm demo``).

:func:`run_demo` does what a user with a real rig would do, on recordings of the simulator (whose truth is
known):

1. simulate three sessions with :mod:`lasertherm.sim` — a heated circle grid (intrinsics), the V target held
   at still poses with NoIR frames (extrinsics) and persons at 0.5–10 m (fusion) — and write them as bags with
   their camera, target and truth files (``OUT_DIR/data/``);
2. run ``calibrate-intrinsics``, ``calibrate-extrinsics --method target``, ``calibrate-extrinsics --method
   noir``, ``fuse`` and ``agreement`` through :func:`lasertherm.cli.main.main` on those files, exactly as
   from a shell, capturing what each printed (``OUT_DIR/<stage>/``);
3. read their output files back (camera YAML, extrinsics YAML, ``intrinsics.json``, ``detections.jsonl``,
   the agreement JSON, the figures of ``--report`` / ``--overlay-dir`` / ``--plot``), compare them with the
   simulator's truth and render ``OUT_DIR/report.html`` (:mod:`lasertherm.report.html`).

Every number in the report comes from those output files or the printed output; the only numbers the demo
computes itself are the errors against the truth (estimate from the output file, truth from the
simulator's truth file). A stage whose command or module is not in this build is recorded as ``missing``
(and shown as "not available in this build"); a stage whose command fails is recorded as ``failed`` with its
message; stages that need its output are ``skipped``. Nothing is substituted silently: where a later stage
runs on the simulator's true camera model because the calibration stage is missing, the report says so.
"""

from __future__ import annotations

import contextlib
import csv
import importlib
import importlib.util
import io
import json
import math
import os
import platform
import shlex
import shutil
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np

from lasertherm import __version__
from lasertherm.errors import InputError, LasertermError
from lasertherm.report.html import Badge, Cell, FigureSize, Report, Section, Status

StageStatus = Literal["ok", "failed", "missing", "skipped"]

#: Acceptance goals of the issues (shown next to the numbers, used for the scorecard colours).
GOALS = {
    "target_rotation_deg": 0.15,
    "target_translation_mm": 5.0,
    "noir_rotation_deg": 0.5,
    "noir_translation_mm": 20.0,
    "focal_rel_pct": 0.3,
    "principal_px": 1.0,
    "bias_cm": 1.0,
    "loa_cm": 3.0,
    "detection_pct": 99.0,
}


@dataclass(frozen=True)
class DemoSettings:
    """Sizes of the simulated sessions (full demo vs ``quick``)."""

    intrinsics_views: int
    extrinsics_poses: int
    still_s: float
    move_s: float
    fusion_walk_speed: float | None
    radiator_duration_s: float
    max_views: int
    n_overlays: int = 5

    @classmethod
    def for_mode(cls, quick: bool) -> DemoSettings:
        if quick:
            return cls(
                intrinsics_views=10,
                extrinsics_poses=6,
                still_s=0.9,
                move_s=0.4,
                fusion_walk_speed=3.0,
                radiator_duration_s=2.0,
                max_views=10,
                n_overlays=4,
            )
        return cls(
            intrinsics_views=40,
            extrinsics_poses=12,
            still_s=1.5,
            move_s=0.7,
            fusion_walk_speed=None,
            radiator_duration_s=4.0,
            max_views=40,
            n_overlays=5,
        )


@dataclass
class StageRecord:
    """What one stage did.

    Attributes:
        key: short id (``sim_intrinsics``, ``intrinsics``, ``extrinsics_target``, ...). title: display name.
        status: ``ok``, ``failed`` (ran and failed), ``missing`` (not in this build), ``skipped`` (an input
            it needs is not there).
        seconds: wall time. command: the ``lasertherm ...`` command line run (CLI stages).
        stdout, stderr: what the command printed. exit_code: its exit status.
        message: why it is not ``ok`` (one line) or a note. outputs: name -> path of the files it wrote.
    """

    key: str
    title: str
    status: StageStatus = "skipped"
    seconds: float = 0.0
    command: list[str] = field(default_factory=list)
    stdout: str = ""
    stderr: str = ""
    exit_code: int | None = None
    message: str = ""
    outputs: dict[str, Path] = field(default_factory=dict)

    @property
    def command_line(self) -> str:
        return " ".join(shlex.quote(a) for a in self.command)


@dataclass
class DemoResult:
    """The outcome of :func:`run_demo`.

    Attributes:
        out_dir: the output folder. report: ``out_dir/report.html`` (None if rendering failed).
        seed, quick: the run's settings. stages: every stage in order.
        numbers: headline numbers shown in the scorecard (names below), each read from a command's output.
        data: everything the report shows, per stage (what was read back from the output files).
    Headline names: ``intrinsics_fx_err_pct``, ``intrinsics_fy_err_pct``, ``intrinsics_cx_err_px``,
    ``intrinsics_cy_err_px``, ``intrinsics_rms_px``, ``<method>_rotation_err_deg``,
    ``<method>_translation_err_mm`` (method ``target`` / ``noir``), ``fusion_bias_cm``, ``fusion_loa_low_cm``,
    ``fusion_loa_high_cm``, ``fusion_detection_pct``, ``fusion_false_frames``.
    """

    out_dir: Path
    report: Path | None
    seed: int
    quick: bool
    stages: list[StageRecord]
    numbers: dict[str, float] = field(default_factory=dict)
    data: dict[str, Any] = field(default_factory=dict)

    def stage(self, key: str) -> StageRecord:
        for s in self.stages:
            if s.key == key:
                return s
        raise KeyError(key)

    @property
    def missing(self) -> list[str]:
        return [s.key for s in self.stages if s.status == "missing"]

    @property
    def failed(self) -> list[str]:
        return [s.key for s in self.stages if s.status == "failed"]

    @property
    def ok(self) -> bool:
        return not self.failed and self.report is not None

    @property
    def total_seconds(self) -> float:
        return sum(s.seconds for s in self.stages)


class _StageMissingError(Exception):
    """The stage's module or command is not in this build."""


class _StageSkippedError(Exception):
    """An input the stage needs is not there (an earlier stage did not produce it)."""


class _StageFailedError(Exception):
    """The stage ran and failed (message: one line)."""


STAGES: list[tuple[str, str]] = [
    ("sim_intrinsics", "simulate: intrinsics session"),
    ("sim_intrinsics_noir", "simulate: NoIR intrinsics session"),
    ("sim_extrinsics", "simulate: extrinsics session"),
    ("sim_fusion", "simulate: fusion session"),
    ("sim_radiator", "simulate: radiator-only session"),
    ("intrinsics", "calibrate-intrinsics"),
    ("intrinsics_noir", "calibrate-intrinsics (NoIR)"),
    ("extrinsics_target", "calibrate-extrinsics --method target"),
    ("extrinsics_noir", "calibrate-extrinsics --method noir"),
    ("fuse", "fuse"),
    ("fuse_radiator", "fuse (radiator only)"),
    ("agreement", "agreement"),
    ("report", "render report.html"),
]

METHODS = ("target", "noir")

#: Session kind (and output folder) of each camera's intrinsics recording.
INTRINSICS_KIND = {"thermal": "intrinsics", "noir": "intrinsics_noir"}


# ---- running commands ---------------------------------------------------------------------------


def command_available(command: str, option: str | None = None, value: str | None = None) -> bool:
    """Whether ``lasertherm <command>`` exists in this build (and, if given, ``option`` accepts ``value``)."""
    module = command.replace("-", "_")
    if importlib.util.find_spec(f"lasertherm.cli.{module}") is None:
        return False
    if option is None:
        return True
    import argparse

    mod = importlib.import_module(f"lasertherm.cli.{module}")
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    p = mod.add_parser(sub)
    for action in p._actions:
        if option in action.option_strings:
            return action.choices is None or value in action.choices
    return False


def run_command(argv: Sequence[str]) -> tuple[int, str, str]:
    """Run ``lasertherm <argv>`` in this process (:func:`lasertherm.cli.main.main`); capture its output.

    Returns ``(exit status, stdout, stderr)``. A bug (an exception other than the CLI's known errors) is
    caught here and returned as status 1 with its traceback in stderr, so that the demo can report it.
    """
    from lasertherm.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    saved_argv = sys.argv
    sys.argv = ["lasertherm", *argv]  # what a shell would give the command (some record their command line)
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(list(argv))
        except SystemExit as exc:  # argparse usage errors
            rc = exc.code if isinstance(exc.code, int) else 2
        except Exception:
            traceback.print_exc()
            rc = 1
        finally:
            sys.argv = saved_argv
    return int(rc), out.getvalue(), err.getvalue()


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else "no message"


class _Context:
    """State shared by the stages of one run."""

    def __init__(self, out_dir: Path, seed: int, quick: bool, progress: bool) -> None:
        self.out = out_dir
        self.seed = seed
        self.quick = quick
        self.progress = progress
        self.settings = DemoSettings.for_mode(quick)
        self.files: dict[str, Any] = {}  # session kind -> SessionFiles
        self.truth: dict[str, dict[str, Any]] = {}  # session kind -> truth mapping
        self.data: dict[str, Any] = {}
        self.numbers: dict[str, float] = {}
        self.notes: list[str] = []
        self.rig: Any = None

    def fresh(self, path: Path) -> Path:
        """An empty folder ``path`` inside OUT_DIR: what a previous demo run left there is removed."""
        root = self.out.resolve()
        target = path.resolve()
        if root not in target.parents:
            raise InputError(f"{path} is not inside the demo folder {self.out}")  # a bug, not a user error
        if target.exists():
            shutil.rmtree(target)
        target.mkdir(parents=True)
        return path

    def cli(self, rec: StageRecord, argv: list[str]) -> None:
        rec.command = ["lasertherm", *argv]
        rc, out, err = run_command(argv)
        rec.exit_code, rec.stdout, rec.stderr = rc, out, err
        if rc != 0:
            raise _StageFailedError(_last_line(err) if err.strip() else f"exit status {rc}")


# ---- stages: simulation -----------------------------------------------------------------------------


def _sim() -> Any:
    try:
        return importlib.import_module("lasertherm.sim")
    except ModuleNotFoundError as err:
        raise _StageMissingError("the simulator (lasertherm.sim) is not in this build") from err


def _sim_function(name: str) -> Callable[..., Any]:
    sim = _sim()
    fn = getattr(sim, name, None)
    if fn is None:
        raise _StageMissingError(f"lasertherm.sim.{name} is not in this build")
    return fn  # type: ignore[no-any-return]


def _rig(ctx: _Context) -> Any:
    if ctx.rig is None:
        ctx.rig = _sim().default_rig()
    return ctx.rig


def _write(ctx: _Context, rec: StageRecord, kind: str, session: Any) -> None:
    from lasertherm.io.sessions import write_session

    files = write_session(session, ctx.fresh(ctx.out / "data" / kind), fmt="bag")
    ctx.files[kind] = files
    ctx.truth[kind] = dict(session.truth)
    for name in ("bag", "thermal_yaml", "noir_yaml", "target_yaml", "truth_yaml", "truth_csv"):
        p = getattr(files, name, None)
        if p is not None:
            rec.outputs[name] = Path(p)
    counts = {
        "scans": len(session.scans),
        "thermal frames": len(session.thermal),
        "NoIR frames": len(session.noir),
    }
    rec.message = ", ".join(f"{v} {k}" for k, v in counts.items() if v) + f" → {Path(files.bag).name}"
    ctx.data.setdefault("sessions", {})[kind] = {
        "scans": len(session.scans),
        "thermal": len(session.thermal),
        "noir": len(session.noir),
        "bag": str(files.bag),
    }


def stage_sim_intrinsics(ctx: _Context, rec: StageRecord, camera: str = "thermal") -> None:
    fn = _sim_function("simulate_intrinsics")
    session = fn(_rig(ctx), n_views=ctx.settings.intrinsics_views, seed=ctx.seed, camera=camera)
    _write(ctx, rec, INTRINSICS_KIND[camera], session)
    ctx.data.setdefault("board", getattr(session, "board", None))


def stage_sim_extrinsics(ctx: _Context, rec: StageRecord) -> None:
    fn = _sim_function("simulate_extrinsics")
    s = ctx.settings
    session = fn(
        _rig(ctx),
        n_poses=s.extrinsics_poses,
        seed=ctx.seed,
        with_noir=True,
        still_s=s.still_s,
        move_s=s.move_s,
    )
    _write(ctx, rec, "extrinsics", session)


def stage_sim_fusion(ctx: _Context, rec: StageRecord) -> None:
    fn = _sim_function("simulate_fusion")
    kwargs: dict[str, Any] = {"scenario": "persons", "seed": ctx.seed}
    speed = ctx.settings.fusion_walk_speed
    if speed is not None:
        # quick: the same walk from 0.6 to 10 m, faster (fewer frames, every distance still covered)
        from lasertherm.sim.sessions import FUSION_SCENARIOS, PersonPath

        kwargs["paths"] = [PersonPath(w, speed=speed, pause_s=0.2) for w in FUSION_SCENARIOS["persons"]]
    session = fn(_rig(ctx), **kwargs)
    _write(ctx, rec, "fusion", session)


def stage_sim_radiator(ctx: _Context, rec: StageRecord) -> None:
    fn = _sim_function("simulate_fusion")
    session = fn(
        _rig(ctx), scenario="radiator_only", seed=ctx.seed, duration_s=ctx.settings.radiator_duration_s
    )
    _write(ctx, rec, "radiator", session)


# ---- stages: commands ---------------------------------------------------------------------------


def _need(ctx: _Context, kind: str, what: str) -> Any:
    files = ctx.files.get(kind)
    if files is None:
        raise _StageSkippedError(f"needs the simulated {kind} session ({what})")
    return files


def _truth_camera_yaml(ctx: _Context) -> Path | None:
    for kind in ("extrinsics", "fusion", "intrinsics"):
        f = ctx.files.get(kind)
        if f is not None and getattr(f, "thermal_yaml", None):
            return Path(f.thermal_yaml)
    return None


def _thermal_camera(ctx: _Context, rec: StageRecord) -> Path:
    """The calibrated thermal camera YAML, or (labelled) the simulator's if the calibration is missing."""
    cal = ctx.data.get("intrinsics", {}).get("camera_yaml")
    if cal is not None:
        return Path(cal)
    truth = _truth_camera_yaml(ctx)
    if truth is None:
        raise _StageSkippedError("needs a thermal camera model")
    note = "runs on the simulator's true thermal intrinsics (calibrate-intrinsics did not produce a camera)"
    rec.message = note
    ctx.notes.append(f"{rec.title}: {note}")
    return truth


def _pattern_args(ctx: _Context) -> list[str]:
    board = ctx.data.get("board")
    rows = int(getattr(board, "rows", 6))
    cols = int(getattr(board, "cols", 9))
    spacing = float(getattr(board, "spacing", 0.0375))
    kind = str(getattr(board, "kind", "circles"))
    return ["--pattern", kind, "--rows", str(rows), "--cols", str(cols), "--spacing", repr(spacing)]


def stage_intrinsics(ctx: _Context, rec: StageRecord, camera: str = "thermal") -> None:
    """calibrate-intrinsics on the circle-grid bag of ``camera`` (``thermal`` or ``noir``)."""
    if not command_available("calibrate-intrinsics"):
        raise _StageMissingError("the calibrate-intrinsics command is not in this build")
    kind = INTRINSICS_KIND[camera]
    files = _need(ctx, kind, "circle-grid bag")
    out = ctx.fresh(ctx.out / kind)
    cam_yaml = out / f"{camera}.yaml"
    report_dir = out / "report"
    argv = [
        "calibrate-intrinsics", str(files.bag), *_pattern_args(ctx), "--topic", f"/{camera}/image_raw",
        "--max-views", str(ctx.settings.max_views), "--camera-name", camera,
        "-o", str(cam_yaml), "--report", str(report_dir), "--quiet",
    ]  # fmt: skip
    ctx.cli(rec, argv)
    rec.outputs.update({"camera_yaml": cam_yaml, "report_dir": report_dir})
    from lasertherm.io.camera_yaml import load_camera_yaml

    est = load_camera_yaml(cam_yaml)
    summary = json.loads((report_dir / "intrinsics.json").read_text(encoding="utf-8"))
    truth_path = files.thermal_yaml if camera == "thermal" else files.noir_yaml
    rec.outputs["truth_camera_yaml"] = Path(truth_path)
    truth_cam = load_camera_yaml(truth_path)
    ctx.data[kind] = {
        "camera_yaml": str(cam_yaml),
        "summary": summary,
        "params": _intrinsic_rows(est, truth_cam, summary.get("sigma", {})),
        "figures": _pngs(report_dir),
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


def _pngs(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.png")) if folder.is_dir() else []


def _load_extrinsics_mapping(path: Path) -> dict[str, Any]:
    from lasertherm.io.files import load_yaml

    return load_yaml(path, "extrinsics file")


def _transform(value: Any) -> Any:
    from lasertherm.geometry.transforms import RigidTransform

    return RigidTransform.from_matrix(np.asarray(value, dtype=np.float64))


def stage_extrinsics(ctx: _Context, rec: StageRecord, method: str) -> None:
    if not command_available("calibrate-extrinsics"):
        raise _StageMissingError("the calibrate-extrinsics command is not in this build")
    if not command_available("calibrate-extrinsics", "--method", method):
        raise _StageMissingError(f"calibrate-extrinsics --method {method} is not in this build")
    files = _need(ctx, "extrinsics", "V-target bag")
    camera = _thermal_camera(ctx, rec)
    out = ctx.fresh(ctx.out / f"extrinsics_{method}")
    result_yaml = out / "extrinsics.yaml"
    report_dir = out / "report"
    argv = [
        "calibrate-extrinsics", str(files.bag), "--method", method, "--camera", str(camera),
        "--target", str(files.target_yaml), "-o", str(result_yaml), "--report", str(report_dir),
    ]  # fmt: skip
    if method == "noir":
        noir = ctx.data.get("intrinsics_noir", {}).get("camera_yaml")
        if noir is None:
            noir = files.noir_yaml
            note = "runs on the simulator's true NoIR intrinsics (calibrate-intrinsics (NoIR) produced none)"
            rec.message = (rec.message + "; " if rec.message else "") + note
            ctx.notes.append(f"{rec.title}: {note}")
        argv[6:6] = ["--noir-camera", str(noir)]
    ctx.cli(rec, argv)
    rec.outputs.update({"extrinsics_yaml": result_yaml, "report_dir": report_dir})
    mapping = _load_extrinsics_mapping(result_yaml)
    if "T_camera_laser" not in mapping:
        raise _StageFailedError(f"{result_yaml} has no T_camera_laser")
    T_camera_laser_est = _transform(mapping["T_camera_laser"])
    T_true = _transform(ctx.truth["extrinsics"]["T_camera_laser"])
    rot_deg = math.degrees(T_camera_laser_est.rotation_angle_to(T_true))
    trans_mm = 1000.0 * T_camera_laser_est.translation_distance_to(T_true)
    dt_mm = 1000.0 * (np.asarray(T_camera_laser_est.t) - np.asarray(T_true.t))
    from scipy.spatial.transform import Rotation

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
        "figures": _pngs(report_dir),
        "camera_source": str(camera),
    }
    ctx.numbers[f"{method}_rotation_err_deg"] = rot_deg
    ctx.numbers[f"{method}_translation_err_mm"] = trans_mm


def _extrinsics_for_fusion(ctx: _Context, rec: StageRecord) -> Path:
    for method in METHODS:
        d = ctx.data.get(f"extrinsics_{method}")
        if d is not None:
            if method != "target":
                note = f"uses the {method} method's extrinsics (the target method produced none)"
                rec.message = (rec.message + "; " if rec.message else "") + note
                ctx.notes.append(f"{rec.title}: {note}")
            ctx.data["fusion_extrinsics_method"] = method
            return Path(d["yaml"])
    truth = ctx.files.get("fusion")
    if truth is None or not getattr(truth, "truth_yaml", None):
        raise _StageSkippedError("needs an extrinsic calibration")
    note = "runs on the simulator's true T_camera_laser (no extrinsic calibration was produced)"
    rec.message = (rec.message + "; " if rec.message else "") + note
    ctx.notes.append(f"{rec.title}: {note}")
    ctx.data["fusion_extrinsics_method"] = "truth"
    return Path(truth.truth_yaml)


def _run_fuse(
    ctx: _Context, rec: StageRecord, session: str, what: str, out_name: str
) -> tuple[Any, Path, Path, Path, Path, list[dict[str, Any]]]:
    """Run ``lasertherm fuse`` on a simulated session's bag; returns ``(files, camera, extrinsics, out,
    overlay_dir, rows)`` with the JSONL rows read back."""
    if not command_available("fuse"):
        raise _StageMissingError("the fuse command is not in this build")
    files = _need(ctx, session, what)
    camera = _thermal_camera(ctx, rec)
    extrinsics = _extrinsics_for_fusion(ctx, rec)
    out = ctx.fresh(ctx.out / out_name)
    detections = out / "detections.jsonl"
    overlay_dir = out / "overlays"
    argv = [
        "fuse", str(files.bag), "--camera", str(camera), "--extrinsics", str(extrinsics),
        "-o", str(detections), "--overlay-dir", str(overlay_dir),
    ]  # fmt: skip
    ctx.cli(rec, argv)
    rec.outputs.update({"detections": detections, "overlay_dir": overlay_dir})
    rows = [json.loads(line) for line in detections.read_text(encoding="utf-8").splitlines() if line.strip()]
    return files, camera, extrinsics, out, overlay_dir, rows


def stage_fuse(ctx: _Context, rec: StageRecord) -> None:
    files, camera, extrinsics, out, overlay_dir, rows = _run_fuse(ctx, rec, "fusion", "persons bag", "fusion")
    truth_rows = _read_truth_csv(Path(files.truth_csv))
    pairs = _join_truth(rows, truth_rows)
    ctx.data["fusion"] = {
        "detections": rows,
        "pairs": pairs,
        "overlays": _pngs(overlay_dir),
        "extrinsics": str(extrinsics),
        "camera": str(camera),
    }
    with_person = [p for p in pairs if p["truth_n"] > 0]
    found = [p for p in with_person if p["n_detected"] > 0]
    empty = [p for p in pairs if p["truth_n"] == 0]
    false_frames = [p for p in empty if p["n_detected"] > 0]
    ctx.numbers["fusion_frames"] = float(len(rows))
    blind = _printed_number(rec.stdout, r"blind zone: nearer than ([-+0-9.eE]+) m")
    if blind is not None:
        ctx.numbers["fusion_blind_zone_m"] = blind
    ctx.numbers["fusion_frames_with_person"] = float(len(with_person))
    if with_person:
        ctx.numbers["fusion_detection_pct"] = 100.0 * len(found) / len(with_person)
    ctx.numbers["fusion_empty_frames"] = float(len(empty))
    ctx.numbers["fusion_false_frames"] = float(len(false_frames))
    measurements = out / "measurements.csv"
    _write_measurements(measurements, pairs)
    rec.outputs["measurements"] = measurements


def stage_fuse_radiator(ctx: _Context, rec: StageRecord) -> None:
    """fuse on the empty room with the 55 °C radiator: the hottest object, and no person may be reported."""
    _files, _camera, _extrinsics, _out, overlay_dir, rows = _run_fuse(
        ctx, rec, "radiator", "radiator-only bag", "fusion_radiator"
    )
    hottest = [r["hottest"] for r in rows if r.get("hottest")]
    ctx.data["fusion_radiator"] = {"detections": rows, "overlays": _pngs(overlay_dir), "hottest": hottest}
    ctx.numbers["radiator_frames"] = float(len(rows))
    ctx.numbers["radiator_false_frames"] = float(sum(bool(r.get("persons")) for r in rows))
    if hottest:
        ctx.numbers["radiator_hottest_c"] = float(np.median([h["temperature_c"] for h in hottest]))
        ranged = [h["range_m"] for h in hottest if h["range_m"] is not None]
        ctx.numbers["radiator_hottest_range_m"] = float(np.median(ranged)) if ranged else math.nan


def _printed_number(text: str, pattern: str) -> float | None:
    """The first number captured by ``pattern`` in a command's printed output (None if absent)."""
    import re

    m = re.search(pattern, text)
    return float(m.group(1)) if m else None


def _read_truth_csv(path: Path) -> list[dict[str, float]]:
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


def _join_truth(rows: list[dict[str, Any]], truth_rows: list[dict[str, float]]) -> list[dict[str, Any]]:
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
    from lasertherm.io.files import atomic_write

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


def stage_agreement(ctx: _Context, rec: StageRecord) -> None:
    if not command_available("agreement"):
        raise _StageMissingError("the agreement command is not in this build")
    fusion = ctx.data.get("fusion")
    if fusion is None:
        raise _StageSkippedError("needs the fused detections")
    measurements = ctx.out / "fusion" / "measurements.csv"
    out = ctx.fresh(ctx.out / "agreement")
    plot, summary = out / "bland_altman.png", out / "agreement.json"
    argv = [
        "agreement", str(measurements), "--reference", "truth_range_m", "--measured", "range_m",
        "--plot", str(plot), "--json", str(summary),
    ]  # fmt: skip
    ctx.cli(rec, argv)
    rec.outputs.update({"plot": plot, "json": summary})
    a = json.loads(summary.read_text(encoding="utf-8"))
    ctx.data["agreement"] = {"summary": a, "plot": plot}
    ctx.numbers["fusion_bias_cm"] = 100.0 * float(a["bias"])
    ctx.numbers["fusion_sd_cm"] = 100.0 * float(a["sd"])
    ctx.numbers["fusion_loa_low_cm"] = 100.0 * float(a["loa_low"])
    ctx.numbers["fusion_loa_high_cm"] = 100.0 * float(a["loa_high"])
    ctx.numbers["fusion_pairs"] = float(a["n"])


# ---- the run ------------------------------------------------------------------------------------


def _stage_functions() -> dict[str, Callable[[_Context, StageRecord], None]]:
    return {
        "sim_intrinsics": stage_sim_intrinsics,
        "sim_intrinsics_noir": lambda c, r: stage_sim_intrinsics(c, r, "noir"),
        "sim_extrinsics": stage_sim_extrinsics,
        "sim_fusion": stage_sim_fusion,
        "sim_radiator": stage_sim_radiator,
        "intrinsics": stage_intrinsics,
        "intrinsics_noir": lambda c, r: stage_intrinsics(c, r, "noir"),
        "extrinsics_target": lambda c, r: stage_extrinsics(c, r, "target"),
        "extrinsics_noir": lambda c, r: stage_extrinsics(c, r, "noir"),
        "fuse": stage_fuse,
        "fuse_radiator": stage_fuse_radiator,
        "agreement": stage_agreement,
    }


def _run_stage(ctx: _Context, rec: StageRecord, fn: Callable[[_Context, StageRecord], None]) -> None:
    t0 = time.perf_counter()
    try:
        fn(ctx, rec)
        rec.status = "ok"
    except _StageMissingError as exc:
        rec.status, rec.message = "missing", str(exc)
    except _StageSkippedError as exc:
        rec.status, rec.message = "skipped", str(exc)
    except _StageFailedError as exc:
        rec.status, rec.message = "failed", str(exc)
    except LasertermError as exc:
        rec.status, rec.message = "failed", str(exc)
    except Exception as exc:  # a bug: keep the traceback for the report
        rec.status, rec.message = "failed", f"{type(exc).__name__}: {exc}"
        rec.stderr += traceback.format_exc()
    rec.seconds = time.perf_counter() - t0


@contextlib.contextmanager
def _progress_bar(enabled: bool, total: int) -> Iterator[Any]:
    if not enabled:
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(total=total, desc="demo", unit="stage", file=sys.stderr, dynamic_ncols=True, leave=True)
    try:
        yield bar
    finally:
        bar.close()


def run_demo(
    out_dir: str | os.PathLike[str] = "lasertherm-demo",
    seed: int = 0,
    quick: bool = False,
    progress: bool = True,
) -> DemoResult:
    """Simulate, calibrate, fuse and evaluate; write ``out_dir/report.html``.

    Raises :class:`InputError` if ``out_dir`` is a file or a non-empty folder not made by the demo.

    Args:
        out_dir: output folder (created; a previous demo run's results in it are replaced). Inside:
            ``data/`` (the simulated bags and truth), one folder per command with its outputs, and
            ``report.html`` (self-contained).
        seed: seed of every simulated session (same seed -> same data -> same numbers).
        quick: small sessions (few views, poses and frames) for tests and a first look.
        progress: a tqdm bar over the stages on stderr.
    """
    out = check_inputs(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("made by lasertherm demo; a new run replaces what is in this folder\n")
    ctx = _Context(out, seed, quick, progress)
    ctx.data["started"] = datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    records = [StageRecord(key, title) for key, title in STAGES]
    functions = _stage_functions()
    report_path: Path | None = None
    with _progress_bar(progress, len(records)) as bar:
        for rec in records:
            if bar is not None:
                bar.set_description_str(rec.title)
            if rec.key == "report":
                t0 = time.perf_counter()
                rec.status, rec.message = "ok", "this page"  # as shown on the page; reset if it fails
                try:
                    report_path = _render(ctx, records, out / "report.html")
                    rec.status = "ok"
                    rec.outputs["report"] = report_path
                except Exception as exc:  # a bug in the report must not hide the stages' results
                    rec.status, rec.message = "failed", f"{type(exc).__name__}: {exc}"
                    rec.stderr = traceback.format_exc()
                rec.seconds = time.perf_counter() - t0
            else:
                _run_stage(ctx, rec, functions[rec.key])
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"{rec.title}: {rec.status}")
    ctx.data["notes"] = ctx.notes
    return DemoResult(out, report_path, seed, quick, records, dict(ctx.numbers), ctx.data)


def _render(ctx: _Context, records: list[StageRecord], path: Path) -> Path:
    ctx.data["notes"] = ctx.notes
    report = build_report(
        records=records,
        data=ctx.data,
        numbers=ctx.numbers,
        seed=ctx.seed,
        quick=ctx.quick,
        settings=ctx.settings,
        environment=environment(),
    )
    return report.write(path)


def environment() -> dict[str, str]:
    """Versions and machine of this run (for the report's metadata)."""
    env = {
        "lasertherm": __version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpus": str(os.cpu_count()),
    }
    for name, module in (
        ("numpy", "numpy"),
        ("scipy", "scipy"),
        ("opencv", "cv2"),
        ("matplotlib", "matplotlib"),
        ("rosbags", "rosbags"),
    ):
        try:
            from importlib.metadata import version

            env[name] = version({"cv2": "opencv-python-headless"}.get(module, module))
        except Exception:
            env[name] = "?"
    return env


def headline(result: DemoResult) -> list[str]:
    """The headline numbers as short lines (what ``lasertherm demo`` prints)."""
    n = result.numbers
    lines = []
    if "intrinsics_fx_err_pct" in n:
        lines.append(
            f"intrinsics: fx {n['intrinsics_fx_err_pct']:+.3f} %, fy {n['intrinsics_fy_err_pct']:+.3f} %, "
            f"cx {n['intrinsics_cx_err_px']:+.2f} px, cy {n['intrinsics_cy_err_px']:+.2f} px vs truth; "
            f"RMS {n['intrinsics_rms_px']:.3f} px"
        )
    for m in METHODS:
        if f"{m}_rotation_err_deg" in n:
            lines.append(
                f"extrinsics ({m}): rotation error {n[f'{m}_rotation_err_deg']:.3f}°, "
                f"translation error {n[f'{m}_translation_err_mm']:.1f} mm vs truth"
            )
    if "fusion_detection_pct" in n:
        false = int(n.get("fusion_false_frames", 0) + n.get("radiator_false_frames", 0))
        empty = int(n.get("fusion_empty_frames", 0) + n.get("radiator_frames", 0))
        lines.append(
            f"fusion: person detected in {n['fusion_detection_pct']:.1f} % of frames with a person in view; "
            f"a false person in {false} of {empty} frames without one"
        )
    if "fusion_bias_cm" in n:
        lines.append(
            f"Bland–Altman (nearest person): bias {n['fusion_bias_cm']:+.2f} cm, "
            f"95 % LoA {n['fusion_loa_low_cm']:+.2f} .. {n['fusion_loa_high_cm']:+.2f} cm"
        )
    return lines


#: Marker file that says a folder is a demo output folder (so that a new run may replace its contents).
MARKER = ".lasertherm-demo"


def check_inputs(out_dir: str | os.PathLike[str]) -> Path:
    """Check that ``out_dir`` is new, empty or a previous demo's folder (whose results a run replaces)."""
    p = Path(out_dir)
    if p.exists() and not p.is_dir():
        raise InputError(f"{str(p)!r} exists and is not a folder; give another OUT_DIR")
    if p.is_dir() and any(p.iterdir()) and not (p / MARKER).is_file():
        raise InputError(
            f"{str(p)!r} is not empty and not a lasertherm demo folder; give a new or empty OUT_DIR"
        )
    return p


# ---- the report -------------------------------------------------------------------------------------
#
# Number formats are fixed here and used for the scorecard, the tables and the printed headline alike, so
# a test can find a command's number in the page by formatting it the same way.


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


def _status(ok: bool | None, quick: bool) -> Status:
    if ok is None:
        return "na"
    if ok:
        return "good"
    return "warn" if quick else "bad"


STATUS_BADGE: dict[str, Status] = {"ok": "good", "failed": "bad", "skipped": "warn", "missing": "na"}

SECTION_IDS = {
    "pipeline": "pipeline",
    "intrinsics": "intrinsics",
    "extrinsics_target": "extrinsics-target",
    "extrinsics_noir": "extrinsics-noir",
    "calibration_error": "calibration-error",
    "fusion": "fusion",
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


def _printed(sec: Section, rec: StageRecord) -> None:
    if rec.command or rec.stdout:
        text = f"$ {rec.command_line}\n{rec.stdout}" if rec.command else rec.stdout
        sec.pre(text.rstrip(), summary=f"what `{rec.title}` printed")
    if rec.stderr.strip() and rec.status != "ok":
        sec.pre(rec.stderr.rstrip()[-6000:], summary="error output", open=True)


def _stage_state(sec: Section, rec: StageRecord) -> bool:
    """Fill ``sec`` for a stage that is not ok; return True if the stage is ok."""
    if rec.status == "ok":
        if rec.message:
            sec.notice(rec.message, "warn" if "simulator's" in rec.message else "info")
        return True
    if rec.status == "missing":
        sec.unavailable(rec.message)
    elif rec.status == "skipped":
        sec.notice(f"Skipped: {rec.message}", "warn")
        sec.available = False
    else:
        sec.notice(f"Failed: {rec.message}", "warn")
        _printed(sec, rec)
    return False


def _scorecard(rep: Report, records: list[StageRecord], n: dict[str, float], quick: bool, seed: int) -> None:
    recs = {r.key: r for r in records}

    def na(label: str, key: str, target: str) -> None:
        st = recs[key]
        why = {"missing": "not available in this build", "skipped": "skipped", "failed": "failed"}.get(
            st.status, st.status
        )
        rep.score(label, "n/a", why, status="bad" if st.status == "failed" else "na", target=target)

    g = GOALS
    if "intrinsics_fx_err_pct" in n:
        fx, fy, cx, cy = (
            n[f"intrinsics_{k}"] for k in ("fx_err_pct", "fy_err_pct", "cx_err_px", "cy_err_px")
        )
        ok = max(abs(fx), abs(fy)) <= g["focal_rel_pct"] and max(abs(cx), abs(cy)) <= g["principal_px"]
        rep.score(
            "Intrinsics fx / fy error",
            f"{fmt_pct(fx)} / {fmt_pct(fy)}",
            f"cx {fmt_px(cx)}, cy {fmt_px(cy)} · RMS {n['intrinsics_rms_px']:.3f} px · goal ±0.3 %, ±1 px",
            status=_status(ok, quick),
            target=SECTION_IDS["intrinsics"],
        )
    else:
        na("Intrinsics error", "intrinsics", SECTION_IDS["intrinsics"])
    for m, label in (("target", "Extrinsics · target method"), ("noir", "Extrinsics · NoIR method")):
        if f"{m}_rotation_err_deg" in n:
            r, t = n[f"{m}_rotation_err_deg"], n[f"{m}_translation_err_mm"]
            gr, gt = g[f"{m}_rotation_deg"], g[f"{m}_translation_mm"]
            rep.score(
                label,
                f"{fmt_deg(r)} · {fmt_mm(t)}",
                f"error vs truth · goal ≤ {gr}° · ≤ {gt:g} mm",
                status=_status(r <= gr and t <= gt, quick),
                target=SECTION_IDS["calibration_error"],
            )
        else:
            na(label, f"extrinsics_{m}", SECTION_IDS[f"extrinsics_{m}"])
    if "fusion_bias_cm" in n:
        b, lo, hi = n["fusion_bias_cm"], n["fusion_loa_low_cm"], n["fusion_loa_high_cm"]
        ok = abs(b) <= g["bias_cm"] and lo >= -g["loa_cm"] and hi <= g["loa_cm"]
        rep.score(
            "Fusion range bias",
            fmt_cm(b),
            f"95 % LoA {fmt_cm(lo)} .. {fmt_cm(hi)} · goal |bias| ≤ 1 cm, LoA within ±3 cm",
            status=_status(ok, quick),
            target=SECTION_IDS["agreement"],
        )
    else:
        na("Fusion range bias", "agreement", SECTION_IDS["agreement"])
    if "fusion_detection_pct" in n:
        d = n["fusion_detection_pct"]
        false = int(n.get("fusion_false_frames", 0) + n.get("radiator_false_frames", 0))
        empty = int(n.get("fusion_empty_frames", 0) + n.get("radiator_frames", 0))
        rep.score(
            "Person detection rate",
            f"{d:.1f} %",
            f"of {int(n['fusion_frames_with_person'])} frames with a person in view · {false} false in "
            f"{empty} frames without a person · goal ≥ 99 %, 0 false",
            status=_status(d >= g["detection_pct"] and false == 0, quick),
            target=SECTION_IDS["fusion"],
        )
    else:
        na("Person detection rate", "fuse", SECTION_IDS["fusion"])
    bad = [r for r in records if r.status != "ok"]
    mode = "quick" if quick else "full"
    rep.score(
        "Demo run",
        f"{sum(r.seconds for r in records):.0f} s",
        f"{mode} · seed {seed} · {len(records) - len(bad)} of {len(records)} stages ok",
        status="good" if not bad else ("bad" if any(r.status == "failed" for r in bad) else "warn"),
        target=SECTION_IDS["pipeline"],
    )


def _pipeline_section(rep: Report, records: list[StageRecord], notes: list[str]) -> None:
    sec = rep.section("Pipeline", SECTION_IDS["pipeline"])
    sec.paragraph(
        "The demo simulated recordings with known truth, wrote them as ROS bags, and ran the "
        "lasertherm commands on those bags exactly as on a real recording. Every number below is read "
        "back from the files the commands wrote or from what they printed."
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
        sec.pre("\n".join(f"$ {c}" for c in cmds), summary="the commands, ready to re-run")


def _intrinsics_section(rep: Report, recs: dict[str, StageRecord], data: dict[str, Any]) -> None:
    sec = rep.section("Intrinsics: thermal and NoIR cameras", SECTION_IDS["intrinsics"])
    sec.paragraph(
        "calibrate-intrinsics on simulated bags of a heated 9×6 circle grid (3.75 cm spacing), seen by the "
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
    if not _stage_state(sec, rec):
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
    _command_figures(sec, d["figures"], "intrinsics", kind.replace("_", "-"))
    bad = [v for v in views if v.get("status") != "used"]
    if views:
        sec.table(
            ["view", "status", "RMS [px]", "reason"],
            [[v.get("name"), v.get("status"), v.get("error_px"), v.get("reason")] for v in views],
            caption=f"Per-view reprojection error ({used} used, {len(bad)} not used)",
            precision=3,
            summary=f"per-view table ({len(views)} views)",
        )
    _printed(sec, rec)
    return True


def _embed(
    sec: Section, path: str | os.PathLike[str], caption: str, fig_id: str, size: FigureSize = "auto"
) -> None:
    """Embed an image file a command wrote; one over 1 MB is shown as JPEG (the file itself is unchanged)."""
    from lasertherm.report.figures import compact_image

    data = Path(path).read_bytes()
    shown = compact_image(data)
    if shown is not data:
        caption = caption.rstrip(".") + f" (shown as JPEG; the original PNG is {path})."
    sec.figure(shown, caption, fig_id, size=size)


def _command_figures(sec: Section, figures: list[Path], kind: str, prefix: str) -> None:
    """Embed the PNGs a command wrote (its --report folder), known ones first, with their captions."""
    order = FIGURE_ORDER[kind]
    figs = sorted(figures, key=lambda f: (order.index(f.name) if f.name in order else len(order), f.name))
    n_rest = sum(f.name != order[0] for f in figs)
    for f in figs:
        size: FigureSize = "wide" if f.name == order[0] else ("half" if n_rest > 1 else "auto")
        caption = FIGURE_CAPTIONS.get(f.name, f.stem.replace("_", " "))
        _embed(sec, f, caption, fig_id=f"{prefix}-{f.stem}", size=size)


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


def _extrinsics_section(rep: Report, rec: StageRecord, data: dict[str, Any], method: str) -> None:
    title = {"target": "Extrinsics: target method", "noir": "Extrinsics: NoIR method (the paper's)"}[method]
    sec = rep.section(title, SECTION_IDS[f"extrinsics_{method}"])
    sec.paragraph(
        {
            "target": "calibrate-extrinsics --method target: still poses of the V target found in the "
            "recording; per pose the V fitted in the scan and the target's outline in the thermal image; one "
            "joint robust least-squares over all poses. Below: the scan with the fitted V per pose, the "
            "residuals and the parameters' standard deviations, as the command reported them.",
            "noir": "calibrate-extrinsics --method noir: the scan line found in the NoIR image, its "
            "intersections with the triangle edges mapped into the thermal image, and solvePnP against the "
            "laser's edge points (paper §3.3.2–3.3.3, automated).",
        }[method]
    )
    if not _stage_state(sec, rec):
        return
    d = data[f"extrinsics_{method}"]
    _mapping_blocks(sec, d["mapping"])
    _command_figures(sec, d["figures"], "extrinsics", f"extrinsics-{method}")
    _printed(sec, rec)


def _error_section(
    rep: Report, recs: dict[str, StageRecord], data: dict[str, Any], n: dict[str, float]
) -> None:
    from lasertherm.report.figures import MethodError, calibration_error_chart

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


def _pick_overlays(
    pairs: list[dict[str, Any]], overlays: list[Path], k: int
) -> list[tuple[Path, dict[str, Any]]]:
    """Overlay pictures of frames with a detected person, spread over the true distances (``k`` of them).

    ``fuse --overlay-dir`` names the picture of the ``i``-th fused frame ``overlay_<i:06d>.png`` (the ``i``-th
    line of the JSONL file).
    """
    import re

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


def _fusion_section(
    rep: Report, recs: dict[str, StageRecord], data: dict[str, Any], n: dict[str, float], k: int
) -> None:
    sec = rep.section("Fusion: persons at several distances", SECTION_IDS["fusion"])
    persons_ok = _fusion_persons(sec, recs["fuse"], data, n, k)
    sec.heading("The empty room with the radiator")
    sec.paragraph(
        "fuse on a recording of the room with only the 55 °C radiator in view: the paper's hottest-object "
        "rule finds the radiator; no person may be reported."
    )
    radiator_ok = _stage_state(sec, recs["fuse_radiator"])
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
            _embed(
                sec,
                f,
                f"{f.name}: the radiator is the hottest object, and no person",
                fig_id="overlay-radiator",
                size="half",
            )
        _printed(sec, recs["fuse_radiator"])
    sec.available = persons_ok or radiator_ok


def _hottest_text(n: dict[str, float]) -> str:
    if "radiator_hottest_c" not in n:
        return "–"
    return f"{n['radiator_hottest_c']:.1f} °C at {n['radiator_hottest_range_m']:.2f} m"


def _fusion_persons(
    sec: Section, rec: StageRecord, data: dict[str, Any], n: dict[str, float], k: int
) -> bool:
    """The persons recording: numbers, timeline, overlays. Returns whether the stage ran."""
    from lasertherm.report.figures import range_timeline_chart

    sec.paragraph(
        "fuse on the simulated bag of persons walking at 0.5–10 m: every beam in the camera's view gets the "
        "temperature of its pixel; warm clusters in the human band with a plausible width are persons, "
        "reported with the distance to the nearest point of the body. Overlays as the command drew them."
    )
    if not _stage_state(sec, rec):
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
            "blind zone (printed by fuse)": f"{n['fusion_blind_zone_m']:.2f} m"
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
        _embed(
            sec,
            f,
            f"{f.name}: true range {p['truth_range_m']:.2f} m, reported {p['range_m']:.2f} m, "
            f"{p['n_detected']} person(s)",
            fig_id=f"overlay-{j}",
            size="half",
        )
    if not picks:
        sec.notice("No overlay picture with a detected person was written.", "warn")
    _printed(sec, rec)
    return True


def _agreement_section(rep: Report, rec: StageRecord, data: dict[str, Any]) -> None:
    sec = rep.section("Bland–Altman agreement", SECTION_IDS["agreement"])
    sec.paragraph(
        "agreement of the fused nearest-person range with the simulator's true range (the paper's Fig. 7): "
        "differences against means, bias and 95 % limits of agreement with their confidence intervals."
    )
    if not _stage_state(sec, rec):
        return
    a = data["agreement"]["summary"]

    def cm(x: float) -> str:
        return fmt_cm(100.0 * float(x))

    sec.table(
        ["statistic", "value", "95 % CI"],
        [
            ["pairs", str(a["n"]), ""],
            ["bias", cm(a["bias"]), f"{cm(a['bias_ci'][0])} .. {cm(a['bias_ci'][1])}"],
            ["sd", f"{100 * float(a['sd']):.2f} cm", ""],
            ["lower LoA", cm(a["loa_low"]), f"{cm(a['loa_low_ci'][0])} .. {cm(a['loa_low_ci'][1])}"],
            ["upper LoA", cm(a["loa_high"]), f"{cm(a['loa_high_ci'][0])} .. {cm(a['loa_high_ci'][1])}"],
            ["RMSE", f"{100 * float(a['rmse']):.2f} cm", ""],
            ["max |d|", f"{100 * float(a['max_abs']):.2f} cm", ""],
        ],
    )
    bands = a.get("bands") or []
    if bands:
        sec.table(
            ["band [m]", "n", "bias [cm]", "sd [cm]", "mean |d| [cm]", "max |d| [cm]"],
            [
                [
                    f"{b['low']:.1f}–{b['high']:.1f}",
                    b["n"],
                    100 * b["bias"],
                    100 * b["sd"],
                    100 * b["mean_abs"],
                    100 * b["max_abs"],
                ]
                for b in bands
            ],
            caption="Error per distance band (of the true range)",
            precision=2,
        )
    _embed(
        sec,
        data["agreement"]["plot"],
        "Bland–Altman plot, as agreement --plot drew it.",
        fig_id="bland-altman",
    )
    _printed(sec, rec)


def _metadata_section(
    rep: Report,
    records: list[StageRecord],
    data: dict[str, Any],
    seed: int,
    quick: bool,
    settings: DemoSettings,
    environment: dict[str, str],
) -> None:
    from lasertherm.report.figures import stage_timings_chart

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


def build_report(
    *,
    records: list[StageRecord],
    data: dict[str, Any],
    numbers: dict[str, float],
    seed: int,
    quick: bool,
    settings: DemoSettings,
    environment: dict[str, str],
) -> Report:
    """The demo's :class:`lasertherm.report.html.Report` from the stage records and what they read back."""
    recs = {r.key: r for r in records}
    missing = [r.title for r in records if r.status == "missing"]
    subtitle = (
        f"Simulated rig · seed {seed} · {'quick' if quick else 'full'} demo · {data.get('started', '')}"
        f" · lasertherm {__version__}"
    )
    footer = "Generated by `lasertherm demo`."
    if missing:
        footer += " Not available in this build: " + ", ".join(missing) + "."
    rep = Report("lasertherm — laser × thermal calibration and fusion report", subtitle, footer)
    _scorecard(rep, records, numbers, quick, seed)
    _pipeline_section(rep, records, data.get("notes", []))
    _intrinsics_section(rep, recs, data)
    _extrinsics_section(rep, recs["extrinsics_target"], data, "target")
    _extrinsics_section(rep, recs["extrinsics_noir"], data, "noir")
    _error_section(rep, recs, data, numbers)
    _fusion_section(rep, recs, data, numbers, settings.n_overlays)
    _agreement_section(rep, recs["agreement"], data)
    _metadata_section(rep, records, data, seed, quick, settings, environment)
    return rep
