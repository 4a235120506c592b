"""Persons in smoke through real files: family recordings written as bags, fused by ``lasertherm fuse``.

    .venv/bin/python benchmarks/smoke_bags.py [--seeds 1] [--densities light,medium,dense]
        [--scenarios walk,lying,multi,empty] [--members base,multi-echo,1°,Koschmieder]
        [--files ros1-mono16,...] [--cache /work/smoke-cache] [--workers-0 ros1-mono16] [--keep DIR]

benchmarks/smoke.py feeds the recordings to the fusion in memory (it mimics ``fuse``'s pairing). A user has
files: this script writes each recording of benchmarks/smoke_family.py (made differently from our simulator)
as the files a rig's drivers and ``rosbag record`` / ``ros2 bag record`` produce, in several *file variants*
(:data:`FILE_VARIANTS`: ROS 1 ``.bag``, ROS 2 sqlite3 and MCAP, thermal images as ``mono16`` / ``16UC1``
counts with a counts→°C scale or ``32FC1`` °C, big-endian pixels, receive times later than the header stamps,
other topic names and frame_ids, the intrinsics as CameraInfo in the bag or as a camera YAML; the multi-echo
member as ``sensor_msgs/MultiEchoLaserScan``), the true ``T_camera_laser`` as the extrinsics YAML ``fuse``
reads, runs the ``fuse`` command (:func:`lasertherm.cli.main.main`, in this process) and scores its JSONL
with :mod:`lasertherm.evaluation.smoke` against the truth rows.

Per member / file variant / density: the smoke table's columns (seen, right range, wrong range, false
persons) and, frame by frame against ``smoke.py``'s in-memory fusion of the very same recording (same seed):
*equal*: fused frames whose JSON line (persons, hottest, smoke) is the in-memory result's, to the digit.
Where a line differs, the frame is fused again in memory *as stored* (the scans' fields as float32, the
temperatures through the file's counts→°C scale; :func:`as_stored`): *equal as stored* counts the lines
equal to that — a difference there is a file or pairing bug, one only against the float recording is the
file's precision. *Equal persons*: frames whose persons have the in-memory bearings, ranges (to JSON's
0.1 mm) and range sources. Last columns: the real-time factor, median over the bags, of the fuse pass by
its own summary (bag span / the pass's wall time) and of the command by CPU time (bag span / CPU seconds of
the command, its frame worker included); ``--workers-0 KEYS`` also runs those variants' bags with
``--workers 0`` (the default is ``auto``: a frame worker for bags of at least 100 frames; columns
``auto / 0``) and checks that its JSONL is the same.
All data is simulated (benchmarks/smoke_family.py).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import json
import re
import resource
import shutil
import statistics
import subprocess
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from smoke import evaluate
from smoke_family import VARIANTS, FamilySession, family_session

from lasertherm.evaluation.smoke import SmokeTally, score_smoke_frame
from lasertherm.io.bag_writer import BagWriter
from lasertherm.io.camera_yaml import save_camera_yaml
from lasertherm.io.extrinsics_yaml import extrinsics_to_dict, save_extrinsics
from lasertherm.sensors import LaserScan, MultiEchoScan, ThermalEncoding, ThermalFrame

#: The family members measured (short names for ``--members``).
MEMBERS: dict[str, str] = {
    "base": "base 0.25° 25 Hz",
    "multi-echo": "0.25° 25 Hz, multi-echo",
    "1°": "1° 10 Hz, all smoke echoes",
    "Koschmieder": "0.25° 40 Hz, Koschmieder attenuation",
    "27Hz": "0.25° 25 Hz, camera 27 Hz (Optris PI)",
    "1°27Hz": "1° 10 Hz, all smoke echoes, camera 27 Hz",
}


@dataclass(frozen=True)
class FileVariant:
    """How a recording is written to files (module docstring).

    Attributes:
        name: short name. fmt: ``bag`` (ROS 1), ``db3`` / ``mcap`` (ROS 2 folder).
        image_encoding: ``mono16``, ``16UC1`` or ``32FC1``; thermal: the counts→°C scale of the 16-bit ones as
            ``fuse --thermal-encoding`` takes it (None: the default, Optris). big_endian: 16-bit pixels MSB
            first. camera: ``yaml`` (``--camera thermal.yaml``) or ``bag`` (CameraInfo beside the images).
        scan_delay_ms, frame_delay_ms, jitter_ms: receive time = header stamp + delay + U(0, jitter).
        scan_topic, thermal_topic, laser_frame, camera_frame: names (the CameraInfo is the thermal topic's
            ``camera_info`` sibling).
    """

    name: str
    fmt: str
    image_encoding: str = "mono16"
    thermal: str | None = None
    big_endian: bool = False
    camera: str = "yaml"
    scan_delay_ms: float = 0.0
    frame_delay_ms: float = 0.0
    jitter_ms: float = 0.0
    scan_topic: str = "/scan"
    thermal_topic: str = "/thermal/image_raw"
    laser_frame: str = "laser"
    camera_frame: str = "thermal_optical_frame"

    def encoding(self) -> ThermalEncoding | None:
        """The counts→°C scale of the 16-bit encodings (None for ``32FC1``)."""
        if self.image_encoding == "32FC1":
            return None
        return ThermalEncoding.parse(self.thermal) if self.thermal else ThermalEncoding()


FILE_VARIANTS: list[FileVariant] = [
    FileVariant("ROS 1, mono16 Optris, CameraInfo in the bag", "bag", camera="bag"),
    FileVariant("ROS 2 sqlite3, 32FC1 °C", "db3", image_encoding="32FC1"),
    FileVariant(
        "ROS 2 MCAP, 16UC1 centikelvin (Lepton)", "mcap", image_encoding="16UC1", thermal="lepton-centikelvin"
    ),
    FileVariant(
        "ROS 1, mono16 0.04 K/count big-endian, late receive times, other names",
        "bag",
        thermal="0.04,-273.15",
        big_endian=True,
        camera="bag",
        scan_delay_ms=1.0,
        frame_delay_ms=40.0,
        jitter_ms=8.0,
        scan_topic="/front/scan",
        thermal_topic="/flir/image_raw",
        laser_frame="front_laser",
        camera_frame="flir_optical_frame",
    ),
]

#: short names for ``--files``
FILE_KEYS = ["ros1-mono16", "ros2-32fc1", "mcap-16uc1", "ros1-late-names"]


def write_files(
    session: FamilySession, fv: FileVariant, out_dir: Path, seed: int = 0
) -> tuple[Path, list[str]]:
    """Write ``session`` as ``fv`` says into ``out_dir``: the bag, ``extrinsics.yaml`` (the true
    ``T_camera_laser``) and, for ``camera="yaml"``, ``thermal.yaml``. Returns the bag's path and the
    ``fuse`` arguments that go with the files (topics, camera, encoding; not ``-o``)."""
    rig = session.rig
    out_dir.mkdir(parents=True, exist_ok=True)
    bag = out_dir / ("rec.bag" if fv.fmt == "bag" else "rec")
    rng = np.random.default_rng([seed, 16])
    info_topic = fv.thermal_topic.rsplit("/", 1)[0] + "/camera_info"
    multi = session.multi_echo
    items: list[tuple[int, int, Any]] = [
        (s.stamp_ns + round((fv.scan_delay_ms + fv.jitter_ms * rng.random()) * 1e6), 0, s)
        for s in (multi or session.scans)
    ]
    items += [
        (f.stamp_ns + round((fv.frame_delay_ms + fv.jitter_ms * rng.random()) * 1e6), 1, f)
        for f in session.thermal
    ]
    items.sort(key=lambda x: (x[0], x[1]))
    with BagWriter(bag, fv.fmt) as w:
        for receive_ns, kind, item in items:
            if kind == 0:
                scan = replace(item, frame_id=fv.laser_frame)
                if isinstance(scan, MultiEchoScan):
                    w.write_multi_echo(fv.scan_topic, scan, receive_ns)
                else:
                    w.write_scan(fv.scan_topic, scan, receive_ns)
                continue
            frame = ThermalFrame(item.stamp_ns, item.temperature_c, fv.camera_frame)
            w.write_thermal(
                fv.thermal_topic,
                frame,
                fv.image_encoding,
                fv.encoding(),
                receive_ns=receive_ns,
                big_endian=fv.big_endian,
            )
            if fv.camera == "bag":
                w.write_camera_info(info_topic, rig.thermal, frame.stamp_ns, fv.camera_frame, receive_ns)
    ext = out_dir / "extrinsics.yaml"
    save_extrinsics(
        ext,
        extrinsics_to_dict(
            rig.T_camera_laser, method="truth", camera_frame=fv.camera_frame, laser_frame=fv.laser_frame
        ),
    )
    args = [
        str(bag),
        "--extrinsics",
        str(ext),
        "--scan-topic",
        fv.scan_topic,
        "--thermal-topic",
        fv.thermal_topic,
    ]
    if fv.camera == "yaml":
        save_camera_yaml(rig.thermal, out_dir / "thermal.yaml", "smoke_bags: true thermal intrinsics")
        args += ["--camera", str(out_dir / "thermal.yaml")]
    if fv.thermal and fv.image_encoding != "32FC1":
        args += ["--thermal-encoding", fv.thermal]
    return bag, args


def _cpu_s() -> float:
    """CPU seconds of this process and its reaped children (the frame worker is a forked child)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def run_fuse(args: list[str], out: Path, workers: str = "auto") -> tuple[list[dict[str, Any]], float, float]:
    """``lasertherm fuse ARGS -o OUT --workers W`` through the CLI's entry point: its JSON lines, the pass's
    real-time factor from its summary (bag span / wall time; NaN if it printed none) and the CPU seconds the
    command took (this process and its frame worker)."""
    from lasertherm.cli.main import main

    buf = io.StringIO()
    c0 = _cpu_s()
    with contextlib.redirect_stdout(buf):
        rc = main(["fuse", *args, "-o", str(out), "--workers", workers, "--force"])
    cpu = _cpu_s() - c0
    if rc != 0:
        raise RuntimeError(f"lasertherm fuse {' '.join(args)} exited {rc}: {buf.getvalue()}")
    m = re.search(r"([0-9.]+)x real time", buf.getvalue())
    lines = [json.loads(line) for line in out.read_text(encoding="utf-8").splitlines() if line.strip()]
    return lines, float(m.group(1)) if m else float("nan"), cpu


#: A fused frame's key: (its scan's stamp, its thermal frame's stamp), ns. A camera faster than the scanner
#: fuses two or three frames with one scan: the scan's stamp alone does not tell them apart.
FrameKey = tuple[int, int]


def in_memory(session: Any) -> list[tuple[FrameKey, dict[str, Any]]]:
    """smoke.py's in-memory fusion of ``session``: per fused frame its key and JSON record."""
    out: list[tuple[FrameKey, dict[str, Any]]] = []
    evaluate(
        session,
        lambda scan, frame, res, row, ft: out.append(((scan.stamp_ns, frame.stamp_ns), res.to_json_dict())),
    )
    return out


def _f32(x: float) -> float:
    return float(np.float32(x))


def _scan_as_stored(s: LaserScan) -> LaserScan:
    return replace(
        s,
        angle_min=_f32(s.angle_min),
        angle_increment=_f32(s.angle_increment),
        ranges=np.asarray(s.ranges, dtype=np.float32).astype(np.float64),
        intensities=np.asarray(s.intensities, dtype=np.float32).astype(np.float64),
        range_min=_f32(s.range_min),
        range_max=_f32(s.range_max),
    )


def as_stored(session: FamilySession, fv: FileVariant) -> FamilySession:
    """The recording as the files hold it: the scans' fields in float32 (a multi-echo scan's echoes too,
    then its solid echo), the temperatures through ``fv``'s counts (``32FC1``: as they are)."""
    enc = fv.encoding()
    if session.multi_echo:
        scans = [
            dataclasses.replace(
                m,
                angle_min=_f32(m.angle_min),
                angle_increment=_f32(m.angle_increment),
                ranges=np.asarray(m.ranges, dtype=np.float32).astype(np.float64),
                intensities=np.asarray(m.intensities, dtype=np.float32).astype(np.float64),
                range_min=_f32(m.range_min),
                range_max=_f32(m.range_max),
            ).solid_echo()
            for m in session.multi_echo
        ]
    else:
        scans = [_scan_as_stored(s) for s in session.scans]
    frames = [
        f if enc is None else ThermalFrame(f.stamp_ns, enc.decode(enc.encode(f.temperature_c)), f.frame_id)
        for f in session.thermal
    ]
    return FamilySession(session.rig, scans, frames, session.truth_rows)


@dataclass
class Cell:
    """One member / file variant / density over its recordings: the tallies of the files and of the
    in-memory fusion, frames equal (whole JSON line / persons' bearing, range and source / whole line as
    stored), the fuse passes' real-time factors and CPU seconds."""

    tally: SmokeTally = dataclasses.field(default_factory=SmokeTally)
    memory: SmokeTally = dataclasses.field(default_factory=SmokeTally)
    frames_memory: int = 0
    equal: int = 0
    equal_persons: int = 0
    equal_stored: int = 0
    rtf: list[float] = dataclasses.field(default_factory=list)
    rtf0: list[float] = dataclasses.field(default_factory=list)
    cpu_rt: list[float] = dataclasses.field(default_factory=list)
    cpu_rt0: list[float] = dataclasses.field(default_factory=list)
    workers_identical: bool = True
    diffs: list[str] = dataclasses.field(default_factory=list)


def _persons(rec: dict[str, Any]) -> list[tuple[float, float | None]]:
    return [(p["bearing_deg"], p["range_m"]) for p in rec["persons"]]


def persons_key(rec: dict[str, Any] | None) -> list[tuple[Any, ...]] | None:
    """A record's persons as compared frame by frame: bearing, range (JSON's precision) and its source."""
    if rec is None:
        return None
    return [(p["bearing_deg"], p["range_m"], p["range_source"]) for p in rec["persons"]]


def json_round(rec: dict[str, Any]) -> dict[str, Any]:
    """A record as JSON holds it (floats as written and read back)."""
    rt: dict[str, Any] = json.loads(json.dumps(rec, separators=(",", ":")))
    return rt


def _nearest(stamps: npt.NDArray[np.int64], t_s: float, what: str) -> int:
    """The stamp (ns) of ``stamps`` nearest to ``t_s`` (seconds as JSON holds them), within 2 µs."""
    t = round(t_s * 1e9)
    k = int(stamps[np.argmin(np.abs(stamps - t))])
    if abs(k - t) > 2000:
        raise ValueError(f"JSON stamp {t_s} is no {what}'s")
    return k


def by_scan_stamp(
    lines: list[dict[str, Any]], scan_stamps: list[int], frame_stamps: list[int]
) -> dict[FrameKey, dict[str, Any]]:
    """fuse's JSON lines by their :data:`FrameKey` (``stamp`` and ``frame_stamp`` are seconds as floats: the
    nearest scan's and frame's, within 2 µs; a line that is no scan's or no frame's raises)."""
    scans = np.array(sorted(scan_stamps), dtype=np.int64)
    frames = np.array(sorted(frame_stamps), dtype=np.int64)
    return {
        (_nearest(scans, line["stamp"], "scan"), _nearest(frames, line["frame_stamp"], "frame")): line
        for line in lines
    }


def compare(
    session: FamilySession,
    mem: dict[FrameKey, dict[str, Any]],
    fv: FileVariant,
    lines: list[dict[str, Any]],
    cell: Cell,
    label: str,
) -> None:
    """Score ``lines`` (fuse's JSONL of the files of ``session``) into ``cell`` and compare them frame by
    frame with ``mem`` (the in-memory fusion of ``session``, JSON-rounded, by frame key) and, where they
    differ, with the in-memory fusion of :func:`as_stored`."""
    truth = {r["stamp_ns"]: r for r in session.truth_rows}
    cell.frames_memory += len(mem)
    for key, rec in mem.items():
        cell.memory.add(score_smoke_frame(_persons(rec), truth[key[0]]))
    got = by_scan_stamp(lines, list(truth), [f.stamp_ns for f in session.thermal])
    for key, line in got.items():
        cell.tally.add(score_smoke_frame(_persons(line), truth[key[0]]))
    differ = [k for k in mem if got.get(k) != mem[k]]
    cell.equal += len(mem) - len(differ)
    cell.equal_persons += sum(persons_key(got.get(k)) == persons_key(mem[k]) for k in mem)
    extra = [k for k in got if k not in mem]
    if extra:
        cell.diffs.append(f"{label}: {len(extra)} frame(s) fused from the files, not in memory")
    missing = [k for k in mem if k not in got]
    if missing:
        cell.diffs.append(f"{label}: {len(missing)} frame(s) fused in memory, not from the files")
    if not differ:
        cell.equal_stored += len(mem)
        return
    stored = {k: json_round(v) for k, v in in_memory(as_stored(session, fv))}
    bad = [k for k in stored if got.get(k) != stored[k]]
    cell.equal_stored += len(stored) - len(bad)
    for k in bad[:3]:
        cell.diffs.append(
            f"{label}: {k} file {json.dumps(got.get(k))[:300]} | stored {json.dumps(stored[k])[:300]}"
        )


def _pct(a: int, b: int) -> str:
    return f"{100.0 * a / b:.1f} %" if b else "–"


def _cols(t: SmokeTally) -> str:
    return (
        f"{t.frames} | {_pct(t.seen, t.persons)} | {_pct(t.right, t.range_frames)} | "
        f"{_pct(t.wrong, t.frames)} | {_pct(t.false, t.frames)}"
    )


def ros1_check(bag: Path) -> str:
    """``rosbag check`` and ``rosbag info`` of a ROS 1 bag, if ROS 1's tools are installed."""
    if shutil.which("rosbag") is None:
        return "rosbag not installed"
    out = []
    for cmd in (["rosbag", "check", str(bag)], ["rosbag", "info", str(bag)]):
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
        text = (p.stdout + p.stderr).strip()
        out.append(f"$ {' '.join(cmd[:2])} (exit {p.returncode}): " + " / ".join(text.splitlines()[:12]))
    return "\n".join(out)


def _args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--densities", default="light,medium,dense")
    ap.add_argument("--scenarios", default="walk,lying,multi,empty")
    ap.add_argument("--members", default=",".join(MEMBERS), help=f"of {', '.join(MEMBERS)}")
    ap.add_argument("--files", default=",".join(FILE_KEYS), help=f"of {', '.join(FILE_KEYS)}")
    ap.add_argument(
        "--duration", type=float, default=None, help="seconds per recording (default: the path's)"
    )
    ap.add_argument("--cache", default=None, help="directory caching the family's clear-air recordings")
    ap.add_argument(
        "--workers-0",
        default="",
        help="file variants (of --files) whose bags are also fused with --workers 0",
    )
    ap.add_argument("--keep", default=None, help="write the files here (default: a temporary directory)")
    return ap.parse_args()


def _one_recording(
    s: FamilySession,
    seed: int,
    *,
    files: list[FileVariant],
    cells: dict[str, Cell],
    d0: Path,
    label: str,
    args: Any,
) -> list[str]:
    """Write ``s`` as each file variant, fuse and compare; the ROS 1 bags' ``rosbag`` checks (first ones)."""
    mem = {k: json_round(v) for k, v in in_memory(s)}
    notes = []
    for fv in files:
        fkey = FILE_KEYS[FILE_VARIANTS.index(fv)]
        d = d0.with_name(f"{d0.name}-{fkey}")
        bag, fargs = write_files(s, fv, d, seed)
        if fv.fmt == "bag" and fkey not in CHECKED:
            CHECKED.add(fkey)
            notes.append(f"{fv.name} ({bag}):\n{ros1_check(bag)}")
        cell = cells[fv.name]
        lines, rtf, cpu = run_fuse(fargs, d / "detections.jsonl", "auto")
        cell.rtf.append(rtf)
        span_s = (s.scans[-1].stamp_ns - s.scans[0].stamp_ns) * 1e-9
        cell.cpu_rt.append(span_s / cpu)
        if fkey in args.workers_0.split(","):
            l0, rtf0, cpu0 = run_fuse(fargs, d / "detections-w0.jsonl", "0")
            cell.rtf0.append(rtf0)
            cell.cpu_rt0.append(span_s / cpu0)
            cell.workers_identical &= l0 == lines
        compare(s, mem, fv, lines, cell, f"{label} [{fv.name}]")
        if not args.keep:
            shutil.rmtree(d, ignore_errors=True)
    return notes


#: the file variants whose first ROS 1 bag went through ``rosbag check`` / ``rosbag info``
CHECKED: set[str] = set()


def _print_cells(member: str, dens: str, cells: dict[str, Cell]) -> None:
    first = next(iter(cells.values()))
    print(f"| {member} | in memory (smoke.py) | {dens} | {_cols(first.memory)} | | | | | |", flush=True)
    for name, c in cells.items():
        med = statistics.median
        rt = f"{med(c.rtf):.1f}x | {med(c.cpu_rt):.1f}x"
        if c.rtf0:
            same = "" if c.workers_identical else ", JSONL DIFFERENT"
            rt = (
                f"{med(c.rtf):.1f}x / {med(c.rtf0):.1f}x | {med(c.cpu_rt):.1f}x / {med(c.cpu_rt0):.1f}x{same}"
            )
        n = c.frames_memory
        print(
            f"| {member} | {name} | {dens} | {_cols(c.tally)} | {c.equal}/{n} | {c.equal_persons}/{n} | "
            f"{c.equal_stored}/{n} | {rt} |",
            flush=True,
        )


def main() -> None:
    args = _args()
    cache = Path(args.cache) if args.cache else None
    fam = {name: (smoke, scanner) for name, smoke, scanner in VARIANTS}
    files = [FILE_VARIANTS[FILE_KEYS.index(k)] for k in args.files.split(",")]
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="smoke-bags-"))
    notes: list[str] = []
    print(
        "| member | files | density | frames | seen | right range | wrong range | false persons "
        "| equal lines | equal persons | equal as stored | real time (wall) | real time (CPU) |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    try:
        for key in args.members.split(","):
            smoke, scanner = fam[MEMBERS[key]]
            for dens in args.densities.split(","):
                cells = {fv.name: Cell() for fv in files}
                for sc in args.scenarios.split(","):
                    for seed in range(args.seeds):
                        s = family_session(dens, smoke, scanner, sc, seed, args.duration, cache)
                        label = f"{key} {dens} {sc} seed {seed}"
                        notes += _one_recording(
                            s,
                            seed,
                            files=files,
                            cells=cells,
                            d0=root / f"{key}-{dens}-{sc}-{seed}",
                            label=label,
                            args=args,
                        )
                _print_cells(MEMBERS[key], dens, cells)
                notes += [d for c in cells.values() for d in c.diffs]
    finally:
        if not args.keep:
            shutil.rmtree(root, ignore_errors=True)
    for n in notes:
        print("\n" + n)


if __name__ == "__main__":
    main()
