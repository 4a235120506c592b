"""Benchmark of the target method of ``calibrate-extrinsics`` on simulated recordings (lasertherm.sim).

Each run simulates an extrinsics recording (still poses, motion between them, σ range noise, NETD, blur,
mixed pixels), calibrates it with
:func:`lasertherm.calibration.extrinsics.calibrate_extrinsics_from_target` and compares with the simulator's
truth. Printed tables (markdown):

1. error vs number of poses (σ = 8 mm);
2. error vs range noise (12 poses);
3. Cramér–Rao bound (information of the joint problem at the truth) vs the RMS error over seeds, and σ
   honesty: the fraction of per-parameter errors within 2σ of the reported σ.
4. ``--family``: per target geometry of the family (diamond with and without slit, right triangles turned
   against each other joined and with a gap per plate, asymmetric plates, inside angles 130–160°, vertex
   orders shuffled): error, Cramér–Rao bound, reported σ and σ coverage over seeds (target method; NoIR
   method too with ``--noir``).

Usage: ``.venv/bin/python benchmarks/extrinsics.py [--seeds 8] [--quick] [--family [--noir]]``
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from lasertherm.calibration.extrinsics import calibrate_extrinsics_from_target, cramer_rao_bound
from lasertherm.calibration.target import Target, default_target, turned_right_triangles
from lasertherm.errors import CalibrationError
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sim import default_rig, simulate_extrinsics


@dataclass
class Run:
    n_poses: int
    sigma_mm: float
    seed: int
    rot_deg: float
    trans_mm: float
    seconds: float
    err6: np.ndarray  # δω (deg) and δt (mm) components, camera axes
    sig6: np.ndarray
    crb6: np.ndarray
    used: int
    failed: str = ""


def one(
    n_poses: int,
    sigma_mm: float,
    seed: int,
    crb: bool = True,
    target: Target | None = None,
    calib_target: Target | None = None,
    **kw: object,
) -> Run:
    rig = default_rig()
    ses = simulate_extrinsics(
        rig, target, n_poses=n_poses, seed=seed, range_sigma=sigma_mm / 1000.0, with_noir=False, **kw
    )  # type: ignore[arg-type]
    t0 = time.perf_counter()
    tgt = calib_target or ses.target
    assert tgt is not None
    try:
        res = calibrate_extrinsics_from_target(ses.scans, ses.thermal, rig.thermal, tgt)
    except CalibrationError as err:
        nan6 = np.full(6, np.nan)
        return Run(
            n_poses, sigma_mm, seed, np.nan, np.nan, time.perf_counter() - t0, nan6, nan6, nan6, 0, str(err)
        )
    dt = time.perf_counter() - t0
    T = rig.T_camera_laser
    E = res.T_camera_laser
    dw = Rotation.from_matrix(E.R @ T.R.T).as_rotvec()
    err6 = np.concatenate([np.rad2deg(dw), (E.t - T.t) * 1000.0])
    crb6 = np.full(6, np.nan)
    if crb:
        truth_poses = ses.truth["poses"]
        T_ct = []
        for pd in res.pose_data:
            k = int(np.argmin([abs((p["start_ns"] + p["end_ns"]) / 2 - pd.stamp_ns) for p in truth_poses]))
            T_ct.append(RigidTransform.from_matrix(truth_poses[k]["T_camera_target"]))
        C = cramer_rao_bound(res, rig.thermal, tgt, T, T_ct)
        s = np.sqrt(np.diag(C))
        crb6 = np.concatenate([np.rad2deg(s[:3]), s[3:] * 1000.0])
    return Run(
        n_poses,
        sigma_mm,
        seed,
        float(np.rad2deg(E.rotation_angle_to(T))),
        float(E.translation_distance_to(T) * 1000.0),
        dt,
        err6,
        res.sigma.copy(),
        crb6,
        len(res.poses_used),
    )


def table_rows(runs: list[Run], key: str) -> list[str]:
    groups: dict[float, list[Run]] = {}
    for r in runs:
        groups.setdefault(getattr(r, key), []).append(r)
    rows = []
    for k in sorted(groups):
        g = [r for r in groups[k] if not r.failed]
        fails = len(groups[k]) - len(g)
        if not g:
            rows.append(f"| {k:g} | {len(groups[k])} | – | – | – | – | – | {fails} |")
            continue
        rot = np.array([r.rot_deg for r in g])
        tr = np.array([r.trans_mm for r in g])
        sec = np.array([r.seconds for r in g])
        rows.append(
            f"| {k:g} | {len(groups[k])} | {np.sqrt(np.mean(rot**2)):.3f} | {rot.max():.3f} | "
            f"{np.sqrt(np.mean(tr**2)):.2f} | {tr.max():.2f} | {sec.max():.1f} | {fails} |"
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=6, help="seeds per setting")
    ap.add_argument("--crb-seeds", type=int, default=10, help="seeds for the CRB / sigma table")
    ap.add_argument("--quick", action="store_true", help="2 seeds per setting, 4 for the CRB table")
    ap.add_argument("--robustness-only", action="store_true", help="only the slit / degenerate table")
    ap.add_argument("--family", action="store_true", help="only the per-geometry table (target family)")
    ap.add_argument("--noir", action="store_true", help="with --family: the NoIR method too")
    ap.add_argument("--poses", type=int, default=10, help="with --family: poses per recording")
    args = ap.parse_args()
    if args.family:
        family(args.seeds, args.poses, args.noir)
        return
    if args.robustness_only:
        robustness(max(2, args.seeds // 2))
        return
    seeds = 2 if args.quick else args.seeds
    crb_seeds = 4 if args.quick else args.crb_seeds
    head = (
        "| {} | runs | rot RMS (°) | rot max (°) | trans RMS (mm) | trans max (mm) | time max (s) | failed |"
    )
    sep = "|---|---|---|---|---|---|---|---|"

    main_runs = [one(12, 8.0, s) for s in range(max(seeds, crb_seeds))]
    print("## Error vs number of poses (σ = 8 mm, NETD 0.08 K)\n")
    pose_runs = list(main_runs[:seeds])
    for n in (4, 8, 18):
        pose_runs += [one(n, 8.0, 100 + s, crb=False) for s in range(seeds)]
    print(head.format("poses"))
    print(sep)
    print("\n".join(table_rows(pose_runs, "n_poses")))

    print("\n## Error vs range noise (12 poses)\n")
    noise_runs = list(main_runs[:seeds])
    for sg in (4.0, 16.0, 30.0):
        noise_runs += [one(12, sg, 200 + s, crb=False) for s in range(seeds)]
    print(head.format("σ (mm)"))
    print(sep)
    print("\n".join(table_rows(noise_runs, "sigma_mm")))

    ok = [r for r in main_runs if not r.failed]
    print(f"\n## Cramér–Rao bound and σ honesty (12 poses, σ = 8 mm, {len(ok)} seeds)\n")
    names = ["rx (°)", "ry (°)", "rz (°)", "tx (mm)", "ty (mm)", "tz (mm)"]
    err = np.stack([r.err6 for r in ok])
    sig = np.stack([r.sig6 for r in ok])
    crb = np.stack([r.crb6 for r in ok])
    print("| parameter | RMS error | mean CRB σ | RMS error / CRB | mean reported σ | |error| ≤ 2σ |")
    print("|---|---|---|---|---|---|")
    for i, nm in enumerate(names):
        rms = float(np.sqrt(np.mean(err[:, i] ** 2)))
        cb = float(np.sqrt(np.mean(crb[:, i] ** 2)))
        frac = float(np.mean(np.abs(err[:, i]) <= 2 * sig[:, i]))
        print(f"| {nm} | {rms:.4f} | {cb:.4f} | {rms / cb:.2f} | {np.mean(sig[:, i]):.4f} | {frac:.0%} |")
    allfrac = float(np.mean(np.abs(err) <= 2 * sig))
    print(
        f"\nAll parameters: {allfrac:.0%} of the errors within 2σ "
        f"({err.size} errors); run time max {max(r.seconds for r in ok):.1f} s."
    )
    for r in main_runs + pose_runs + noise_runs:
        if r.failed:
            print(f"- failed: poses {r.n_poses}, σ {r.sigma_mm} mm, seed {r.seed}: {r.failed}")
    robustness(max(2, seeds // 2))


def robustness(seeds: int) -> None:
    """Slit along the hinge (1, 2, 3 cm from the hinge axis to each plate) and degenerate recordings (all
    poses upright, one tilt)."""
    print("\n## Target with a hinge slit, and degenerate recordings (12 poses, σ = 8 mm)\n")
    print("| case | seed | outcome |")
    print("|---|---|---|")
    for k, gap in enumerate((0.01, 0.02, 0.03)):
        for s in range(seeds):
            seed = 300 + 10 * k + s
            r = one(12, 8.0, seed, crb=False, hinge_gap=gap)
            out = r.failed or (
                f"rot {r.rot_deg:.3f}°, trans {r.trans_mm:.2f} mm, {r.used} poses used, {r.seconds:.1f} s"
            )
            print(f"| hinge slit {100 * gap:.0f} cm | {seed} | {out} |")
    for s in range(seeds):
        r = one(12, 8.0, 400 + s, crb=False, degenerate=True)
        out = (
            f"refused: {r.failed}"
            if r.failed
            else f"NOT refused: rot {r.rot_deg:.3f}°, trans {r.trans_mm:.2f} mm"
        )
        print(f"| degenerate (one tilt) | {400 + s} | {out} |")


def family_targets() -> dict[str, Target]:
    """The geometries of the family (docs/extrinsics.md)."""
    return {
        "diamond 150°": default_target(),
        "diamond 150°, slit 2 cm": default_target(gap=0.02),
        "diamond 130°": default_target(130.0),
        "turned right triangles 150°, joined": turned_right_triangles(),
        "turned, 1.5 cm gap per plate": turned_right_triangles(gap=0.015),
        "turned, asymmetric 0.5/0.38 m, 140°, 3 cm gap": turned_right_triangles(
            140.0, gap=0.03, widths=(0.5, 0.38)
        ),
        "turned 160°, joined": turned_right_triangles(160.0),
    }


def _shuffled(t: Target, seed: int) -> Target:
    rng = np.random.default_rng(seed)
    plates = [p[rng.permutation(p.shape[0])] for p in t.plates]
    return Target([plates[i] for i in rng.permutation(len(plates))], t.name)


def family(seeds: int, n_poses: int, noir: bool) -> None:
    """Per geometry: error over seeds, Cramér–Rao bound, reported σ, coverage (|error| ≤ 2σ per axis); the
    calibration reads the target with its vertices and plates shuffled (another listing of the same file)."""
    print(f"## Target family ({n_poses} poses, σ = 8 mm, {seeds} seeds; target file shuffled per seed)\n")
    print(
        "| geometry | ok | rot RMS (°) | rot max (°) | trans RMS (mm) | trans max (mm) | CRB rot (°) | "
        "CRB trans (mm) | reported σ rot (°) | reported σ trans (mm) | |error| ≤ 2σ | time (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    all_err, all_sig = [], []
    noir_rows = []
    for gi, (name, tgt) in enumerate(family_targets().items()):
        runs = [
            one(n_poses, 8.0, 500 + 10 * gi + s, target=tgt, calib_target=_shuffled(tgt, s))
            for s in range(seeds)
        ]
        ok = [r for r in runs if not r.failed]
        if not ok:
            print(f"| {name} | 0/{seeds} | " + " – |" * 10)
            for r in runs:
                print(f"- failed: {name}, seed {r.seed}: {r.failed}")
            continue
        rot = np.array([r.rot_deg for r in ok])
        tr = np.array([r.trans_mm for r in ok])
        err = np.stack([r.err6 for r in ok])
        sig = np.stack([r.sig6 for r in ok])
        crb = np.stack([r.crb6 for r in ok])
        all_err.append(err)
        all_sig.append(sig)
        cov = float(np.mean(np.abs(err) <= 2 * sig))
        print(
            f"| {name} | {len(ok)}/{seeds} | {np.sqrt(np.mean(rot**2)):.3f} | {rot.max():.3f} | "
            f"{np.sqrt(np.mean(tr**2)):.2f} | {tr.max():.2f} | "
            f"{np.sqrt(np.mean(np.sum(crb[:, :3] ** 2, axis=1))):.3f} | "
            f"{np.sqrt(np.mean(np.sum(crb[:, 3:] ** 2, axis=1))):.2f} | "
            f"{np.sqrt(np.mean(np.sum(sig[:, :3] ** 2, axis=1))):.3f} | "
            f"{np.sqrt(np.mean(np.sum(sig[:, 3:] ** 2, axis=1))):.2f} | {cov:.0%} | "
            f"{max(r.seconds for r in ok):.0f} |"
        )
        for r in runs:
            if r.failed:
                print(f"- failed: {name}, seed {r.seed}: {r.failed}")
        if noir:
            noir_rows.append((name, [_noir_run(tgt, n_poses, 500 + 10 * gi + s) for s in range(seeds)]))
    if all_err:
        e, sg = np.concatenate(all_err), np.concatenate(all_sig)
        print(
            f"\nAll geometries: {np.mean(np.abs(e) <= 2 * sg):.0%} of {e.size} per-axis errors within the "
            "reported 2σ (CRB columns: norm of the three per-axis bounds)."
        )
    if noir_rows:
        print("\n## NoIR method on the same geometries\n")
        print("| geometry | ok | rot RMS (°) | rot max (°) | trans RMS (mm) | trans max (mm) |")
        print("|---|---|---|---|---|---|")
        for name, res in noir_rows:
            good = [x for x in res if isinstance(x, tuple)]
            if not good:
                print(f"| {name} | 0/{len(res)} | – | – | – | – |")
            else:
                ro = np.array([g[0] for g in good])
                tt = np.array([g[1] for g in good])
                print(
                    f"| {name} | {len(good)}/{len(res)} | {np.sqrt(np.mean(ro**2)):.3f} | {ro.max():.3f} | "
                    f"{np.sqrt(np.mean(tt**2)):.2f} | {tt.max():.2f} |"
                )
            for x in res:
                if isinstance(x, str):
                    print(f"- NoIR failed: {name}: {x}")


def _noir_run(tgt: Target, n_poses: int, seed: int) -> tuple[float, float] | str:
    from lasertherm.calibration.noir import calibrate_noir

    rig = default_rig()
    ses = simulate_extrinsics(rig, tgt, n_poses=n_poses, seed=seed, with_noir=True)
    try:
        res = calibrate_noir(ses.scans, ses.thermal, ses.noir, rig.thermal, rig.noir, tgt)
    except CalibrationError as err:
        return str(err)
    T = rig.T_camera_laser
    return (
        float(np.rad2deg(res.T_camera_laser.rotation_angle_to(T))),
        float(res.T_camera_laser.translation_distance_to(T) * 1000.0),
    )


if __name__ == "__main__":
    main()
