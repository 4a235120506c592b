"""Running the demo: :func:`run_demo` runs every section's stages in order and renders ``report.html``.

A stage that raises :class:`~lasertherm.demo.core.StageSkippedError` (an input it needs was not made) is
``skipped``; one that raises :class:`~lasertherm.demo.core.StageFailedError`, a
:class:`~lasertherm.errors.LaserthermError` or a bug is ``failed`` with its one-line message (and, for a bug,
the traceback in the report); the stages after it go on. Nothing is substituted silently.
"""

from __future__ import annotations

import contextlib
import os
import platform
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from lasertherm import __version__
from lasertherm.demo.core import (
    Context,
    DemoResult,
    DemoSection,
    DemoSettings,
    ReportInputs,
    StageFailedError,
    StageRecord,
    StageSkippedError,
)
from lasertherm.demo.page import SECTION_IDS, metadata_section, pipeline_section
from lasertherm.demo.sections import SECTIONS
from lasertherm.errors import InputError, LaserthermError
from lasertherm.report.html import Report

__all__ = ["MARKER", "STAGES", "build_report", "check_inputs", "environment", "headline", "run_demo"]

#: Every stage of the run, in order: ``(key, title)``; the last one renders the page.
STAGES: list[tuple[str, str]] = [
    *((st.key, st.title) for sec in SECTIONS for st in sec.stages),
    ("report", "render report.html"),
]


def _run_stage(ctx: Context, rec: StageRecord, fn: Callable[[Context, StageRecord], None]) -> None:
    t0 = time.perf_counter()
    try:
        fn(ctx, rec)
        rec.status = "ok"
    except StageSkippedError as exc:
        rec.status, rec.message = "skipped", str(exc)
    except StageFailedError as exc:
        rec.status, rec.message = "failed", str(exc)
    except LaserthermError as exc:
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
    sections: Sequence[DemoSection] | None = None,
) -> DemoResult:
    """Simulate, calibrate, fuse and evaluate; write ``out_dir/report.html``.

    Raises :class:`InputError` if ``out_dir`` is a file or a non-empty folder not made by the demo.

    Args:
        out_dir: output folder (created; a previous demo run's results in it are replaced). Inside:
            ``data/`` (the simulated bags and truth), one folder per stage with its outputs, and
            ``report.html`` (self-contained).
        seed: seed of every simulated session (same seed -> same data -> same numbers).
        quick: small sessions (few views, poses and frames) for tests and a first look.
        progress: a tqdm bar over the stages on stderr.
        sections: the sections to run (default :data:`lasertherm.demo.sections.SECTIONS`).
    """
    out = check_inputs(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("made by lasertherm demo; a new run replaces what is in this folder\n")
    secs = list(SECTIONS if sections is None else sections)
    ctx = Context(out, seed, quick, progress)
    ctx.data["started"] = datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    stages = [st for sec in secs for st in sec.stages]
    records = [StageRecord(st.key, st.title) for st in stages]
    records.append(StageRecord("report", "render report.html"))
    report_path: Path | None = None
    with _progress_bar(progress, len(records)) as bar:
        for rec, st in zip(records, [*stages, None], strict=True):
            if bar is not None:
                bar.set_description_str(rec.title)
            if st is not None:
                _run_stage(ctx, rec, st.run)
            else:
                t0 = time.perf_counter()
                rec.status, rec.message = "ok", "this page"  # as shown on the page; reset if it fails
                try:
                    report_path = _render(ctx, records, secs, out / "report.html")
                    rec.outputs["report"] = report_path
                except Exception as exc:  # a bug in the report must not hide the stages' results
                    rec.status, rec.message = "failed", f"{type(exc).__name__}: {exc}"
                    rec.stderr = traceback.format_exc()
                rec.seconds = time.perf_counter() - t0
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"{rec.title}: {rec.status}")
    ctx.data["notes"] = ctx.notes
    return DemoResult(out, report_path, seed, quick, records, dict(ctx.numbers), ctx.data)


def _render(ctx: Context, records: list[StageRecord], sections: Sequence[DemoSection], path: Path) -> Path:
    ctx.data["notes"] = ctx.notes
    report = build_report(
        records=records,
        data=ctx.data,
        numbers=ctx.numbers,
        seed=ctx.seed,
        quick=ctx.quick,
        settings=ctx.settings,
        environment=environment(),
        sections=sections,
    )
    return report.write(path)


def build_report(
    *,
    records: list[StageRecord],
    data: dict[str, Any],
    numbers: dict[str, float],
    seed: int,
    quick: bool,
    settings: DemoSettings,
    environment: dict[str, str],
    sections: Sequence[DemoSection] | None = None,
) -> Report:
    """The demo's :class:`lasertherm.report.html.Report` from the stage records and what they read back:
    the scorecard (each section's tiles, then the run's), the pipeline, each section, the run's metadata."""
    secs = list(SECTIONS if sections is None else sections)
    inp = ReportInputs(records, data, numbers, seed, quick, settings, environment)
    subtitle = (
        f"Simulated rig · seed {seed} · {'quick' if quick else 'full'} demo · {data.get('started', '')}"
        f" · lasertherm {__version__}"
    )
    rep = Report(
        "lasertherm — laser × thermal calibration and fusion report",
        subtitle,
        "Generated by `lasertherm demo`.",
    )
    for sec in secs:
        if sec.score is not None:
            sec.score(rep, inp)
    _run_tile(rep, inp)
    pipeline_section(rep, inp)
    for sec in secs:
        if sec.render is not None:
            sec.render(rep, inp)
    metadata_section(rep, inp)
    return rep


def _run_tile(rep: Report, inp: ReportInputs) -> None:
    records = inp.records
    bad = [r for r in records if r.status != "ok"]
    mode = "quick" if inp.quick else "full"
    rep.score(
        "Demo run",
        f"{sum(r.seconds for r in records):.0f} s",
        f"{mode} · seed {inp.seed} · {len(records) - len(bad)} of {len(records)} stages ok",
        status="good" if not bad else ("bad" if any(r.status == "failed" for r in bad) else "warn"),
        target=SECTION_IDS["pipeline"],
    )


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


def headline(result: DemoResult, sections: Sequence[DemoSection] | None = None) -> list[str]:
    """The headline numbers as short lines (what ``lasertherm demo`` prints), section by section."""
    lines: list[str] = []
    for sec in SECTIONS if sections is None else sections:
        if sec.headline is not None:
            lines += sec.headline(result.numbers)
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
