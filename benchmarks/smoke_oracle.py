"""The range rule's headroom in smoke: is a right range physically available, do we give it, why not.

    nice .venv/bin/python benchmarks/smoke_oracle.py [--seeds 3] [--generator both] [--densities ...]
        [--scenarios walk,lying,multi] [--variants] [--only TEXT] [--cache DIR]

For every fused frame whose nearest standing person is in view (the frames *right range* is counted over,
:mod:`lasertherm.evaluation.smoke`), the **oracle** counts the *body echoes* of the frame's scans (the paired
scan and the others within ``surface.context_ms``): beams within the body's half-width (0.15 m, the narrowest
torso) of the true nearest point's bearing whose echo lies within 0.3 m of its true range. That is what any
range rule could build a range on. Only echoes *from the body* count: both simulators know which reported
echo is the surface's and which a smoke echo's (lasertherm.sim.smoke's multi-echo scans, the family's
``surface_echo`` masks); a smoke echo in the 0.3 m in front of the body is no body echo. A frame has a right
range *available* when it holds at least ``--min-echoes`` (3) body echoes — the fewest a surface of
neighbouring beams can be judged on. The column *near* counts the frames with that many echoes of any kind
within 0.3 m (this script's definition before 2026-12-23: in dense smoke of either model most of them are
smoke echoes just in front of a body the laser does not reach).

The fusion runs as ``benchmarks/smoke.py`` runs it; a subclass of :class:`FusionPipeline` records what the
range rule decided for each window (``_surface_in``) and for each weakly supported surface
(``_consistent_over_frames``). Each frame where a range was available and not given (or given wrong) is put in
one class, the first that applies:

- ``not seen``: no reported person within 3° (the image detector's);
- ``wrong``: a range off by more than 0.3 m;
- ``refused: jump``: a surface found, refused since it jumps from the track's last range;
- ``refused: first frame``: a surface found on a track's first frame, needing confirmation;
- ``refused: unconfirmed``: a surface found on an older track, without an agreeing candidate;
- ``no surface: smoke checks``: the surface rule finds one only with its opacity / stand-out checks off;
- ``no surface: support/span``: only with ``min_support`` and ``min_span`` at 0;
- ``no surface: rms/inliers``: only with the profile checks relaxed;
- ``no surface: too few linked``: not even then (the body's echoes do not link: too few, too far apart);
- ``surface elsewhere``: the window held a surface that was judged not the person's (not on its pixels, too
  narrow at its range, flush with a wall) or the window is another region's (a merged image region);
- ``other``.

``--over-time``: also, per generator/variant and density, the share of those frames with at least one and at
least ``--min-echoes`` body echoes in the frame's own scans and in the scans of the last 0.1 / 0.2 / 0.3 /
0.5 s (up to the frame's newest scan; each scan's echoes judged against that scan's own truth): what a range
built from a track's body echoes over recent frames could at most rest on (a body walking at 1.5 m/s moves
0.45 m in 0.3 s).

``--anatomy``: where the frames without a right range are (the frames *right range* is counted over, by
the body echoes of the nearest standing person, each scan judged by its own truth): with ≥ ``--min-echoes``
in the frame's own scans, 1 to ``--min-echoes`` − 1 there, or none there and the last body echo of the
session ≤ 0.3 s / 0.3–0.5 s / 0.5–1 s / 1–2 s / more (or never) before the frame's newest scan; per class the
frames, the right ranges among them and the median true range. And what a range *held* longer would be:
of the frames whose nearest person is reported without a range while its track has a measured range at
most 1 s old and a range rate (:meth:`.tracking.Track.range_rate`), the last range moved to now by the rate,
counted right (within 0.3 m of the truth) or wrong by the range's age (0–0.3, 0.3–0.5, 0.5–0.7, 0.7–1 s).

Prints, per generator/variant and density: frames, near (share), available (share), right among available,
right overall, right though not available, the miss classes (counts), and *relaxed wrong*: of the ``no
surface`` misses, those where the relaxed rule's surface is more than 0.3 m off the truth (a relaxation that
would have given a wrong range there). All data here is simulated.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import pickle
import sys
from collections import Counter
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from smoke_family import VARIANTS, family_session

from lasertherm.evaluation.smoke import RANGE_TOL_M, SEEN_DEG, angle_diff_deg, score_smoke_frame
from lasertherm.fusion.pairing import pair_nearest
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.fusion.surface import Surface, solid_surfaces
from lasertherm.fusion.tracking import Track
from lasertherm.sensors import LaserScan
from lasertherm.sim import default_rig
from lasertherm.sim.smoke import SMOKE_DENSITIES, SmokeSpec, simulate_smoke


@dataclass
class _Call:
    lo: float
    hi: float
    surf: Surface | None
    verdict: str
    local: bool


class RecordingPipeline(FusionPipeline):
    """The fusion pipeline, recording the range rule's decisions of the current frame."""

    calls: list[_Call]
    refusals: list[tuple[float, str]]

    def begin(self) -> None:
        self.calls, self.refusals = [], []

    def _surface_in(self, *args: Any, **kwargs: Any) -> Any:
        surf, verdict = super()._surface_in(*args, **kwargs)
        lo, hi = args[4], args[5]
        local = bool(args[6] if len(args) > 6 else kwargs.get("local", False))
        self.calls.append(_Call(lo, hi, surf, verdict, local))
        return surf, verdict

    def _consistent_over_frames(self, tr: Track | None, surf: Surface, stamp_ns: int) -> bool:
        ok = super()._consistent_over_frames(tr, surf, stamp_ns)
        if not ok:
            cfg = self.config
            jump = (
                tr is not None
                and np.isfinite(tr.range_m)
                and (stamp_ns - tr.range_ns) * 1e-9 <= cfg.track_max_age_s
                and abs(surf.range_m - tr.range_m)
                > cfg.surface.confirm_m + cfg.track_max_speed_mps * (stamp_ns - tr.range_ns) * 1e-9
            )
            why = "jump" if jump else "first frame" if tr is None or tr.hits <= 1 else "unconfirmed"
            self.refusals.append((surf.bearing_rad, why))
        return ok


def body_echoes(
    scans: list[LaserScan],
    range_m: float,
    bearing_deg: float,
    half_width_m: float = 0.15,
    surface: list[np.ndarray] | None = None,
) -> int:
    """Echoes of ``scans`` within the body's half-width of the bearing and within 0.3 m of its range; with
    ``surface`` (per scan, (N,) True where the reported echo is a surface's, not smoke) only those."""
    n = 0
    half = math.atan2(half_width_m, range_m)
    b = math.radians(bearing_deg)
    for k, sc in enumerate(scans):
        d = np.abs(np.angle(np.exp(1j * (sc.angles - b))))
        near = d <= half
        r = sc.ranges[near]
        ok = sc.valid[near] & (np.abs(r - range_m) <= RANGE_TOL_M)
        if surface is not None:
            ok &= surface[k][near]
        n += int(np.count_nonzero(ok))
    return n


def surface_masks(session: Any) -> list[np.ndarray] | None:
    """Per scan of ``session``, (N,) True where the reported echo is a surface's (not smoke): the family's
    ``surface_echo``; for lasertherm.sim.smoke the beams of its multi-echo scans with a surface echo and no
    smoke echo (a first-return scan reports the smoke echo when there is one). None if unknown."""
    masks = getattr(session, "surface_echo", None)
    if masks:
        return list(masks)
    multi = getattr(session, "multi_echo", None)
    if multi:
        return [np.isnan(m.ranges[:, 0]) & np.isfinite(m.ranges[:, 1]) for m in multi]
    return None


def _diagnose(
    pipe: RecordingPipeline, scan: LaserScan, ctx: list[LaserScan], b_rad: float, true_r: float
) -> tuple[str, bool]:
    """Why no surface was found in the windows containing the true bearing (module docstring), and whether
    the surface the relaxed rule finds is off the true range by more than 0.3 m (a relaxation that would
    have given a wrong range)."""
    wins = [c for c in pipe.calls if c.lo <= b_rad <= c.hi]
    if not wins:
        return "other", False
    if any(c.surf is not None for c in wins):
        return "surface elsewhere", False
    if any(c.verdict in ("surface not on the person", "surface out of view", "not a person") for c in wins):
        return "surface elsewhere", False
    c = min(wins, key=lambda c: c.hi - c.lo)
    sc = pipe._sc
    base = replace(sc, check_all=False, strong_support=2.0, max_behind=1.0, excess_min=-1e9)
    relax = [
        ("smoke checks", replace(base, min_body_width_m=0.0)),
        ("support/span", replace(base, min_support=0.0, min_span=0.0)),
        ("rms/inliers", replace(base, min_support=0.0, min_span=0.0, max_rms_m=1.0)),
    ]
    for name, cfg in relax:
        found = solid_surfaces(scan, c.lo, c.hi, cfg, context=ctx)
        if found:
            return "no surface: " + name, abs(found[0].range_m - true_r) > RANGE_TOL_M
    return "no surface: too few linked", False


@dataclass
class OracleTally:
    frames: int = 0
    available: int = 0
    near: int = 0
    right_avail: int = 0
    right_unavail: int = 0
    wrong: int = 0
    false: int = 0
    relaxed_wrong: int = 0
    classes: Counter[str] = field(default_factory=Counter)
    #: (window s, fewest echoes) -> frames with that many body echoes in the scans of the last window
    #: (window 0: the frame's own scans)
    over_time: Counter[tuple[float, int]] = field(default_factory=Counter)
    #: ``--anatomy``: (class, right) -> frames; class -> true ranges (m); (age bin, "right"/"wrong") -> frames
    anatomy: Counter[tuple[str, bool]] = field(default_factory=Counter)
    anatomy_r: dict[str, list[float]] = field(default_factory=dict)
    extrapolated: Counter[tuple[str, str]] = field(default_factory=Counter)


#: Windows (s) of ``--over-time``: body echoes in the scans of the last this many seconds.
OVER_TIME_S = (0.0, 0.1, 0.2, 0.3, 0.5)


def _per_scan_body_echoes(session: Any, masks: list[np.ndarray] | None) -> np.ndarray:
    """(S,) body echoes of the nearest standing person in each scan of ``session``, by that scan's truth."""
    truth = {r["stamp_ns"]: r for r in session.truth_rows}
    out = np.zeros(len(session.scans), dtype=np.int64)
    for k, scan in enumerate(session.scans):
        row = truth.get(scan.stamp_ns) or {}
        r, b = row.get("nearest_range_m"), row.get("nearest_bearing_deg")
        if r is None or b is None or not (np.isfinite(float(r)) and np.isfinite(float(b))):
            continue
        mask = None if masks is None else [masks[k]]
        out[k] = body_echoes([scan], float(r), float(b), surface=mask)
    return out


def _count_over_time(
    t: OracleTally,
    per_scan: np.ndarray | None,
    stamps: np.ndarray,
    stamp_ns: int,
    own: tuple[int, int],
    min_echoes: int,
) -> None:
    """``--over-time``: add a frame (its scan's ``stamp_ns``, its own scans ``own`` = [lo, hi) of the
    session's) to ``t.over_time``: body echoes (``per_scan``; None: not asked for) in its own scans and in
    those of each window."""
    if per_scan is None:
        return
    lo, hi = own
    for w in OVER_TIME_S:
        w_lo = lo if w == 0 else int(np.searchsorted(stamps, stamp_ns - round(w * 1e9)))
        n_w = int(per_scan[min(w_lo, lo) : hi].sum())
        t.over_time[(w, 1)] += n_w >= 1
        t.over_time[(w, min_echoes)] += n_w >= min_echoes


#: ``--anatomy``: classes of a frame by its body echoes (own scans; else the age of the last one, s).
ANATOMY = (
    "own >= min",
    "own 1..min-1",
    "last <= 0.3 s",
    "last 0.3-0.5 s",
    "last 0.5-1 s",
    "last 1-2 s",
    "older",
)
#: ``--anatomy``: bins of a track's last range's age (s) for the range held by the rate.
HELD_AGES = ((0.0, 0.3), (0.3, 0.5), (0.5, 0.7), (0.7, 1.0))


def _anatomy_class(per_scan: np.ndarray, stamps: np.ndarray, own: tuple[int, int], min_echoes: int) -> str:
    """The ``--anatomy`` class of a frame whose own scans are ``own`` = [lo, hi) of the session's."""
    lo, hi = own
    n_own = int(per_scan[lo:hi].sum())
    if n_own >= min_echoes:
        return ANATOMY[0]
    if n_own >= 1:
        return ANATOMY[1]
    past = np.flatnonzero(per_scan[:lo] > 0)
    if not past.size:
        return ANATOMY[6]
    age = (stamps[hi - 1] - stamps[past[-1]]) * 1e-9
    for name, limit in zip(ANATOMY[2:6], (0.3, 0.5, 1.0, 2.0), strict=True):
        if age <= limit:
            return name
    return ANATOMY[6]


def _count_anatomy(
    t: OracleTally,
    pipe: FusionPipeline,
    persons: list[Any],
    echoes: tuple[np.ndarray | None, np.ndarray],
    *,
    stamp_ns: int,
    own: tuple[int, int],
    min_echoes: int,
    row: dict[str, Any],
) -> None:
    """``--over-time`` (:func:`_count_over_time`) and ``--anatomy``: add a frame (its scan's ``stamp_ns``, its
    own scans ``own`` of the session's, their truth ``row``, the reported ``persons``; ``echoes``: the
    session's body echoes per scan, None if neither is asked for, and the scans' stamps) to ``t``."""
    per_scan, stamps = echoes
    _count_over_time(t, per_scan, stamps, stamp_ns, own, min_echoes)
    if not _OPTS["anatomy"] or per_scan is None:
        return
    near_r, near_b = float(row["nearest_range_m"]), float(row["nearest_bearing_deg"])
    right = bool(score_smoke_frame([(p.bearing_deg, p.range_m) for p in persons], row).right)
    cls = _anatomy_class(per_scan, stamps, own, min_echoes)
    t.anatomy[(cls, right)] += 1
    t.anatomy_r.setdefault(cls, []).append(near_r)
    near = [p for p in persons if angle_diff_deg(p.bearing_deg, near_b) <= SEEN_DEG]
    if near and not right:
        p = min(near, key=lambda p: angle_diff_deg(p.bearing_deg, near_b))
        if p.range_m is None:
            _count_extrapolated(t, pipe.tracker.track_of(p), int(stamps[own[1] - 1]), near_r)


def _count_extrapolated(t: OracleTally, tr: Track | None, stamp_ns: int, true_r: float) -> None:
    """``--anatomy``: the track's last measured range moved to ``stamp_ns`` by its rate, right or wrong."""
    if tr is None or not np.isfinite(tr.range_m):
        return
    age = (stamp_ns - tr.range_ns) * 1e-9
    rate = tr.range_rate(stamp_ns, 2.5)
    if rate is None:
        return
    for lo, hi in HELD_AGES:
        if lo < age <= hi + 1e-9:
            ok = abs(tr.range_m + rate * age - true_r) <= RANGE_TOL_M
            t.extrapolated[(f"{lo:.1f}-{hi:.1f} s", "right" if ok else "wrong")] += 1
            return


def evaluate(session: Any, min_echoes: int) -> OracleTally:
    rig = session.rig
    pipe = RecordingPipeline(rig.thermal, rig.T_camera_laser)
    truth = {r["stamp_ns"]: r for r in session.truth_rows}
    half = round(pipe.config.surface.context_ms * 1e6)
    stamps = np.array([s.stamp_ns for s in session.scans])
    masks = surface_masks(session)
    per_scan = _per_scan_body_echoes(session, masks) if _OPTS["over_time"] or _OPTS["anatomy"] else None
    t = OracleTally()
    for scan, frame in pair_nearest(session.scans, session.thermal, 15_000_000):
        lo, hi = np.searchsorted(stamps, [scan.stamp_ns - half, scan.stamp_ns + half + 1])
        ctx = session.scans[lo:hi]
        pipe.begin()
        res = pipe.process(scan, frame, ctx)
        row = truth[scan.stamp_ns]
        rep = [(p.bearing_deg, p.range_m) for p in res.persons]
        sc = score_smoke_frame(rep, row)
        t.wrong, t.false = t.wrong + sc.wrong, t.false + sc.false
        if not sc.range_frames:
            continue
        t.frames += 1
        near_r, near_b = float(row["nearest_range_m"]), float(row["nearest_bearing_deg"])
        n_near = body_echoes(list(ctx), near_r, near_b)
        n_echo = n_near if masks is None else body_echoes(list(ctx), near_r, near_b, surface=masks[lo:hi])
        avail = n_echo >= min_echoes
        t.available += avail
        _count_anatomy(
            t,
            pipe,
            res.persons,
            (per_scan, stamps),
            stamp_ns=scan.stamp_ns,
            own=(int(lo), int(hi)),
            min_echoes=min_echoes,
            row=row,
        )
        t.near += n_near >= min_echoes
        if sc.right:
            t.right_avail += avail
            t.right_unavail += not avail
            continue
        if not avail:
            continue
        close = [(angle_diff_deg(rb, near_b), i) for i, (rb, _) in enumerate(rep)]
        close = [c for c in close if c[0] <= SEEN_DEG]
        b_rad = math.radians(near_b)
        if not close:
            why = "not seen"
        elif rep[min(close)[1]][1] is not None:
            why = "wrong"
        else:
            ref = [w for b, w in pipe.refusals if abs(b - b_rad) <= math.radians(SEEN_DEG + 2)]
            if ref:
                why = "refused: " + ref[0]
            else:
                why, off = _diagnose(pipe, scan, list(ctx), b_rad, near_r)
                t.relaxed_wrong += off
        t.classes[why] += 1
        if _OPTS["dump"]:
            calls = [
                (
                    round(math.degrees(c.lo), 1),
                    round(math.degrees(c.hi), 1),
                    c.verdict,
                    c.local,
                    None if c.surf is None else (round(c.surf.range_m, 2), round(c.surf.support, 3)),
                )
                for c in pipe.calls
            ]
            print(
                f"MISS {why} t={scan.stamp_ns * 1e-9:.2f} r={near_r:.2f} b={near_b:.1f} echoes={n_echo} "
                f"near={n_near} "
                f"rep={[(round(b, 1), None if r is None else round(r, 2)) for b, r in rep]} calls={calls}",
                file=sys.stderr,
            )
    return t


def _cached(cache: Path | None, key: Any, make: Any) -> Any:
    if cache is None:
        return make()
    path = cache / f"ours-{hashlib.sha1(repr(key).encode()).hexdigest()[:16]}.pkl"
    if path.exists():
        return pickle.loads(path.read_bytes())
    s = make()
    cache.mkdir(parents=True, exist_ok=True)
    path.write_bytes(pickle.dumps(s))
    return s


_OPTS = {"dump": False, "over_time": False, "anatomy": False}

CLASSES = (
    "not seen",
    "wrong",
    "refused: jump",
    "refused: first frame",
    "refused: unconfirmed",
    "no surface: smoke checks",
    "no surface: support/span",
    "no surface: rms/inliers",
    "no surface: too few linked",
    "surface elsewhere",
    "other",
)
SHORT = (
    "unseen",
    "wrong",
    "jump",
    "first",
    "unconf",
    "smokechk",
    "supp",
    "rms",
    "fewlink",
    "elsewh",
    "other",
)


def _row(name: str, dens: str, t: OracleTally) -> str:
    def pct(a: int, b: int) -> str:
        return f"{100.0 * a / b:.1f} %" if b else "–"

    cls = " | ".join(str(t.classes.get(c, 0)) for c in CLASSES)
    avail, right = pct(t.available, t.frames), pct(t.right_avail, t.available)
    return (
        f"| {name} | {dens} | {t.frames} | {pct(t.near, t.frames)} | {avail} | {right} | "
        f"{pct(t.right_avail + t.right_unavail, t.frames)} | {t.right_unavail} | {cls} | {t.relaxed_wrong} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--densities", default="light,medium,dense")
    ap.add_argument("--scenarios", default="walk,lying,multi")
    ap.add_argument("--generator", default="both", choices=("ours", "family", "both"))
    ap.add_argument("--variants", action="store_true")
    ap.add_argument("--only", default=None)
    ap.add_argument("--min-echoes", type=int, default=3)
    ap.add_argument("--cache", default=None, help="directory caching the recordings")
    ap.add_argument("--dump", action="store_true", help="print every miss to stderr")
    ap.add_argument(
        "--over-time", action="store_true", help="also body echoes over the last 0.1-0.5 s (module docstring)"
    )
    ap.add_argument(
        "--anatomy", action="store_true", help="also where the frames without a right range are (docstring)"
    )
    args = ap.parse_args()
    _OPTS["anatomy"] = args.anatomy
    _OPTS["dump"] = args.dump
    _OPTS["over_time"] = args.over_time
    cache = Path(args.cache) if args.cache else None
    print(
        "| generator / variant | density | frames | near | available | right of available | right | right, "
        "not available | " + " | ".join(SHORT) + " | relaxed wrong |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|" + "---:|" * (len(SHORT) + 1))
    if args.generator in ("ours", "both") and (args.only is None or args.only in "default"):
        _run_ours(args, cache)
    if args.generator in ("family", "both"):
        _run_family(args, cache)


def _run_ours(args: argparse.Namespace, cache: Path | None) -> None:
    rig = default_rig()
    for dens in args.densities.split(","):
        spec = SmokeSpec(SMOKE_DENSITIES.get(dens, 0.0) or float(dens))
        t = OracleTally()
        for sc in args.scenarios.split(","):
            for seed in range(args.seeds):
                s = _cached(
                    cache,
                    (asdict(spec), sc, seed),
                    lambda spec=spec, sc=sc, seed=seed: simulate_smoke(rig, spec, scenario=sc, seed=seed),
                )
                if _OPTS["dump"]:
                    print(f"SESSION ours {dens} {sc} {seed}", file=sys.stderr)
                _add(t, evaluate(s, args.min_echoes))
        print(_row("sim.smoke default", dens, t), flush=True)
        if _OPTS["over_time"]:
            print(_over_time_row("sim.smoke default", dens, t, args.min_echoes), flush=True)
        if _OPTS["anatomy"]:
            print(_anatomy_rows("sim.smoke default", dens, t), flush=True)


def _run_family(args: argparse.Namespace, cache: Path | None) -> None:
    fam = VARIANTS if args.variants or args.only else VARIANTS[:1]
    fam = [v for v in fam if args.only is None or args.only in v[0]]
    for vname, smoke, scanner in fam:
        for dens in args.densities.split(","):
            t = OracleTally()
            for sc in args.scenarios.split(","):
                for seed in range(args.seeds):
                    fs = family_session(dens, smoke, scanner, sc, seed, None, cache)
                    if _OPTS["dump"]:
                        print(f"SESSION {vname} {dens} {sc} {seed}", file=sys.stderr)
                    _add(t, evaluate(fs, args.min_echoes))
            print(_row(f"family {vname}", dens, t), flush=True)
            if _OPTS["over_time"]:
                print(_over_time_row(f"family {vname}", dens, t, args.min_echoes), flush=True)
            if _OPTS["anatomy"]:
                print(_anatomy_rows(f"family {vname}", dens, t), flush=True)


def _add(t: OracleTally, o: OracleTally) -> None:
    t.frames += o.frames
    t.available += o.available
    t.near += o.near
    t.right_avail += o.right_avail
    t.right_unavail += o.right_unavail
    t.wrong += o.wrong
    t.relaxed_wrong += o.relaxed_wrong
    t.false += o.false
    t.classes.update(o.classes)
    t.over_time.update(o.over_time)
    t.anatomy.update(o.anatomy)
    for k, v in o.anatomy_r.items():
        t.anatomy_r.setdefault(k, []).extend(v)
    t.extrapolated.update(o.extrapolated)


def _anatomy_rows(name: str, dens: str, t: OracleTally) -> str:
    """``--anatomy``: per class frames (share), right among them, median true range; the held-by-rate test."""
    out = [f"  anatomy, {name} {dens} ({t.frames} frames): class | frames | right | median true range"]
    for cls in ANATOMY:
        n = t.anatomy[(cls, True)] + t.anatomy[(cls, False)]
        if not n:
            continue
        med = float(np.median(t.anatomy_r[cls]))
        share = 100.0 * n / t.frames
        out.append(f"    {cls} | {n} ({share:.1f} %) | {t.anatomy[(cls, True)]} | {med:.2f} m")
    out.append("  held by the track's rate (frames without a range): age | right | wrong")
    for lo, hi in HELD_AGES:
        k = f"{lo:.1f}-{hi:.1f} s"
        out.append(f"    {k} | {t.extrapolated[(k, 'right')]} | {t.extrapolated[(k, 'wrong')]}")
    return "\n".join(out)


def _over_time_row(name: str, dens: str, t: OracleTally, min_echoes: int) -> str:
    """``--over-time``: the shares of frames with ≥ 1 and ≥ ``min_echoes`` body echoes per window."""
    cells = []
    for w in OVER_TIME_S:
        label = "own scans" if w == 0 else f"last {w:.1f} s"
        a, b = (100.0 * t.over_time[(w, n)] / t.frames if t.frames else 0.0 for n in (1, min_echoes))
        cells.append(f"{label} {a:.1f} / {b:.1f} %")
    return f"  over time, {name} {dens} (>= 1 / >= {min_echoes} body echoes): " + "; ".join(cells)


if __name__ == "__main__":
    main()
