"""Persons in smoke in scenes our scenarios never make (docs/fusion.md, "Scenes our scenarios do not make").

    nice .venv/bin/python -W ignore benchmarks/smoke_scenes.py [--seeds 3] [--scenes run,cross,...]
        [--members base,1deg] [--densities light,medium,dense] [--generator family|ours|both]
        [--cache DIR] [--dump]

lasertherm.sim.smoke's scenarios (``walk``, ``lying``, ``multi``, ``empty``) are one room's walks at 0.8–1.3
m/s, the persons apart from each other and from everything else. Every member of benchmarks/smoke_family.py
uses them. The scenes here are what a rescue robot also meets, each chosen for an assumption our rules may
make silently:

- ``run``: one person running across the view and towards / away from the rig at 1.8–2.5 m/s (the jump
  gate, 0.25 m + 2.5 m/s · Δt; the tracker's gate; the echoes over frames moved by a range rate);
- ``cross``: two persons crossing each other, at about 2.3 m and 4.1 m, twice (the far one hidden, then
  half hidden, by the near one; tracks that may swap or merge; a far body's range from the near body);
- ``pair``: two persons side by side at the same range, 0.40–0.48 m between their centres (touching in the
  image), walking together from 5 m to 1.8 m and back (one image region, two bodies at one range);
- ``box``: a crate 1.1–1.2 m tall (above the scan plane at 1.0 m) 2 m in front of the rig, one person
  walking behind it at 3.4–3.8 m (the laser hits the crate, the camera sees the body over it: a range from
  the crate is a wrong range);
- ``wall``: one person standing still for the whole session with the back against a partition wall
  (3.2 m wide, 2.2 m tall) 4 m away (a warm patch on a wall; the halo on the wall behind; a track that never
  moves);
- ``near``: one person very near, stepping slowly from 1.2 m to 0.55 m and back (the body fills much of the
  image: the background, the rim, the hot-smoke test of the image's median);
- ``stand``: the issue's own case, one person standing in the open room 1–6 m away, still but for a weight
  shift of a few centimetres (a track that does not move; the rules over frames that look for motion).

Body sizes and temperatures are drawn per seed as lasertherm.sim.smoke's scenarios draw them. The clear-air
recordings are made with :func:`lasertherm.sim.smoke.simulate_smoke` (``paths``, ``obstacles``) with
``occlusion_truth``: a standing person is at its nearest point **the laser sees** (another body or the crate
hides part of it), and one the laser does not see at all but whose head the camera sees is a person in
view without a range (seen counts it; any range for it is wrong). ``--generator family`` (default) puts
benchmarks/smoke_family.py's smoke on them (``smoke_on``; members ``base``: 0.25° 25 Hz, ``1deg``: 1° 10 Hz
with every smoke echo reported); ``ours``: lasertherm.sim.smoke's own smoke and 0.1° 50 Hz scanner. Scored by
:mod:`lasertherm.evaluation.smoke` as benchmarks/smoke.py scores (fused as ``fuse`` fuses). ``--oracle``
prints per row the frames whose paired scan holds ≥ 3 body echoes of the nearest person (:class:`Oracle`).
``--dump`` prints each frame with a wrong range (W), a false person (F), a person not seen (U) or the
nearest person without the right range (R): the truth and the reported persons (track, range, bearing,
image extent).
All data here is simulated.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import pickle
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from smoke import _row, evaluate
from smoke_family import VARIANTS, FamilySmoke, Scanner, smoke_on

from lasertherm.evaluation.smoke import SmokeTally
from lasertherm.sim import default_rig
from lasertherm.sim.scene import PersonSpec
from lasertherm.sim.session_fusion import PersonPath
from lasertherm.sim.smoke import SMOKE_DENSITIES, Obstacle, SmokeSpec, random_person_spec, simulate_smoke

#: the clear-air recordings' cache version (change it when a scene changes)
VERSION = "scenes-3"

#: family members by short name (benchmarks/smoke_family.py's VARIANTS)
MEMBERS: dict[str, tuple[str, FamilySmoke, Scanner]] = {
    "base": VARIANTS[0],
    "1deg": VARIANTS[2],
}

Scene = tuple[list[PersonPath], list[Obstacle], float]


def _spec(rng: np.random.Generator) -> PersonSpec:
    """A body drawn as lasertherm.sim.smoke's scenarios draw one."""
    return random_person_spec(rng)


def _jitter(
    rng: np.random.Generator, wps: tuple[tuple[float, float], ...], dr: float = 0.05, db: float = 3.0
) -> tuple[tuple[float, float], ...]:
    return tuple((r * float(rng.uniform(1 - dr, 1 + dr)), b + float(rng.uniform(-db, db))) for r, b in wps)


def _waypoint_at_centre(x: float, y: float, spec: PersonSpec) -> tuple[float, float]:
    """The PersonPath waypoint (range of the nearest point facing the rig, bearing in degrees) whose torso
    centre is at laser-frame ``(x, y)``."""
    return float(math.hypot(x, y) - spec.torso_b), float(math.degrees(math.atan2(y, x)))


def scene_run(rng: np.random.Generator) -> Scene:
    wps = ((3.0, 24.0), (3.2, -24.0), (5.5, 8.0), (1.6, -4.0), (3.0, 22.0), (2.5, -20.0))
    speed = float(rng.uniform(1.8, 2.5))
    return [PersonPath(_jitter(rng, wps), speed=speed, pause_s=0.1, spec=_spec(rng))], [], 0.0


def scene_cross(rng: np.random.Generator) -> Scene:
    a = PersonPath(
        _jitter(rng, ((2.2, 24.0), (2.4, -24.0), (2.2, 24.0)), db=2.0),
        speed=float(rng.uniform(1.0, 1.4)),
        pause_s=0.3,
        spec=_spec(rng),
    )
    b = PersonPath(
        _jitter(rng, ((4.2, -20.0), (4.0, 20.0), (4.2, -20.0)), db=2.0),
        speed=float(rng.uniform(0.9, 1.3)),
        pause_s=0.3,
        spec=_spec(rng),
    )
    return [a, b], [], 0.0


def scene_pair(rng: np.random.Generator) -> Scene:
    sa, sb = _spec(rng), _spec(rng)
    sep = float(rng.uniform(0.40, 0.48))  # between the torso centres: the bodies touch or nearly
    bc = math.radians(float(rng.uniform(-8.0, 8.0)))
    speed = float(rng.uniform(0.6, 1.0))
    ux, uy = math.cos(bc), math.sin(bc)
    paths = []
    for side, spec in ((1.0, sa), (-1.0, sb)):
        wps = []
        for d in (5.0, 1.8, 4.0):
            x = d * ux - side * sep / 2 * uy
            y = d * uy + side * sep / 2 * ux
            wps.append(_waypoint_at_centre(x, y, spec))
        paths.append(PersonPath(tuple(wps), speed=speed, pause_s=0.4, spec=spec))
    # both centres move on parallel lines of equal length at one speed: side by side all the time
    return paths, [], 0.0


def scene_box(rng: np.random.Generator) -> Scene:
    h = float(rng.uniform(1.1, 1.2))
    y0 = float(rng.uniform(-0.1, 0.1))
    crate = Obstacle((2.0, 2.45), (y0 - 0.35, y0 + 0.35), h)
    wps = _jitter(rng, ((3.6, 24.0), (3.4, -24.0), (3.8, 20.0)), dr=0.04, db=2.0)
    return [PersonPath(wps, speed=float(rng.uniform(0.8, 1.2)), pause_s=0.3, spec=_spec(rng))], [crate], 0.0


def scene_wall(rng: np.random.Generator) -> Scene:
    spec = _spec(rng)
    wall_x = float(rng.uniform(3.8, 4.2))
    partition = Obstacle((wall_x, wall_x + 0.1), (-1.6, 1.6), 2.2)
    b = math.radians(float(rng.uniform(-8.0, 8.0)))
    xc = wall_x - spec.torso_b - 0.01  # the back 1 cm from the wall
    wp = _waypoint_at_centre(xc, xc * math.tan(b), spec)
    duration = 8.0
    return [PersonPath((wp,), speed=1.0, pause_s=duration, spec=spec)], [partition], duration


def scene_near(rng: np.random.Generator) -> Scene:
    b = float(rng.uniform(-6.0, 6.0))
    wps = ((1.2, b), (0.55, b + float(rng.uniform(-3, 3))), (1.0, b + float(rng.uniform(-3, 3))))
    path = PersonPath(wps, speed=float(rng.uniform(0.2, 0.35)), pause_s=1.0, spec=_spec(rng))
    return [path], [], 0.0


def scene_stand(rng: np.random.Generator) -> Scene:
    """The issue's own case: one person standing in the open room 1–6 m away (the seed draws the distance
    and a bearing within ±15°), still but for a weight shift of a few centimetres, for 8 s."""
    spec = _spec(rng)
    d, b = float(rng.uniform(1.0, 6.0)), float(rng.uniform(-15.0, 15.0))
    wps = ((d, b), (d + 0.04, b + 0.4), (d, b))
    return [PersonPath(wps, speed=0.02, pause_s=2.0, spec=spec)], [], 8.0


SCENES: dict[str, Callable[[np.random.Generator], Scene]] = {
    "run": scene_run,
    "cross": scene_cross,
    "pair": scene_pair,
    "box": scene_box,
    "wall": scene_wall,
    "near": scene_near,
    "stand": scene_stand,
}


def scene(name: str, seed: int) -> Scene:
    """The persons' paths, the obstacles and the duration (0: the paths') of scene ``name`` for ``seed``."""
    key = int(hashlib.sha1(name.encode()).hexdigest()[:8], 16)
    return SCENES[name](np.random.default_rng([seed, 11, key]))


def record(rig: Any, smoke: SmokeSpec, name: str, seed: int) -> Any:
    """A recording of scene ``name`` by lasertherm.sim.smoke (``smoke`` its smoke; clear air: 1e9 m)."""
    paths, obstacles, duration = scene(name, seed)
    return simulate_smoke(
        rig,
        smoke,
        paths=paths,
        obstacles=obstacles,
        occlusion_truth=True,
        seed=seed,
        duration_s=duration or None,
        thermal_offset_s=0.013,
    )


def clear_scene(scanner: Scanner, name: str, seed: int, cache: Path | None) -> Any:
    """The clear-air recording of scene ``name`` on ``scanner``'s rig (no smoke at all), cached on disk."""
    key = hashlib.sha1(repr((VERSION, scanner.key(), name, seed)).encode()).hexdigest()[:16]
    path = cache / f"scene-{key}.pkl" if cache is not None else None
    if path is not None and path.exists():
        return pickle.loads(path.read_bytes())
    clear = SmokeSpec(1e9, drift=0.0, dropout=0.0, clumps_per_s=0.0, lwir_ratio=0.0)
    s = record(scanner.rig(), clear, name, seed)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_bytes(pickle.dumps(s))
        tmp.replace(path)
    return s


def _dumper(label: str) -> Callable[..., None]:
    def on_frame(scan: Any, frame: Any, res: Any, row: dict[str, Any], ft: SmokeTally) -> None:
        no_right = ft.range_frames > ft.right
        if not (ft.wrong or ft.false or ft.seen < ft.persons or no_right):
            return
        t = (scan.stamp_ns - SESSION_T0[0]) * 1e-9
        truth = ", ".join(
            f"{r:.2f} m @ {b:+.1f}°"
            for r, b in zip(row["standing_ranges_m"], row["standing_bearings_deg"], strict=True)
        )
        n_st = len(row["standing_ranges_m"])
        other = ", ".join(f"@ {b:+.1f}°" for b in row["bearings_deg"][n_st:])
        rep = ", ".join(
            f"#{p.track_id} {'-' if p.range_m is None else f'{p.range_m:.2f} m'} @ {p.bearing_deg:+.1f}°"
            f" [{np.degrees(p.bearing_extent_rad[0]):+.1f}, {np.degrees(p.bearing_extent_rad[1]):+.1f}]"
            if p.bearing_extent_rad is not None
            else f"#{p.track_id} {p.range_m} @ {p.bearing_deg:+.1f}°"
            for p in res.persons
        )
        flags = "".join(
            c
            for c, on in (("W", ft.wrong), ("F", ft.false), ("U", ft.seen < ft.persons), ("R", no_right))
            if on
        )
        print(f"  {label} t={t:5.2f} {flags:3s} truth [{truth}] {other} | reported [{rep}]", flush=True)

    return on_frame


SESSION_T0 = [0]


class Oracle:
    """Per density, of the frames whose nearest standing person is in view: those whose paired scan holds
    ≥ 3 *body echoes* (benchmarks/smoke_oracle.py's definition, the paired scan only: beams within 0.15 m
    of the true nearest point's bearing, within 0.3 m of its range, the surface's echo and not smoke's,
    family sessions' ``surface_echo``) — a right range physically available from that scan alone — and the
    right ranges among them and among the others (from the frame's other scans and earlier frames)."""

    def __init__(self) -> None:
        self.frames = self.available = self.right_available = self.right_other = 0
        self.masks: dict[int, np.ndarray] = {}

    def session(self, s: Any) -> None:
        self.masks = {sc.stamp_ns: m for sc, m in zip(s.scans, getattr(s, "surface_echo", []), strict=False)}

    def __call__(self, scan: Any, frame: Any, res: Any, row: dict[str, Any], ft: SmokeTally) -> None:
        r, b = row["nearest_range_m"], row["nearest_bearing_deg"]
        mask = self.masks.get(scan.stamp_ns)
        if not (ft.range_frames and mask is not None and math.isfinite(r)):
            return
        a = np.degrees(scan.angle_min + scan.angle_increment * np.arange(scan.ranges.size))
        near = np.abs((a - b + 180.0) % 360.0 - 180.0) <= math.degrees(math.atan2(0.15, r))
        body = near & mask & np.isfinite(scan.ranges) & (np.abs(scan.ranges - r) <= 0.3)
        self.frames += 1
        if np.count_nonzero(body) >= 3:
            self.available += 1
            self.right_available += ft.right
        else:
            self.right_other += ft.right

    def text(self) -> str:
        n = self.frames
        if not n:
            return ""
        pct = 100.0 * self.available / n
        ra = 100.0 * self.right_available / max(self.available, 1)
        return (
            f"    oracle: {self.available}/{n} frames ({pct:.1f} %) with >= 3 body echoes in the paired scan,"
            f" "
            f"right among them {ra:.1f} %; right without them {self.right_other}"
        )


def _runs(name: str, args: argparse.Namespace, cache: Path | None) -> list[tuple[str, Callable[..., Any]]]:
    """(label, make(density, seed) -> session) of scene ``name`` for the generators and members asked."""
    runs: list[tuple[str, Callable[..., Any]]] = []
    if args.generator in ("family", "both"):
        for m in args.members.split(","):
            label, smoke, scanner = MEMBERS[m]

            def fam(dens: str, seed: int, smoke: FamilySmoke = smoke, scanner: Scanner = scanner) -> Any:
                return smoke_on(clear_scene(scanner, name, seed, cache), dens, smoke, seed)

            runs.append((f"family {label}", fam))
    if args.generator in ("ours", "both"):
        rig = default_rig()

        def ours(dens: str, seed: int) -> Any:
            return record(rig, replace(SmokeSpec(SMOKE_DENSITIES[dens])), name, seed)

        runs.append(("sim.smoke default", ours))
    return runs


def _measure(
    make: Callable[..., Any], dens: str, seeds: list[int], label: str, dump: bool
) -> tuple[SmokeTally, Oracle]:
    """The tally and the :class:`Oracle` of ``make``'s sessions at ``dens`` over ``seeds``."""
    total = SmokeTally()
    oracle = Oracle()
    for seed in seeds:
        s = make(dens, seed)
        SESSION_T0[0] = s.scans[0].stamp_ns
        oracle.session(s)
        dumper = _dumper(f"{label} {dens} seed {seed}") if dump else None

        def on_frame(*a: Any, dumper: Any = dumper) -> None:
            oracle(*a)
            if dumper is not None:
                dumper(*a)

        total.add(evaluate(s, on_frame))
    return total, oracle


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--members", default="base", help=f"family members: {', '.join(MEMBERS)}")
    ap.add_argument("--densities", default="light,medium,dense")
    ap.add_argument("--generator", default="family", choices=("family", "ours", "both"))
    ap.add_argument("--seed-list", default=None, help="comma-separated seeds instead of 0..seeds-1")
    ap.add_argument("--cache", default=None, help="directory caching the clear-air scene recordings")
    ap.add_argument("--dump", action="store_true", help="print the frames with a miss")
    ap.add_argument("--oracle", action="store_true", help="print the body echoes available (Oracle)")
    args = ap.parse_args()
    cache = Path(args.cache) if args.cache else None
    seeds = [int(s) for s in args.seed_list.split(",")] if args.seed_list else list(range(args.seeds))
    print("| scene / generator | density | frames | seen | right range | wrong range | false persons | s |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for name in args.scenes.split(","):
        for gname, make in _runs(name, args, cache):
            for dens in args.densities.split(","):
                t0 = time.process_time()
                total, oracle = _measure(make, dens, seeds, name, args.dump)
                print(_row(f"{name} / {gname}", dens, total, time.process_time() - t0), flush=True)
                if args.oracle and oracle.frames:
                    print(oracle.text(), flush=True)


if __name__ == "__main__":
    main()
