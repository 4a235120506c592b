"""``lasertherm agreement``: Bland–Altman agreement of two CSV columns."""

from __future__ import annotations

import argparse
import csv
import io
import itertools
import json
import math
from pathlib import Path
from typing import Any

from lasertherm.errors import InputError
from lasertherm.evaluation.agreement import DEFAULT_BANDS, bland_altman, format_agreement
from lasertherm.io.files import check_input_file, write_text_atomic


def read_columns(path: str, names: list[str]) -> dict[str, list[float]]:
    """Read numeric columns of a CSV file (empty cells, 'nan' and 'null'/'None' — a person without a range
    in ``fuse``'s JSON — become NaN). The text may be UTF-8 (with or without a byte-order mark, as Excel
    writes it) or, failing that, Latin-1 / Windows-1252."""
    p = check_input_file(path, "measurements file")
    try:
        return _read_columns(p, names)
    except csv.Error as err:
        raise InputError(f"measurements file {path!r} is not a readable CSV: {err}") from err


def _read_columns(p: Path, names: list[str]) -> dict[str, list[float]]:
    path = str(p)
    raw = p.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("cp1252", errors="replace")  # Latin-1 / Windows-1252 (Excel's "CSV" on Windows)
    if "\x00" in text:
        raise InputError(
            f"measurements file {path!r} holds NUL bytes (UTF-16 or binary?); save it as a UTF-8 CSV"
        )
    with io.StringIO(text, newline="") as fh:
        reader = csv.DictReader(fh)
        header = reader.fieldnames or []
        for n in names:
            if n not in header:
                raise InputError(
                    f"column {n!r} not in {path!r}; columns present: {', '.join(header) or 'none'}"
                )
        out: dict[str, list[float]] = {n: [] for n in names}
        for lineno, row in enumerate(reader, start=2):
            for n in names:
                cell = (row.get(n) or "").strip()
                try:
                    missing = not cell or cell.lower() in ("null", "none")
                    out[n].append(math.nan if missing else float(cell))
                except ValueError as err:
                    raise InputError(f"{path}:{lineno}: column {n!r} holds {cell!r}, not a number") from err
    return out


def _parse_bands(text: str) -> tuple[float, ...]:
    try:
        edges = tuple(float(b) for b in text.split(","))
    except ValueError as err:
        raise InputError(
            f"--bands takes comma-separated numbers (metres), e.g. 0,1,2,4,7,10.5; got {text!r}"
        ) from err
    if not all(math.isfinite(b) for b in edges):
        raise InputError(f"--bands must be finite numbers (no nan, inf), got {text!r}; e.g. 0,1,2,4,7,10.5")
    if len(edges) < 2 or any(b <= a for a, b in itertools.pairwise(edges)):
        raise InputError(f"--bands needs at least two increasing edges, got {text!r}")
    return edges


def _json_safe(value: Any) -> Any:
    """``value`` with NaN/±Inf replaced by None (JSON has no such numbers)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def run(args: argparse.Namespace) -> int:
    if args.plot:
        from lasertherm.report.agreement_plot import plot_format

        plot_format(args.plot)  # a suffix matplotlib cannot write is refused before any work
    cols = read_columns(args.measurements, [args.reference, args.measured])
    bands = DEFAULT_BANDS if args.bands is None else _parse_bands(args.bands)
    result = bland_altman(cols[args.reference], cols[args.measured], bands, args.reference, args.measured)
    print(format_agreement(result))
    ref, mea = cols[args.reference], cols[args.measured]
    no_measure = sum(1 for r, m in zip(ref, mea, strict=True) if math.isfinite(r) and not math.isfinite(m))
    if no_measure:
        print(f"{no_measure} row(s) with a reference but no measured value (range null) left out")
    summary: dict[str, Any] = result.to_dict()
    summary["rows_without_measurement"] = no_measure
    if args.json:
        write_text_atomic(args.json, json.dumps(_json_safe(summary), indent=2, allow_nan=False) + "\n")
    if args.plot:
        from lasertherm.report.agreement_plot import plot_agreement

        plot_agreement(cols[args.reference], cols[args.measured], result, args.plot)
        print(f"plot: {args.plot}")
    return 0


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p: argparse.ArgumentParser = sub.add_parser(
        "agreement",
        help="Bland–Altman agreement of a measured column against a reference column",
        description="Bias, sd, 95 % limits of agreement with confidence intervals, error per distance band.",
    )
    p.add_argument("measurements", metavar="MEASUREMENTS.csv")
    p.add_argument(
        "--reference", required=True, metavar="COLUMN", help="reference column (e.g. truth_range_m)"
    )
    p.add_argument("--measured", required=True, metavar="COLUMN", help="measured column (e.g. range_m)")
    p.add_argument("--plot", metavar="FILE", help="write the Bland–Altman plot here (.png, .pdf, .svg, ...)")
    p.add_argument("--json", metavar="JSON", help="write the summary as JSON here")
    p.add_argument("--bands", metavar="EDGES", help="band edges of the reference, comma separated (m)")
    p.set_defaults(func=run)
    return p
