"""Fusion fingerprint: every output field of 14 simulated sessions, to check that a speed-up changes nothing.

    .venv/bin/python benchmarks/fusion_fingerprint.py OUT.jsonl [--cache DIR]
    cmp BEFORE.jsonl AFTER.jsonl            # the same bytes: the outputs did not change

Sessions (simulated once, ~1 min, and cached in ``--cache``, default ``lasertherm-fingerprint`` in the
temporary directory; a few seconds each): clear air (lasertherm.sim ``persons``, ``multi``,
``radiator_only``), smoke of lasertherm.sim.smoke (light/medium/dense; ``walk``, ``multi``, ``lying``,
``empty``) and members of benchmarks/smoke_family.py (other smoke model, 0.25-1° scanners, multi-echo, 1 cm
quanta). Each session is fused frame by frame as benchmarks/smoke.py does (the frame's other scans as
context), and four of them also through ``lasertherm.fuse_to_files`` from a ROS 1 bag (the whole read path),
without and with the frame worker (the script stops if the two passes write different lines).

One JSON line per fused frame: the JSONL record as ``fuse`` writes it, and at full precision (``repr``) every
field of every person, of the hottest target and of every image region, the smoke fraction and a checksum of
the beams' temperatures; then the ``fuse`` JSONL lines of the bags. To compare code before and after a
change, run both on the same cache (the sessions are inputs; a change to the simulator changes them).
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

BAGS = ("clear-persons", "clear-multi", "smoke-medium-multi", "smoke-dense-walk")


def _sessions() -> dict[str, Callable[[], Any]]:
    from smoke_family import VARIANTS, family_session

    from lasertherm.sim import default_rig, simulate_fusion
    from lasertherm.sim.smoke import simulate_smoke

    rig = default_rig()
    todo: dict[str, Callable[[], Any]] = {}
    for sc in ("persons", "multi", "radiator_only"):
        todo[f"clear-{sc}"] = lambda sc=sc: simulate_fusion(rig, scenario=sc, seed=0, duration_s=4.0)
    for dens, sc in (
        ("light", "walk"),
        ("medium", "multi"),
        ("dense", "walk"),
        ("medium", "lying"),
        ("dense", "empty"),
        ("light", "multi"),
    ):
        todo[f"smoke-{dens}-{sc}"] = lambda d=dens, s=sc: simulate_smoke(
            rig, d, scenario=s, seed=1, duration_s=3.0
        )
    members = ((0, "medium", "walk"), (2, "dense", "walk"), (4, "medium", "multi"), (5, "light", "walk"))
    for vi, dens, sc in (*members, (6, "dense", "lying")):
        _name, smoke, scanner = VARIANTS[vi]
        todo[f"family{vi}-{dens}-{sc}"] = lambda d=dens, sm=smoke, sn=scanner, s=sc: family_session(
            d, sm, sn, s, 0, 3.0, None
        )
    return todo


def make_sessions(cache: Path) -> None:
    """Simulate the sessions not in ``cache`` yet (pickles) and write the bags of :data:`BAGS`."""
    from lasertherm.io.sessions import write_session

    cache.mkdir(parents=True, exist_ok=True)
    for name, make in _sessions().items():
        path = cache / f"{name}.pkl"
        if not path.exists():
            path.write_bytes(pickle.dumps(make()))
    for name in BAGS:
        folder = cache / f"bag-{name}"
        if not folder.exists():
            write_session(pickle.loads((cache / f"{name}.pkl").read_bytes()), folder, "bag", name="s")


def _r(v: Any) -> Any:
    """A value at full precision: arrays as lists, numbers by repr."""
    if isinstance(v, np.ndarray):
        return repr(v.tolist())
    if isinstance(v, tuple | list):
        return [_r(x) for x in v]
    if isinstance(v, np.generic):
        return repr(v.item())
    return repr(v)


def fingerprint(cache: Path) -> list[str]:
    """The fingerprint's lines (module docstring)."""
    import lasertherm as lt
    from lasertherm.fusion.pairing import pair_nearest
    from lasertherm.fusion.pipeline import FusionPipeline

    lines = []
    for path in sorted(cache.glob("*.pkl")):
        s = pickle.loads(path.read_bytes())
        pipe = FusionPipeline(s.rig.thermal, s.rig.T_camera_laser)
        half = round(pipe.config.surface.context_ms * 1e6)
        stamps = np.array([x.stamp_ns for x in s.scans])
        for scan, frame in pair_nearest(s.scans, s.thermal, 15_000_000):
            lo, hi = np.searchsorted(stamps, [scan.stamp_ns - half, scan.stamp_ns + half + 1])
            res = pipe.process(scan, frame, s.scans[lo:hi])
            rec = {
                "session": path.stem,
                "stamp": scan.stamp_ns,
                "json": res.to_json_dict(),
                "smoke": repr(res.smoke_fraction),
                "persons": [{k: _r(v) for k, v in vars(p).items()} for p in res.persons],
                "hottest": None if res.hottest is None else {k: _r(v) for k, v in vars(res.hottest).items()},
                "regions": []
                if res.thermal_persons is None
                else [{k: _r(v) for k, v in vars(b).items()} for b in res.thermal_persons.blobs],
                "beams": [repr(float(np.nansum(res.beams.temperature_c))), res.beams.index.size],
            }
            lines.append(json.dumps(rec, sort_keys=True))
    with tempfile.TemporaryDirectory() as tmp:
        for name in BAGS:
            s = pickle.loads((cache / f"{name}.pkl").read_bytes())
            texts = []
            for workers in (0, 1):  # without and with the frame worker (lasertherm.api.frame_worker)
                out = Path(tmp) / f"{name}-{workers}.jsonl"
                bag = cache / f"bag-{name}" / "s.bag"
                summary = lt.fuse_to_files(bag, s.rig.thermal, s.rig.T_camera_laser, out, workers=workers)
                texts.append(out.read_text())
                print(f"bag-{name}: workers={workers}, {summary.worker_frames} frames prepared by the worker")
            if texts[0] != texts[1]:
                raise SystemExit(f"bag-{name}: the pass with the frame worker wrote other lines than without")
            lines += [f"bag-{name} {line}" for line in texts[0].splitlines()]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("output", help="the fingerprint (JSON lines)")
    default = Path(tempfile.gettempdir()) / "lasertherm-fingerprint"
    ap.add_argument("--cache", default=str(default), help="the simulated sessions (made if missing)")
    args = ap.parse_args()
    cache = Path(args.cache)
    make_sessions(cache)
    lines = fingerprint(cache)
    Path(args.output).write_text("\n".join(lines) + "\n")
    print(
        f"{args.output}: {len(lines)} lines ({sum(ln.startswith('bag-') for ln in lines)} from fuse on bags)"
    )


if __name__ == "__main__":
    main()
