"""The demo: simulate a full session, calibrate, fuse, evaluate, and report (``lasertherm demo``).

:func:`run_demo` does what a user with a real rig would do, on recordings of the simulator (whose truth is
known), with the library's front door (:mod:`lasertherm.api`, the functions the commands wrap):

1. simulate the sessions with :mod:`lasertherm.sim` — a heated circle grid (intrinsics), the V target held
   at still poses with NoIR frames (extrinsics), persons at 0.5–10 m and the empty room with the radiator
   (fusion), the room in light, medium and dense smoke (:mod:`.smoke`) — and write them as bags with their
   camera, target and truth files (``OUT_DIR/data/``);
2. calibrate the intrinsics, ``T_camera_laser`` by the target method and by the NoIR method, fuse, and
   compute the Bland–Altman agreement, writing into ``OUT_DIR/<stage>/`` the files the corresponding
   commands write (camera YAML, extrinsics YAML, report figures, ``detections.jsonl``, overlays,
   ``agreement.json``, the Bland–Altman plot);
3. read those files back, compare them with the simulator's truth and render ``OUT_DIR/report.html``.

Every number in the report comes from those output files; the only numbers the demo computes itself are the
errors against the truth (estimate from the output file, truth from the simulator's truth file) and the
smoke table (``detections.jsonl`` against ``truth.jsonl``, :mod:`lasertherm.evaluation.smoke`). A stage
whose input is missing (an earlier stage failed) is ``skipped``; one that fails is ``failed`` with its
message, and the run goes on. Where a later stage runs on the simulator's true camera model or extrinsics
because a calibration stage failed, the report says so.

Layout: :mod:`.core` (settings, :class:`StageRecord`, :class:`DemoResult`, the run's :class:`Context`,
:class:`DemoSection`), :mod:`.page` (number formats and the report's frame), one module per section —
:mod:`.data`, :mod:`.intrinsics`, :mod:`.extrinsics`, :mod:`.fusion`, :mod:`.smoke` (persons in light,
medium and dense smoke: the smoke table and overlays), :mod:`.latency`, :mod:`.agreement` — the list of
sections :mod:`.sections`, and :mod:`.run` (:func:`run_demo`, :func:`build_report`, :func:`headline`).

Adding a section (as :mod:`.smoke` and :mod:`.latency` were added):

1. write ``lasertherm/demo/<name>.py`` with the stage functions ``def stage(ctx: Context, rec: StageRecord)
   -> None`` — take inputs from ``ctx.files`` / ``ctx.data`` (``ctx.need(kind, what)`` skips the stage if a
   session is missing), call library functions, write into ``ctx.fresh(ctx.out / "<name>")``, and record
   ``rec.outputs``, ``rec.result``, ``rec.stdout`` (a summary), ``rec.command`` (the equivalent command) and
   the numbers in ``ctx.numbers`` / what the page shows in ``ctx.data``; raise ``StageFailedError`` with
   a one-line reason when the result is unusable;
2. optionally ``render(rep, inp)`` (``rep.section(title, id)`` then tables, figures; begin with
   ``if not stage_state(sec, inp.recs[key]): return`` so that a failed or skipped stage is shown as
   such), ``score(rep, inp)`` (scorecard tiles; :func:`lasertherm.demo.page.na_tile` when the number is
   missing) and ``headline(numbers) -> list[str]``;
3. end the module with ``SECTION = DemoSection("<name>", stages=(Stage(key, title, stage), ...),
   render=render, score=score, headline=headline)``, add the section's page id to
   :data:`lasertherm.demo.page.SECTION_IDS` and the SECTION to :data:`lasertherm.demo.sections.SECTIONS`
   at the place where it should run and appear (after the sections whose outputs it uses);
4. test it in ``tests/demo/`` against its result objects and the files it wrote (not the page's text).

A new session for the section is simulated by its own first stage (see :mod:`.data`), so that the other
sections stay as they are and the demo's numbers for a seed do not change.
"""

from __future__ import annotations

from lasertherm.demo.core import (
    GOALS,
    Context,
    DemoResult,
    DemoSection,
    DemoSettings,
    ReportInputs,
    Stage,
    StageFailedError,
    StageRecord,
    StageSkippedError,
)
from lasertherm.demo.page import SECTION_IDS, fmt_cm, fmt_deg, fmt_mm, fmt_pct, fmt_px
from lasertherm.demo.run import MARKER, STAGES, build_report, check_inputs, environment, headline, run_demo
from lasertherm.demo.sections import SECTIONS

__all__ = [
    "GOALS",
    "MARKER",
    "SECTIONS",
    "SECTION_IDS",
    "STAGES",
    "Context",
    "DemoResult",
    "DemoSection",
    "DemoSettings",
    "ReportInputs",
    "Stage",
    "StageFailedError",
    "StageRecord",
    "StageSkippedError",
    "build_report",
    "check_inputs",
    "environment",
    "fmt_cm",
    "fmt_deg",
    "fmt_mm",
    "fmt_pct",
    "fmt_px",
    "headline",
    "run_demo",
]
