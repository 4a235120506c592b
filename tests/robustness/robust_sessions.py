"""Small simulated sessions for the robustness tests (lasertherm.sim), built once per test run, and helpers
to run the command line in-process and check a clean failure."""

from __future__ import annotations

import gzip
import math
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from lasertherm.cli.main import main
from lasertherm.io.bags import BagWriter
from lasertherm.sensors import Image, LaserScan, ThermalFrame


@dataclass
class Sim:
    root: Path
    ext_bag: Path  # extrinsics session: V target at still poses
    ext_bags: dict[str, Path]  # the same in the three bag kinds
    thermal_yaml: Path
    noir_yaml: Path  # a camera of another size (640x480)
    target_yaml: Path
    truth_extrinsics: Path  # the true T_camera_laser as an extrinsics YAML
    fusion_bags: dict[str, Path]  # persons walking, in the three bag kinds
    empty_bag: Path  # radiator only: no person
    intrinsics_bag: Path  # heated circle grid


def build(root: Path) -> Sim:
    from lasertherm.io.sessions import write_session
    from lasertherm.sim import default_rig, simulate_extrinsics, simulate_fusion

    rig = default_rig()
    ext = simulate_extrinsics(rig, n_poses=5, seed=3, still_s=0.8, move_s=0.4, with_noir=False)
    ef = write_session(ext, root / "ext")
    ext_bags = {
        "bag": ef.bag,
        **{fmt: write_session(ext, root / f"ext_{fmt}", fmt).bag for fmt in ("db3", "mcap")},
    }
    fus = simulate_fusion(rig, scenario="persons", seed=3, duration_s=2.0)
    fusion_bags = {fmt: write_session(fus, root / f"fus_{fmt}", fmt).bag for fmt in ("bag", "db3", "mcap")}
    empty = simulate_fusion(rig, scenario="radiator_only", seed=3, duration_s=1.0)
    eb = write_session(empty, root / "empty").bag
    truth = yaml.safe_load(ef.truth_yaml.read_text())
    truth_ext = root / "truth_extrinsics.yaml"
    truth_ext.write_text(yaml.safe_dump({"T_camera_laser": truth["T_camera_laser"]}))
    assert ef.target_yaml is not None
    return Sim(
        root=root,
        ext_bag=ef.bag,
        ext_bags=ext_bags,
        thermal_yaml=ef.thermal_yaml,
        noir_yaml=ef.noir_yaml,
        target_yaml=ef.target_yaml,
        truth_extrinsics=truth_ext,
        fusion_bags=fusion_bags,
        empty_bag=eb,
        intrinsics_bag=_intrinsics(root),
    )


def _intrinsics(root: Path) -> Path:
    from lasertherm.io.sessions import write_session
    from lasertherm.sim import default_rig, simulate_intrinsics

    s = simulate_intrinsics(default_rig(), n_views=10, frames_per_view=1, seed=3)
    return write_session(s, root / "int").bag


def extrinsics_session(root: Path, **kwargs: object) -> Path:
    """A further extrinsics bag (e.g. ``n_poses=2`` or ``degenerate=True``)."""
    from lasertherm.io.sessions import write_session
    from lasertherm.sim import default_rig, simulate_extrinsics

    args: dict[str, object] = {"seed": 5, "still_s": 0.8, "move_s": 0.4, "with_noir": False, **kwargs}
    s = simulate_extrinsics(default_rig(), **args)  # type: ignore[arg-type]
    return write_session(s, root).bag


def carmen_bag(
    path: Path, log: Path, n_scans: int, thermal: np.ndarray | None, encoding: str = "mono16"
) -> Path:
    """A bag of real CARMEN office scans (one every 5th line) with thermal frames at the same stamps."""
    scans: list[LaserScan] = []
    with gzip.open(log, "rt") as fh:
        for line in fh:
            if line.startswith("FLASER") and len(scans) < n_scans:
                f = line.split()
                n = int(f[1])
                r = np.asarray(f[2 : 2 + n], dtype=np.float64)
                r[r >= 49.99] = np.inf
                stamp = 1_700_000_000_000_000_000 + len(scans) * 100_000_000
                scans.append(
                    LaserScan(stamp, -math.pi / 2, math.pi / (n - 1), r, range_min=0.01, range_max=49.9)
                )
    with BagWriter(path, "bag") as w:
        for s in scans:
            w.write_scan("/scan", s)
            if thermal is not None:
                if encoding in ("mono16", "32FC1"):
                    w.write_thermal(
                        "/thermal/image_raw", ThermalFrame(s.stamp_ns, thermal), encoding=encoding
                    )
                else:
                    px = np.zeros((*thermal.shape, 3), np.uint8)
                    w.write_image("/thermal/image_raw", Image(s.stamp_ns, px, encoding, "thermal"))
    return path


def copy_bag(src: Path, dst: Path) -> Path:
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(src, dst)
    return dst


def storage_file(bag: Path) -> Path:
    return bag if bag.is_file() else next(f for f in bag.iterdir() if f.suffix in (".db3", ".mcap"))


def truncate(bag: Path, fraction: float) -> None:
    f = storage_file(bag)
    data = f.read_bytes()
    f.write_bytes(data[: int(len(data) * fraction)])


def run_cli(capsys: pytest.CaptureFixture[str], *argv: object) -> tuple[int, str, str]:
    capsys.readouterr()
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse rejects an option: usage, then "prog: error: ..." (status 2)
        rc = int(exc.code or 0)
    out, err = capsys.readouterr()
    return rc, out, err


def files_in(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def assert_clean_failure(
    rc: int, err: str, command: str, expect: str, out_dir: Path, before: set[str] | None = None
) -> str:
    """Exit 2 with one ``lasertherm <command>: error: ...`` line (the last line on stderr) matching
    ``expect``, no traceback, and no file left in ``out_dir`` that was not there ``before``."""
    assert rc == 2, f"exit status {rc}, stderr: {err}"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err
    errors = [ln for ln in lines if ln.startswith(f"lasertherm {command}: error: ")]
    assert len(errors) == 1, err
    assert lines[-1] == errors[0]
    assert re.search(expect, errors[0], flags=re.IGNORECASE), errors[0]
    left = files_in(out_dir) - (before or set())
    assert not left, f"files left behind: {sorted(left)}"
    return errors[0]


def restamped_bag(src: Path, dst: Path, scan_stamp: Any, frame_stamp: Any) -> Path:
    """Copy of a fusion bag with new header stamps ``scan_stamp(ns)`` / ``frame_stamp(ns)`` (order kept)."""
    import dataclasses

    from lasertherm.io.bags import open_bag

    with open_bag(src) as b:
        scans = list(b.scans("/scan"))
        frames = list(b.thermal("/thermal/image_raw"))
    items = sorted(
        [(s.stamp_ns, 0, s) for s in scans] + [(f.stamp_ns, 1, f) for f in frames], key=lambda t: (t[0], t[1])
    )
    with BagWriter(dst, "bag") as w:
        for _t, kind, x in items:
            if kind == 0:
                w.write_scan("/scan", dataclasses.replace(x, stamp_ns=scan_stamp(x.stamp_ns)))
            else:
                w.write_thermal(
                    "/thermal/image_raw", dataclasses.replace(x, stamp_ns=frame_stamp(x.stamp_ns))
                )
    return dst


def bag_with_bad_frames(src: Path, dst: Path, good: int) -> Path:
    """Copy of a fusion bag whose thermal frames after the first ``good`` ones are ``yuv422`` images."""
    from lasertherm.io.bags import open_bag

    with open_bag(src) as b:
        scans = list(b.scans("/scan"))
        frames = list(b.thermal("/thermal/image_raw"))
    items = sorted(
        [(s.stamp_ns, 0, s) for s in scans] + [(f.stamp_ns, 1, f) for f in frames], key=lambda t: (t[0], t[1])
    )
    k = 0
    with BagWriter(dst, "bag") as w:
        for _t, kind, x in items:
            if kind == 0:
                w.write_scan("/scan", x)
                continue
            k += 1
            if k <= good:
                w.write_thermal("/thermal/image_raw", x)
            else:
                px = np.zeros((x.height, x.width, 2), np.uint8)
                w.write_image("/thermal/image_raw", Image(x.stamp_ns, px, "yuv422", "thermal"))
    return dst


def bag_with_odd_frame(src: Path, dst: Path, index: int) -> Path:
    """Copy of a fusion bag whose thermal frame number ``index`` (1-based) is cropped to 300x200."""
    from lasertherm.io.bags import open_bag

    with open_bag(src) as b:
        scans = list(b.scans("/scan"))
        frames = list(b.thermal("/thermal/image_raw"))
    items = sorted(
        [(s.stamp_ns, 0, s) for s in scans] + [(f.stamp_ns, 1, f) for f in frames], key=lambda t: (t[0], t[1])
    )
    k = 0
    with BagWriter(dst, "bag") as w:
        for _t, kind, x in items:
            if kind == 0:
                w.write_scan("/scan", x)
                continue
            k += 1
            frame = x if k != index else ThermalFrame(x.stamp_ns, x.temperature_c[:200, :300])
            w.write_thermal("/thermal/image_raw", frame)
    return dst


def bag_with_dead_pixels(src: Path, dst: Path, fraction: float) -> Path:
    """Copy of a bag with its thermal frames as ``32FC1`` and a fixed ``fraction`` of pixels NaN (dead
    pixels, as some drivers mark them)."""
    from lasertherm.io.bags import open_bag

    with open_bag(src) as b:
        scans = list(b.scans("/scan"))
        frames = list(b.thermal("/thermal/image_raw"))
    mask = np.random.default_rng(0).random(frames[0].temperature_c.shape) < fraction
    items = sorted(
        [(s.stamp_ns, 0, s) for s in scans] + [(f.stamp_ns, 1, f) for f in frames], key=lambda t: (t[0], t[1])
    )
    with BagWriter(dst, "bag") as w:
        for _t, kind, x in items:
            if kind == 0:
                w.write_scan("/scan", x)
                continue
            t = x.temperature_c.copy()
            t[mask] = np.nan
            w.write_thermal("/thermal/image_raw", ThermalFrame(x.stamp_ns, t), encoding="32FC1")
    return dst


def bag_with_empty_thermal(src: Path, dst: Path) -> Path:
    """Copy of a bag whose thermal frames show an empty 21 °C room (with sensor noise)."""
    from lasertherm.io.bags import open_bag

    with open_bag(src) as b:
        scans = list(b.scans("/scan"))
        frames = list(b.thermal("/thermal/image_raw"))
    rng = np.random.default_rng(0)
    items = sorted(
        [(s.stamp_ns, 0, s) for s in scans] + [(f.stamp_ns, 1, f) for f in frames], key=lambda t: (t[0], t[1])
    )
    with BagWriter(dst, "bag") as w:
        for _t, kind, x in items:
            if kind == 0:
                w.write_scan("/scan", x)
                continue
            room = (21.0 + rng.normal(0.0, 0.05, x.temperature_c.shape)).astype(np.float32)
            w.write_thermal("/thermal/image_raw", ThermalFrame(x.stamp_ns, room))
    return dst


def _walk_numbers(x: Any) -> list[float]:
    if isinstance(x, dict):
        return [v for item in x.values() for v in _walk_numbers(item)]
    if isinstance(x, list):
        return [v for item in x for v in _walk_numbers(item)]
    if isinstance(x, float):
        return [x]
    return []


def assert_no_nan_in(path: Path) -> None:
    """Every number in an output file (YAML, JSON or JSON lines) is finite."""
    import json
    import math

    import yaml

    text = path.read_text(encoding="utf-8")
    if path.suffix == ".jsonl":
        docs = [json.loads(line) for line in text.splitlines() if line.strip()]
    elif path.suffix == ".json":
        docs = [json.loads(text)]
    else:
        docs = [yaml.safe_load(text)]
    bad = [v for d in docs for v in _walk_numbers(d) if not math.isfinite(v)]
    assert not bad, f"{path.name} holds {bad[:5]}"
