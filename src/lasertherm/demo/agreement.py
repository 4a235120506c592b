"""Agreement: Bland–Altman of the fused nearest-person range against the simulator's truth (paper Fig. 7).

:func:`lasertherm.evaluation.agreement.bland_altman` on the columns of the fusion stage's
``measurements.csv`` (read back from the file); ``agreement.json`` and ``bland_altman.png`` are written as
``lasertherm agreement MEASUREMENTS --reference truth_range_m --measured range_m --json ... --plot ...``
writes them.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from lasertherm.demo.core import (
    GOALS,
    Context,
    DemoSection,
    ReportInputs,
    Stage,
    StageRecord,
    StageSkippedError,
)
from lasertherm.demo.page import SECTION_IDS, embed, fmt_cm, na_tile, show_output, stage_state, status
from lasertherm.evaluation.agreement import DEFAULT_BANDS, bland_altman, format_agreement
from lasertherm.io.files import write_text_atomic
from lasertherm.report.agreement_plot import plot_agreement
from lasertherm.report.html import Report

__all__ = ["SECTION"]


def stage(ctx: Context, rec: StageRecord) -> None:
    if ctx.data.get("fusion") is None:
        raise StageSkippedError("needs the fused detections")
    measurements = ctx.out / "fusion" / "measurements.csv"
    out = ctx.fresh(ctx.out / "agreement")
    plot, summary = out / "bland_altman.png", out / "agreement.json"
    rec.command = [
        "lasertherm", "agreement", str(measurements), "--reference", "truth_range_m", "--measured", "range_m",
        "--plot", str(plot), "--json", str(summary),
    ]  # fmt: skip
    truth, measured = _columns(measurements, "truth_range_m", "range_m")
    result = bland_altman(truth, measured, DEFAULT_BANDS, "truth_range_m", "range_m")
    write_text_atomic(summary, json.dumps(result.to_dict(), indent=2) + "\n")
    plot_agreement(truth, measured, result, plot)
    rec.result, rec.stdout = result, format_agreement(result)
    rec.outputs.update({"plot": plot, "json": summary})
    a = json.loads(summary.read_text(encoding="utf-8"))
    ctx.data["agreement"] = {"summary": a, "plot": plot}
    ctx.numbers["fusion_bias_cm"] = 100.0 * float(a["bias"])
    ctx.numbers["fusion_sd_cm"] = 100.0 * float(a["sd"])
    ctx.numbers["fusion_loa_low_cm"] = 100.0 * float(a["loa_low"])
    ctx.numbers["fusion_loa_high_cm"] = 100.0 * float(a["loa_high"])
    ctx.numbers["fusion_pairs"] = float(a["n"])


def _columns(path: Path, *names: str) -> list[list[float]]:
    """Numeric columns of the measurements CSV the fusion stage wrote (empty cells are NaN)."""
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return [[float(r[n]) if r[n] else math.nan for r in rows] for n in names]


def render(rep: Report, inp: ReportInputs) -> None:
    rec, data = inp.recs["agreement"], inp.data
    sec = rep.section("Bland–Altman agreement", SECTION_IDS["agreement"])
    sec.paragraph(
        "Bland–Altman agreement (lasertherm.evaluation.bland_altman, the agreement command) of the fused "
        "nearest-person range with the simulator's true range (the paper's Fig. 7): "
        "differences against means, bias and 95 % limits of agreement with their confidence intervals."
    )
    if not stage_state(sec, rec):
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
    embed(
        sec,
        data["agreement"]["plot"],
        "Bland–Altman plot, as agreement --plot draws it.",
        fig_id="bland-altman",
    )
    show_output(sec, rec)


def score(rep: Report, inp: ReportInputs) -> None:
    n, g = inp.numbers, GOALS
    if "fusion_bias_cm" not in n:
        na_tile(rep, inp.recs["agreement"], "Fusion range bias", SECTION_IDS["agreement"])
        return
    b, lo, hi = n["fusion_bias_cm"], n["fusion_loa_low_cm"], n["fusion_loa_high_cm"]
    ok = abs(b) <= g["bias_cm"] and lo >= -g["loa_cm"] and hi <= g["loa_cm"]
    rep.score(
        "Fusion range bias",
        fmt_cm(b),
        f"95 % LoA {fmt_cm(lo)} .. {fmt_cm(hi)} · goal |bias| ≤ 1 cm, LoA within ±3 cm",
        status=status(ok, inp.quick),
        target=SECTION_IDS["agreement"],
    )


def headline(n: dict[str, float]) -> list[str]:
    if "fusion_bias_cm" not in n:
        return []
    return [
        (
            f"Bland–Altman (nearest person): bias {n['fusion_bias_cm']:+.2f} cm, "
            f"95 % LoA {n['fusion_loa_low_cm']:+.2f} .. {n['fusion_loa_high_cm']:+.2f} cm"
        )
    ]


SECTION = DemoSection(
    "agreement",
    stages=(Stage("agreement", "agreement", stage),),
    render=render,
    score=score,
    headline=headline,
)
