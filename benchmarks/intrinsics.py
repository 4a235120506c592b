"""Benchmark of the intrinsic calibration (prints Markdown tables; docs/intrinsics.md has a run).

1. REAL: OpenCV's chessboard sample (shared/data/opencv-chessboard-left) against its published
   left_intrinsics.yml (CALIB_FIX_ASPECT_RATIO), with OpenCV's procedure (corner window 11, all views) and
   with lasertherm's defaults.
2. SIMULATED: lasertherm.sim.simulate_intrinsics thermal (and NoIR) recordings over several seeds, hot and
   cold circles: detection rate of fully visible boards, partial boards accepted, errors against the truth.
3. SIMULATED correspondences: 50 views, one with a row read backwards, with and without outlier rejection.

Usage: .venv/bin/python benchmarks/intrinsics.py [--seeds 3] [--views 30] [--frames-per-view 3]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import yaml

from lasertherm.calibration.intrinsics import IntrinsicsConfig, View, calibrate_from_frames, calibrate_views
from lasertherm.calibration.patterns import DetectorConfig, PatternSpec
from lasertherm.errors import LaserthermError
from lasertherm.io.images import iter_images
from lasertherm.sim import BoardSpec, default_rig, simulate_intrinsics

CHESS = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "opencv-chessboard-left"


def real_chessboard() -> None:
    text = (CHESS / "left_intrinsics.yml").read_text().replace("%YAML:1.0", "").replace("!!opencv-matrix", "")
    pub = yaml.safe_load(text)
    Kp = np.array(pub["camera_matrix"]["data"]).reshape(3, 3)
    frames = [(n, im.gray()) for n, im in iter_images(CHESS)]
    pattern = PatternSpec("chessboard", 6, 9, 0.025)
    runs = [
        ("OpenCV procedure (window 11, all views)", DetectorConfig(corner_window=11), {"max_rejections": 0}),
        ("window 11 + outlier rejection", DetectorConfig(corner_window=11), {}),
        ("lasertherm defaults (adaptive window)", DetectorConfig(), {}),
    ]
    print("### Real: OpenCV chessboard sample vs published left_intrinsics.yml (fixed aspect ratio)\n")
    print("| run | views used | rejected | RMS px | fx | Δfx % | cx | Δcx % | cy | Δcy % |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    print(
        f"| published (OpenCV) | {pub['nframes']} | – | {pub['avg_reprojection_error']:.3f} "
        f"| {Kp[0, 0]:.2f} | – | {Kp[0, 2]:.2f} | – | {Kp[1, 2]:.2f} | – |"
    )
    for name, det, extra in runs:
        r = calibrate_from_frames(frames, pattern, IntrinsicsConfig(fix_aspect_ratio=True, **extra), det)
        K = r.camera.K
        rej = ", ".join(v.name for v in r.rejected) or "–"
        d = [100 * (K[i, j] / Kp[i, j] - 1) for i, j in ((0, 0), (0, 2), (1, 2))]
        print(
            f"| {name} | {len(r.used)} | {rej} | {r.rms:.3f} | {K[0, 0]:.2f} | {d[0]:+.3f} | {K[0, 2]:.2f} "
            f"| {d[1]:+.3f} | {K[1, 2]:.2f} | {d[2]:+.3f} |"
        )
    print()


def simulated(seeds: int, n_views: int, frames_per_view: int) -> None:
    rig = default_rig()
    print(
        f"### Simulated recordings ({n_views} board poses × {frames_per_view} frames, ~20 % partly out of "
        "view)\n"
    )
    print(
        "| camera | circles | seed | full boards detected | partial accepted | views used | rejected "
        "| RMS px | Δfx % | Δfy % | Δcx px | Δcy px | time s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    # (label, camera, hot circles, rig, board, distance range, seeds)
    hard_rig = replace(rig, thermal_spec=replace(rig.thermal_spec, blur_sigma_px=1.5, netd_k=0.15))
    harder_rig = replace(rig, thermal_spec=replace(rig.thermal_spec, blur_sigma_px=2.0, netd_k=0.3))
    cases = [
        ("hot", "thermal", True, rig, BoardSpec(), None, seeds),
        ("cold", "thermal", False, rig, BoardSpec(), None, seeds),
        ("hot, 5 K, blur 1.5 px, NETD 0.15 K, 0.6-1.4 m", "thermal", True, hard_rig,
         BoardSpec(circle_temp_c=32.0), (0.6, 1.4), 1),
        ("hot, 3 K, blur 2 px, NETD 0.3 K, 0.6-1.6 m", "thermal", True, harder_rig,
         BoardSpec(circle_temp_c=30.0), (0.6, 1.6), 1),
        ("dark on bright board", "noir", True, rig, BoardSpec(), None, 1),
    ]  # fmt: skip
    for kind, camera, hot, sim_rig, board, dist, n_seeds in cases:
        for seed in range(n_seeds):
            s = simulate_intrinsics(
                sim_rig, n_views=n_views, seed=seed, camera=camera, frames_per_view=frames_per_view,
                hot_circles=hot, board=board, distance_range=dist,
            )  # fmt: skip
            b = s.truth["board"]
            pattern = PatternSpec("circles", b["rows"], b["cols"], b["spacing"])
            data = (
                [f.temperature_c for f in s.thermal] if camera == "thermal" else [im.pixels for im in s.noir]
            )
            found: dict[int, bool] = {}
            t0 = time.perf_counter()
            try:
                r = calibrate_from_frames(
                    ((str(i), f) for i, f in enumerate(data)), pattern, on_frame=found.__setitem__
                )
            except LaserthermError as err:
                print(f"| {camera} | {kind} | {seed} | {sum(found.values())}/{len(found)} frames | – | – | – "
                      f"| failed: {str(err)[:60]}… | | | | | |")  # fmt: skip
                continue
            dt = time.perf_counter() - t0
            views = s.truth["views"]
            full = [found[frames_per_view * k + f] for k, v in enumerate(views) if v["fully_visible"]
                    for f in range(frames_per_view)]  # fmt: skip
            part = [found[frames_per_view * k + f] for k, v in enumerate(views) if not v["fully_visible"]
                    for f in range(frames_per_view)]  # fmt: skip
            true = rig.thermal if camera == "thermal" else rig.noir
            c = r.camera
            print(
                f"| {camera} | {kind} | {seed} | {sum(full)}/{len(full)} "
                f"({100 * np.mean(full):.0f} %) | {sum(part)}/{len(part)} | {len(r.used)} "
                f"| {len(r.rejected)} "
                f"| {r.rms:.3f} | {100 * (c.fx / true.fx - 1):+.3f} | {100 * (c.fy / true.fy - 1):+.3f} "
                f"| {c.cx - true.cx:+.2f} | {c.cy - true.cy:+.2f} | {dt:.1f} |"
            )
    print()


def outlier_injection() -> None:
    K = np.array([[420.0, 0.0, 190.0], [0.0, 420.0, 145.0], [0.0, 0.0, 1.0]])
    D = np.array([-0.25, 0.1, 0.001, -0.001, 0.0])
    pattern = PatternSpec("circles", 6, 9, 0.0375)
    obj = pattern.object_points()
    print("### One wrongly ordered view in 50 (simulated correspondences, 0.05 px noise)\n")
    print("| corruption of view 17 | Δfx % without rejection | Δfx % with rejection | rejected |")
    print("|---|---|---|---|")
    rng = np.random.default_rng(0)
    views: list[View] = []
    while len(views) < 50:
        rvec = rng.normal(0, 0.4, 3)
        tvec = np.array([rng.uniform(-0.25, 0.05), rng.uniform(-0.2, 0.05), rng.uniform(0.5, 1.2)])
        uv = cv2.projectPoints(obj, rvec, tvec, K, D)[0].reshape(-1, 2)
        if np.all((uv > 5) & (uv < [376, 282])):
            views.append(View(f"v{len(views)}", uv + rng.normal(0, 0.05, uv.shape)))

    def row_reversed(uv: np.ndarray) -> np.ndarray:
        g = uv.reshape(6, 9, 2).copy()
        g[2] = g[2, ::-1]
        return g.reshape(-1, 2)

    def serpentine(uv: np.ndarray) -> np.ndarray:
        g = uv.reshape(6, 9, 2).copy()
        g[1::2] = g[1::2, ::-1]
        return g.reshape(-1, 2)

    corruptions = {
        "one row reversed": row_reversed,
        "every other row reversed": serpentine,
        "shifted by one point": lambda uv: np.roll(uv, 1, axis=0),
        "fully reversed (180° turn, consistent)": lambda uv: uv[::-1].copy(),
    }
    for name, fn in corruptions.items():
        vs = list(views)
        vs[17] = View("bad", fn(views[17].uv))
        naive = calibrate_views(vs, (382, 288), pattern, IntrinsicsConfig(max_views=50, max_rejections=0))
        robust = calibrate_views(vs, (382, 288), pattern, IntrinsicsConfig(max_views=50))
        rej = ", ".join(v.name for v in robust.rejected) or "–"
        print(
            f"| {name} | {100 * (naive.camera.fx / 420 - 1):+.2f} "
            f"| {100 * (robust.camera.fx / 420 - 1):+.3f} | {rej} |"
        )
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--views", type=int, default=30)
    ap.add_argument("--frames-per-view", type=int, default=3)
    args = ap.parse_args()
    real_chessboard()
    outlier_injection()
    simulated(args.seeds, args.views, args.frames_per_view)


if __name__ == "__main__":
    main()
