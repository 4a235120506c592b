"""Fusion accuracy on the simulator's recordings: nearest-person range vs truth, detection, false positives.

Simulated data (lasertherm.sim.simulate_fusion, default rig: 8 mm range noise, mixed pixels, blurred
thermal image with NETD noise, 55 °C radiator at the far wall in view):

- ``persons``: one person walking from 0.6 m to 10 m at bearings -15…+20° (waypoints jittered by the seed);
- ``multi``: three persons at once;
- ``radiator_only``: the empty room with the radiator.

Each thermal frame (10 Hz; ``--camera-rate HZ``) is paired with the nearest scan (≤ 15 ms; up to 0.55
of the period of a scanner slower than 33 Hz, as ``fuse`` pairs) and fused. For frames where the truth
has a person in view, the reported nearest person's range is compared with the noiseless truth
(Bland–Altman: bias, sd, 95 % limits of agreement ``bias ± 1.96 sd``) per distance band; also for the raw
cluster minimum (what a naive detector reports) and for the paper's hottest-target rule.

"all in view found": frames where at least as many persons were reported as the truth has in view;
"extra": frames with more persons reported than in view (false positives, e.g. halo or radiator rim).

``--camera W,H,HFOV_DEG[,BLUR_PX,NETD_K]`` replaces the rig's thermal camera (default: 382,288,62,1,0.08,
the Optris PI 400-like one; benchmarks/smoke_family.py's ``Camera``), e.g. ``160,120,90`` (PI 160-like) or
``382,288,30`` (a narrow lens).

``--beams N --laser-rate HZ`` replaces the rig's scanner (default: 3600 beams per turn, 0.1°, at 50 Hz; the
beam footprint stays one increment), e.g. ``--beams 8400 --laser-rate 30`` (the R2000's 0.043° mode).

Run: ``.venv/bin/python benchmarks/fusion_accuracy.py [--seeds 3] [--camera 160,120,90] [--beams 8400
--laser-rate 30]``.
"""

from __future__ import annotations

import argparse
import itertools
import time
from dataclasses import replace

import numpy as np
from smoke_family import Camera

from lasertherm.fusion.pairing import pair_nearest
from lasertherm.fusion.pipeline import FusionPipeline
from lasertherm.sim import default_rig
from lasertherm.sim.rig import SimRig
from lasertherm.sim.sessions import simulate_fusion

BANDS = (0.5, 0.6, 1.0, 2.0, 4.0, 7.0, 10.5)
ACCEPTANCE = (0.6, 10.5)  # issue 10: |bias| <= 1 cm, LoA within +-3 cm from 0.6 to 10 m


def scanner_rig(beams: int | None = None, rate_hz: float | None = None) -> SimRig:
    """The default rig, its laser with ``beams`` per turn (footprint one increment) at ``rate_hz``."""
    rig = default_rig()
    laser = rig.laser
    if beams is not None:
        laser = replace(laser, n_beams=beams, footprint=2 * np.pi / beams)
    if rate_hz is not None:
        laser = replace(laser, rate_hz=rate_hz)
    return replace(rig, laser=laser)


def run_session(
    scenario: str, seed: int, camera: Camera | None = None, base: SimRig | None = None
) -> list[dict[str, float]]:
    """``base``: the rig before the camera is applied (default: :func:`default_rig`)."""
    rig = (camera or Camera()).apply(base if base is not None else default_rig())
    session = simulate_fusion(rig, scenario=scenario, seed=seed)
    pipe = FusionPipeline(rig.thermal, rig.T_camera_laser)
    truth = {r["stamp_ns"]: r for r in session.truth_rows}
    rows = []
    # fuse's tolerance: 15 ms, up to 0.55 of the period of a scanner slower than 33 Hz (FusionConfig)
    tol_ns = round(max(15e6, 0.55e9 / rig.laser.rate_hz))
    for scan, frame in pair_nearest(session.scans, session.thermal, tol_ns):
        res = pipe.process(scan, frame)
        t = truth[scan.stamp_ns]
        # the reported person nearest in bearing to the truth's nearest person in view (the first reported
        # one without a truth bearing): on a narrow lens a nearer person partly in view at the image's edge
        # is reported too, but it is not the truth's
        near = res.persons[0] if res.persons else None
        tb = float(t["nearest_bearing_deg"])
        if res.persons and np.isfinite(tb):
            near = min(res.persons, key=lambda p: abs((p.bearing_deg - tb + 180.0) % 360.0 - 180.0))
        rows.append(
            {
                "truth": float(t["nearest_range_m"]),
                "n_truth": int(t["n_persons"]),
                "n_found": len(res.persons),
                # a person reported without a range (a far one on a coarse scanner): no range to compare
                "range": near.range_m if near and near.range_m is not None else np.nan,
                "raw_min": near.raw_min_range_m if near and near.raw_min_range_m is not None else np.nan,
                "hottest": res.hottest.range_m if res.hottest and res.hottest.range_m is not None else np.nan,
                "blind": bool(near.in_blind_zone) if near else False,
            }
        )
    return rows


def ba(d: np.ndarray) -> str:
    if d.size < 2:
        return "| – | – | – |"
    bias, sd = float(np.mean(d)), float(np.std(d, ddof=1))
    lo, hi = 100 * (bias - 1.96 * sd), 100 * (bias + 1.96 * sd)
    return f"| {100 * bias:+.2f} | {100 * sd:.2f} | {lo:+.2f} … {hi:+.2f} |"


def _camera(spec: str | None, rate_hz: float | None) -> Camera:
    """The thermal camera of ``--camera W,H,HFOV_DEG[,BLUR_PX,NETD_K]`` and ``--camera-rate`` (printed if
    not the default one)."""
    camera = Camera()
    if spec:
        v = [float(x) for x in spec.split(",")]
        camera = Camera(int(v[0]), int(v[1]), *v[2:])
    if rate_hz:
        camera = replace(camera, rate_hz=rate_hz)
    if camera != Camera():
        print(f"thermal camera: {camera}")
    return camera


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--camera", default=None, help="thermal camera W,H,HFOV_DEG[,BLUR_PX,NETD_K]")
    ap.add_argument("--beams", type=int, default=None, help="laser beams per turn (default rig: 3600)")
    ap.add_argument("--laser-rate", type=float, default=None, help="scans per second (default rig: 50)")
    ap.add_argument("--camera-rate", type=float, default=None, help="thermal frames per second (default 10)")
    args = ap.parse_args()
    base = scanner_rig(args.beams, args.laser_rate)
    camera = _camera(args.camera, args.camera_rate)
    t0 = time.perf_counter()
    rows: dict[str, list[dict[str, float]]] = {"persons": [], "multi": [], "radiator_only": []}
    for scenario in rows:
        for seed in range(args.seeds if scenario != "radiator_only" else 1):
            rows[scenario] += run_session(scenario, seed, camera, base)
    print(f"simulated and fused in {time.perf_counter() - t0:.0f} s ({args.seeds} seed(s) per scenario)")
    res_deg = 360.0 / base.laser.n_beams
    print(f"laser: {base.laser.n_beams} beams per turn ({res_deg:.4g}°) at {base.laser.rate_hz:g} Hz\n")

    single = [r for r in rows["persons"] if r["n_truth"] >= 1 and r["n_found"] >= 1]
    print("nearest-person range − truth, scenario 'persons' (cm): robust fit | raw cluster minimum")
    print("| band (m) | frames | bias | sd | 95 % LoA | raw bias | raw sd | raw 95 % LoA |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for lo, hi in [*itertools.pairwise(BANDS), ACCEPTANCE, (BANDS[0], BANDS[-1])]:
        sel = [r for r in single if lo <= r["truth"] < hi and np.isfinite(r["range"])]
        n_none = sum(1 for r in single if lo <= r["truth"] < hi and not np.isfinite(r["range"]))
        d = np.array([r["range"] - r["truth"] for r in sel])
        draw = np.array([r["raw_min"] - r["truth"] for r in sel])
        label = (
            f"{lo:g}–{hi:g}" if (lo, hi) not in (ACCEPTANCE, (BANDS[0], BANDS[-1])) else f"all {lo:g}–{hi:g}"
        )
        if n_none:
            label += f" ({n_none} frames without a range left out)"
        print(f"| {label} | {len(sel)} " + ba(d) + ba(draw)[1:])

    print("\ndetection and false positives (fused frames)")
    print("| scenario | frames | with a person in view | reported there | rate | all in view found | extra |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for scenario, rs in rows.items():
        inview = [r for r in rs if r["n_truth"] >= 1]
        found = sum(1 for r in inview if r["n_found"] >= 1)
        extra = sum(1 for r in rs if r["n_found"] > r["n_truth"])
        every = sum(1 for r in inview if r["n_found"] >= r["n_truth"])
        rate = f"{100 * found / len(inview):.2f} %" if inview else "–"
        print(f"| {scenario} | {len(rs)} | {len(inview)} | {found} | {rate} | {every} | {extra} |")

    multi = [r for r in rows["multi"] if r["n_truth"] >= 1 and r["n_found"] >= 1 and np.isfinite(r["range"])]
    d = np.array([r["range"] - r["truth"] for r in multi])
    print("\nscenario 'multi' nearest-person range − truth (cm): | frames | bias | sd | 95 % LoA |")
    print(f"| {len(multi)} " + ba(d))
    hot = [r for r in rows["persons"] if r["n_truth"] >= 1]
    dh = np.array([r["hottest"] - r["truth"] for r in hot])
    dh = dh[np.isfinite(dh)]
    ok = float(np.mean(np.abs(dh) < 0.05)) if dh.size else float("nan")
    print(
        f"\npaper's hottest rule on 'persons': within 5 cm of the person in {100 * ok:.1f} % of frames "
        f"(otherwise it reports the radiator or a rim)"
    )


if __name__ == "__main__":
    main()
