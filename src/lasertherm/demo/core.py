"""What every part of the demo shares: settings, the record of a stage, the run's context, the section type.

A :class:`DemoSection` bundles the stages that produce one part of the report with the functions that draw
it (its report section and its scorecard tiles); :mod:`lasertherm.demo.sections` lists them in order.
"""

from __future__ import annotations

import shlex
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from lasertherm.errors import InputError
from lasertherm.report.html import Report

__all__ = [
    "GOALS",
    "INTRINSICS_KIND",
    "METHODS",
    "Context",
    "DemoResult",
    "DemoSection",
    "DemoSettings",
    "ReportInputs",
    "Stage",
    "StageFailedError",
    "StageRecord",
    "StageSkippedError",
    "StageStatus",
]

StageStatus = Literal["ok", "failed", "skipped"]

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

#: Extrinsic methods the demo runs, in order.
METHODS = ("target", "noir")

#: Session kind (and output folder) of each camera's intrinsics recording.
INTRINSICS_KIND = {"thermal": "intrinsics", "noir": "intrinsics_noir"}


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
    smoke_duration_s: float = 1.6
    smoke_empty_s: float = 0.6
    smoke_overlays: int = 3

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
                smoke_duration_s=1.0,
                smoke_empty_s=0.4,
                smoke_overlays=2,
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
        status: ``ok``, ``failed`` (ran and failed) or ``skipped`` (an input it needs is not there).
        seconds: wall time. command: the ``lasertherm ...`` command that does the same from a shell.
        stdout: the summary the library returned (what that command prints). stderr: the traceback of a bug.
        message: why it is not ``ok`` (one line) or a note. outputs: name -> path of the files it wrote.
        result: the library's result object (``IntrinsicsCalibration``, ``ExtrinsicsCalibration``,
            ``FuseSummary``, ``Agreement``, a simulated ``Session``'s files ...), None if it did not run.
    """

    key: str
    title: str
    status: StageStatus = "skipped"
    seconds: float = 0.0
    command: list[str] = field(default_factory=list)
    stdout: str = ""
    stderr: str = ""
    message: str = ""
    outputs: dict[str, Path] = field(default_factory=dict)
    result: Any = None

    @property
    def command_line(self) -> str:
        return " ".join(shlex.quote(a) for a in self.command)


@dataclass
class DemoResult:
    """The outcome of :func:`lasertherm.demo.run_demo`.

    Attributes:
        out_dir: the output folder. report: ``out_dir/report.html`` (None if rendering failed).
        seed, quick: the run's settings. stages: every stage in order.
        numbers: headline numbers shown in the scorecard (names below), each computed from a stage's output
            files and the simulator's truth files.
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
    def failed(self) -> list[str]:
        return [s.key for s in self.stages if s.status == "failed"]

    @property
    def ok(self) -> bool:
        return not self.failed and self.report is not None

    @property
    def total_seconds(self) -> float:
        return sum(s.seconds for s in self.stages)


class StageSkippedError(Exception):
    """An input the stage needs is not there (an earlier stage did not produce it)."""


class StageFailedError(Exception):
    """The stage ran and failed (message: one line)."""


class Context:
    """State shared by the stages of one run: settings, the simulated sessions' files and truth, and what
    the stages found (``data``, ``numbers``) for the report."""

    def __init__(self, out_dir: Path, seed: int, quick: bool, progress: bool) -> None:
        self.out = out_dir
        self.seed = seed
        self.quick = quick
        self.progress = progress
        self.settings = DemoSettings.for_mode(quick)
        self.files: dict[str, Any] = {}  # session kind -> lasertherm.io.sessions.SessionFiles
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

    def need(self, kind: str, what: str) -> Any:
        """The files of the simulated session ``kind``; skips the stage if that session was not made."""
        files = self.files.get(kind)
        if files is None:
            raise StageSkippedError(f"needs the simulated {kind} session ({what})")
        return files

    def note(self, rec: StageRecord, note: str) -> None:
        """Record a substitution (e.g. the simulator's true camera used) on the stage and the page."""
        rec.message = (rec.message + "; " if rec.message else "") + note
        self.notes.append(f"{rec.title}: {note}")


@dataclass
class ReportInputs:
    """What the report's sections are drawn from (the records of the run and what its stages found)."""

    records: list[StageRecord]
    data: dict[str, Any]
    numbers: dict[str, float]
    seed: int
    quick: bool
    settings: DemoSettings
    environment: dict[str, str]

    @property
    def recs(self) -> dict[str, StageRecord]:
        return {r.key: r for r in self.records}


@dataclass(frozen=True)
class Stage:
    """One step of the run: ``run(ctx, rec)`` fills ``rec`` (outputs, result, message) and ``ctx``; it
    raises :class:`StageSkippedError` / :class:`StageFailedError` or a :class:`LaserthermError`."""

    key: str
    title: str
    run: Callable[[Context, StageRecord], None]


@dataclass(frozen=True)
class DemoSection:
    """A part of the demo: its stages (run in order) and how it is drawn.

    Attributes:
        key: id. stages: what it runs. render: adds its section(s) to the report (None: nothing to show).
        score: adds its scorecard tile(s) (None: no tile). headline: its lines of what ``lasertherm demo``
            prints (None: none).
    """

    key: str
    stages: tuple[Stage, ...] = ()
    render: Callable[[Report, ReportInputs], None] | None = None
    score: Callable[[Report, ReportInputs], None] | None = None
    headline: Callable[[dict[str, float]], list[str]] | None = None
