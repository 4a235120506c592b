"""Write a simulated session to disk: bag, camera YAMLs, target YAML, truth YAML, truth CSV."""

from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lasertherm.errors import InputError
from lasertherm.io.bag_writer import BagWriter
from lasertherm.io.camera_yaml import save_camera_yaml
from lasertherm.io.files import dump_yaml, write_text_atomic
from lasertherm.io.target_yaml import save_target
from lasertherm.sim.sessions import TOPICS, Session

#: topic of the multi-echo scans of a smoke session written with ``write_multi_echo``
MULTI_ECHO_TOPIC = "/scan_multi"

BAG_SUFFIX = {"bag": ".bag", "db3": "", "mcap": ""}

TRUTH_CSV_COLUMNS = [
    "stamp",
    "stamp_ns",
    "n_persons",
    "nearest_range_m",
    "nearest_bearing_deg",
    "n_persons_total",
]


@dataclass(frozen=True)
class SessionFiles:
    """Paths written by :func:`write_session` (``None`` where the session has no such content)."""

    bag: Path
    thermal_yaml: Path
    noir_yaml: Path
    target_yaml: Path | None
    truth_yaml: Path
    truth_csv: Path | None
    truth_jsonl: Path | None = None


def _messages(session: Session) -> list[tuple[int, int, Any]]:
    """(stamp, order, item) of every message, sorted by stamp."""
    items: list[tuple[int, int, Any]] = []
    items += [(s.stamp_ns, 0, ("scan", s)) for s in session.scans]
    items += [(f.stamp_ns, 1, ("thermal", f)) for f in session.thermal]
    items += [(f.stamp_ns, 2, ("noir", f)) for f in session.noir]
    if getattr(session, "write_multi_echo", False):  # a smoke session (lasertherm.sim.smoke)
        items += [(m.stamp_ns, 3, ("multi_echo", m)) for m in getattr(session, "multi_echo", [])]
    items.sort(key=lambda x: (x[0], x[1]))
    return items


def truth_csv_text(rows: list[dict[str, Any]]) -> str:
    """CSV text of fusion truth rows (``nan`` where no person is in view)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    # extra scalar columns of a session (e.g. visibility_m in smoke) follow the fixed ones
    extra = [
        k
        for k, v in (rows[0] if rows else {}).items()
        if k not in TRUTH_CSV_COLUMNS and isinstance(v, int | float)
    ]
    columns = TRUTH_CSV_COLUMNS + extra
    w.writerow(columns)
    for r in rows:
        out = []
        for c in columns:
            v = r.get(c, "")
            if isinstance(v, float):
                out.append("nan" if math.isnan(v) else repr(v))
            else:
                out.append(str(v))
        w.writerow(out)
    return buf.getvalue()


def _json_value(v: Any) -> Any:
    if isinstance(v, float):
        return None if not math.isfinite(v) else v
    if isinstance(v, list | tuple):
        return [_json_value(x) for x in v]
    return v


def truth_jsonl_text(rows: list[dict[str, Any]]) -> str:
    """JSON Lines of fusion truth rows, every key of each row (lists too); NaN is written as ``null``."""
    return "".join(
        json.dumps({k: _json_value(v) for k, v in r.items()}, separators=(",", ":"), allow_nan=False) + "\n"
        for r in rows
    )


def read_truth_jsonl(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The truth rows of a ``truth.jsonl`` (what :func:`write_session` wrote; ``null`` stays ``None``)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise InputError(f"cannot read the truth file {p}: {err.strerror or err}") from err
    rows = []
    for n, line in enumerate(text.splitlines(), start=1):
        if line.strip():
            try:
                row = json.loads(line)
            except json.JSONDecodeError as err:
                raise InputError(
                    f"{p}:{n}: not a JSON line ({err.msg}); write it again with simulate"
                ) from err
            if not isinstance(row, dict):
                raise InputError(f"{p}:{n}: a truth row must be a JSON object")
            rows.append(row)
    return rows


def write_session(
    session: Session,
    out_dir: str | os.PathLike[str],
    fmt: str = "bag",
    name: str | None = None,
    progress: bool = False,
) -> SessionFiles:
    """Write ``session`` into ``out_dir``: ``<name>.bag`` (or a ROS 2 folder ``<name>`` for db3/mcap) with
    the topics of :data:`TOPICS`, ``thermal.yaml`` and ``noir.yaml`` (true intrinsics, ROS camera YAML),
    ``target.yaml`` (extrinsics), ``truth.yaml`` and, for fusion, ``truth.csv`` (the scalar columns) and,
    when the rows carry lists (smoke: ``bearings_deg``, ``standing_ranges_m``, ...), ``truth.jsonl`` (every
    key of every row). ``name`` (the bag's stem)
    defaults to the session kind. Every file is written atomically; an existing bag is an error (one
    session per directory: the YAML/CSV names are fixed)."""
    if fmt not in BAG_SUFFIX:
        raise InputError(f"unknown bag format {fmt!r}; use bag, db3 or mcap")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = name or session.kind
    bag = out / f"{stem}{BAG_SUFFIX[fmt]}"
    rig = session.rig
    msgs = _messages(session)
    iterator: Any = msgs
    if progress:
        from tqdm import tqdm

        iterator = tqdm(msgs, desc=f"writing {bag.name}", unit="msg", leave=False)
    with BagWriter(bag, fmt) as w:
        for _stamp, _order, (kind, item) in iterator:
            if kind == "scan":
                w.write_scan(TOPICS["scan"], item)
            elif kind == "multi_echo":
                w.write_multi_echo(MULTI_ECHO_TOPIC, item)
            elif kind == "thermal":
                w.write_thermal(TOPICS["thermal"], item, "mono16")
                w.write_camera_info(TOPICS["thermal_info"], rig.thermal, item.stamp_ns, item.frame_id)
            else:
                w.write_image(TOPICS["noir"], item)
                w.write_camera_info(TOPICS["noir_info"], rig.noir, item.stamp_ns, item.frame_id)
    thermal_yaml = out / "thermal.yaml"
    noir_yaml = out / "noir.yaml"
    save_camera_yaml(rig.thermal, thermal_yaml, "lasertherm simulate: true thermal intrinsics")
    save_camera_yaml(rig.noir, noir_yaml, "lasertherm simulate: true NoIR intrinsics")
    target_yaml = None
    if session.target is not None:
        target_yaml = out / "target.yaml"
        save_target(session.target, target_yaml)
    truth = dict(session.truth)
    truth["bag"] = bag.name
    truth["format"] = fmt
    truth_yaml = out / "truth.yaml"
    write_text_atomic(
        truth_yaml, "# lasertherm simulate: ground truth (docs/simulator.md)\n" + dump_yaml(truth)
    )
    truth_csv = None
    if session.kind == "fusion":
        truth_csv = out / "truth.csv"
        write_text_atomic(truth_csv, truth_csv_text(session.truth_rows))
    truth_jsonl = None
    if session.kind == "fusion" and any(isinstance(v, list) for r in session.truth_rows for v in r.values()):
        truth_jsonl = out / "truth.jsonl"
        write_text_atomic(truth_jsonl, truth_jsonl_text(session.truth_rows))
    return SessionFiles(bag, thermal_yaml, noir_yaml, target_yaml, truth_yaml, truth_csv, truth_jsonl)
