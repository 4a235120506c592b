"""NoIR-assisted calibration (paper §3.3.2–3.3.3, automated) against the target method, on the same data.

Simulated data: ``lasertherm.sim.simulate_extrinsics(default_rig(), n_poses=N, seed=s, with_noir=True)`` —
the heated V target held still at N poses (1.5 s each, carried 0.7 s between them), 8 mm range noise, mixed
pixels, blurred thermal frames with NETD 0.08 K, NoIR frames at 5 Hz with the laser as a broad stripe
(σ 2.5 px) and the plates faintly lit. Per seed the same recording goes through

- ``target``: :func:`lasertherm.calibration.extrinsics.calibrate_extrinsics_from_target` (issue 6),
- ``noir-affine``: :func:`lasertherm.calibration.noir.calibrate_noir_detailed` with the paper's per-half
  ``getAffineTransform`` mapping,
- ``noir-homography``: the same with the plane-induced homography (undistorted coordinates).

Printed: rotation error (deg) and translation error (mm) against the simulator's truth (median, 90th
percentile, max over seeds), the reported σ (median), run time, and for the NoIR variants the error of the
mapped thermal pixels against the true thermal pixels of the true 3D crossing points (laser plane ∩ plate
edges / hinge, from the truth pose) and the NoIR image points' error against their truth.

Run: ``.venv/bin/python benchmarks/noir_vs_target.py [--seeds 8] [--poses 12]``.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from typing import Any

import numpy as np

from lasertherm.calibration.extrinsics import calibrate_extrinsics_from_target
from lasertherm.calibration.noir import NoirConfig, NoirResult, calibrate_noir_detailed
from lasertherm.calibration.target import Target
from lasertherm.errors import LaserthermError
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sim import default_rig, simulate_extrinsics
from lasertherm.sim.sessions import Session

METHODS = ("target", "noir-affine", "noir-homography")


def true_crossings(target: Target, T_laser_target: RigidTransform) -> np.ndarray:
    """(K, 3) points where the laser plane z = 0 cuts the target's triangle edges (laser frame)."""
    tri = T_laser_target.apply(target.triangles.reshape(-1, 3)).reshape(-1, 3, 3)
    pts = []
    for k in range(tri.shape[0]):
        for e in range(3):
            a, b = tri[k, e], tri[k, (e + 1) % 3]
            if (a[2] > 0) != (b[2] > 0):
                pts.append(a + a[2] / (a[2] - b[2]) * (b - a))
    return np.asarray(pts)


def mapping_errors(session: Session, res: NoirResult) -> tuple[list[float], list[float]]:
    """Per image point: NoIR error (px, against the true crossing projected into the NoIR image) and thermal
    error after the mapping (px, against the true crossing projected into the thermal image)."""
    rig = session.rig
    noir_err, th_err = [], []
    poses = session.truth["poses"]
    mids = np.array([(p["start_ns"] + p["end_ns"]) // 2 for p in poses])
    for p in res.poses:
        tp = poses[int(np.argmin(np.abs(mids - p.v.stamp_ns)))]
        pts = true_crossings(session.target, RigidTransform.from_matrix(tp["T_laser_target"]))
        tn, _ = rig.noir.project(rig.T_noir_laser.apply(pts))
        tt, _ = rig.thermal.project(rig.T_camera_laser.apply(pts))
        xy = p.noir.crossings_xy
        gn, _ = rig.noir.project(np.concatenate([xy, np.ones((3, 1))], axis=1))
        for i in range(3):
            if not np.all(np.isfinite(p.uv_thermal[i])):
                continue
            noir_err.append(float(np.min(np.linalg.norm(tn - gn[i], axis=1))))
            th_err.append(float(np.min(np.linalg.norm(tt - p.uv_thermal[i], axis=1))))
    return noir_err, th_err


def run_seed(seed: int, n_poses: int) -> dict[str, dict[str, Any]]:
    rig = default_rig()
    session = simulate_extrinsics(rig, n_poses=n_poses, seed=seed, with_noir=True)
    truth = rig.T_camera_laser
    out: dict[str, dict[str, Any]] = {}
    t0 = time.perf_counter()
    try:
        r = calibrate_extrinsics_from_target(session.scans, session.thermal, rig.thermal, session.target)
        out["target"] = {
            "rot": np.rad2deg(r.T_camera_laser.rotation_angle_to(truth)),
            "trans": 1000 * r.T_camera_laser.translation_distance_to(truth),
            "sig_rot": float(np.sqrt(np.sum(r.sigma[:3] ** 2))),
            "sig_trans": float(np.sqrt(np.sum(r.sigma[3:] ** 2))),
            "time": time.perf_counter() - t0,
        }
    except LaserthermError as err:
        out["target"] = {"fail": str(err)}
    for name, mapping in (("noir-affine", "affine"), ("noir-homography", "homography")):
        t0 = time.perf_counter()
        try:
            cfg = replace(NoirConfig(), mapping=mapping)
            rn = calibrate_noir_detailed(
                session.scans, session.thermal, session.noir, rig.thermal, rig.noir, session.target, cfg
            )
        except LaserthermError as err:
            out[name] = {"fail": str(err)}
            continue
        ne, te = mapping_errors(session, rn)
        sd = rn.pnp.sigma_deg_mm
        out[name] = {
            "rot": np.rad2deg(rn.T_camera_laser.rotation_angle_to(truth)),
            "trans": 1000 * rn.T_camera_laser.translation_distance_to(truth),
            "sig_rot": float(np.sqrt(np.sum(sd[:3] ** 2))),
            "sig_trans": float(np.sqrt(np.sum(sd[3:] ** 2))),
            "time": time.perf_counter() - t0,
            "noir_px": ne,
            "thermal_px": te,
            "poses": len(rn.poses),
            "inliers": f"{rn.pnp.n_inliers}/{rn.pnp.n_pairs}",
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--poses", type=int, default=12)
    ap.add_argument("--first-seed", type=int, default=0)
    args = ap.parse_args()
    rows: dict[str, list[dict[str, Any]]] = {m: [] for m in METHODS}
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        res = run_seed(seed, args.poses)
        line = [f"seed {seed}:"]
        for m in METHODS:
            rows[m].append(res[m])
            r = res[m]
            line.append(f"{m} " + ("FAIL" if "fail" in r else f"{r['rot']:.3f} deg {r['trans']:.1f} mm"))
        print("  ".join(line), flush=True)
    print()
    print(f"{args.seeds} seeds, {args.poses} still poses each, default rig (8 mm range noise, NETD 0.08 K)")
    print()
    print(
        "| method | ok | rot median / p90 / max (deg) | trans median / p90 / max (mm) | σ rot, σ trans "
        "(median) | time (s) |"
    )
    print("|---|---|---|---|---|---|")
    med: dict[str, tuple[float, float]] = {}
    for m in METHODS:
        ok = [r for r in rows[m] if "fail" not in r]
        if not ok:
            print(f"| {m} | 0/{len(rows[m])} | – | – | – | – |")
            continue
        rot = np.array([r["rot"] for r in ok])
        tr = np.array([r["trans"] for r in ok])
        med[m] = (float(np.median(rot)), float(np.median(tr)))
        print(
            f"| {m} | {len(ok)}/{len(rows[m])} | {np.median(rot):.3f} / {np.percentile(rot, 90):.3f} / "
            f"{rot.max():.3f} | {np.median(tr):.1f} / {np.percentile(tr, 90):.1f} / {tr.max():.1f} | "
            f"{np.median([r['sig_rot'] for r in ok]):.3f} deg, "
            f"{np.median([r['sig_trans'] for r in ok]):.1f} mm "
            f"| {np.median([r['time'] for r in ok]):.1f} |"
        )
    print()
    print("| NoIR mapping | NoIR image points: RMS / max (px) | mapped thermal points: RMS / max (px) |")
    print("|---|---|---|")
    for m in METHODS[1:]:
        ok = [r for r in rows[m] if "fail" not in r]
        if not ok:
            continue
        ne = np.concatenate([r["noir_px"] for r in ok])
        te = np.concatenate([r["thermal_px"] for r in ok])
        print(
            f"| {m.split('-')[1]} | {np.sqrt(np.mean(ne**2)):.2f} / {ne.max():.2f} | "
            f"{np.sqrt(np.mean(te**2)):.2f} / {te.max():.2f} |"
        )
    if "target" in med:
        print()
        for m in METHODS[1:]:
            if m in med:
                print(
                    f"{m}: median rotation error {med[m][0] / med['target'][0]:.1f}x, translation error "
                    f"{med[m][1] / med['target'][1]:.1f}x the target method's"
                )
    fails = [(m, r["fail"]) for m in METHODS for r in rows[m] if "fail" in r]
    for m, why in fails:
        print(f"failure {m}: {why}")


if __name__ == "__main__":
    main()
