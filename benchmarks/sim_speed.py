"""Simulator speed and geometric accuracy: prints the tables of docs/simulator.md.

Run: .venv/bin/python benchmarks/sim_speed.py
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from lasertherm.sim import default_rig, simulate_extrinsics, simulate_fusion, simulate_intrinsics
from lasertherm.sim.raycast import RoomInterior, Triangles
from lasertherm.sim.render import CameraRenderer, LaserRenderer, PixelRays, _world_rays


def speed() -> None:
    rig = default_rig()
    jobs = [
        ("extrinsics, 12 poses, NoIR", lambda: simulate_extrinsics(rig, seed=0)),
        ("intrinsics thermal, 40 views", lambda: simulate_intrinsics(rig, seed=0, camera="thermal")),
        ("intrinsics NoIR, 40 views", lambda: simulate_intrinsics(rig, seed=0, camera="noir")),
        ("fusion persons", lambda: simulate_fusion(rig, scenario="persons", seed=0)),
        ("fusion radiator_only", lambda: simulate_fusion(rig, scenario="radiator_only", seed=0)),
        ("fusion multi", lambda: simulate_fusion(rig, scenario="multi", seed=0)),
    ]
    print("| session | scans | thermal | NoIR | CPU s | wall s |")
    print("|---|---:|---:|---:|---:|---:|")
    tot_cpu = tot_wall = 0.0
    for name, make in jobs:
        c0, w0 = time.process_time(), time.perf_counter()
        s = make()
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        tot_cpu += cpu
        tot_wall += wall
        print(f"| {name} | {len(s.scans)} | {len(s.thermal)} | {len(s.noir)} | {cpu:.1f} | {wall:.1f} |")
    print(f"| **all (in memory, without writing)** | | | | {tot_cpu:.1f} | {tot_wall:.1f} |")


def accuracy() -> None:
    rig = default_rig()
    rng = np.random.default_rng(0)
    print()
    print("| check | result |")
    print("|---|---|")
    for which, cam, T in (("thermal", rig.thermal, rig.T_world_camera), ("NoIR", rig.noir, rig.T_world_noir)):
        rays = PixelRays(cam)
        uv = rng.uniform([-0.5, -0.5], [cam.width - 0.5, cam.height - 0.5], (50000, 2))
        errs = []
        for xy, pix in ((rays.centers, None), (rays.at(uv), uv)):
            o, d = _world_rays(T, xy)
            p = o + rng.uniform(0.3, 12, (d.shape[0], 1)) * d
            rvec, tvec = T.inverse().as_rvec_tvec()
            back, _ = cv2.projectPoints(p.reshape(-1, 1, 3), rvec, tvec, cam.K, cam.D)
            if pix is None:
                vv, uu = np.mgrid[0 : cam.height, 0 : cam.width]
                pix = np.stack([uu.ravel(), vv.ravel()], 1)
            errs.append(np.linalg.norm(back.reshape(-1, 2) - pix, axis=1).max())
        print(
            f"| {which} pixel ray -> cv2.projectPoints, max error (centres / sub-pixel) | "
            f"{errs[0]:.1e} px / {errs[1]:.1e} px |"
        )
    # edge placement: a slanted straight edge 2 m ahead, coverage per row vs cv2.projectPoints
    cam, T = rig.thermal, rig.T_world_camera
    room = RoomInterior(np.zeros(3), np.array([12.0, 8.0, 3.0]), 0, 0, 0)
    ren = CameraRenderer(cam, T, [room], np.array([20.0, 40.0]), supersample=8)
    res = []
    for _ in range(20):
        x0, x1 = rng.uniform(-0.6, 0.6, 2)
        c, R = T.t, T.R
        p0 = c + 2 * R[:, 2] + x0 * R[:, 0] - 3 * R[:, 1]
        p1 = c + 2 * R[:, 2] + x1 * R[:, 0] + 3 * R[:, 1]
        img = ren.render([Triangles(np.array([[p0, p1, c + 2 * R[:, 2] - 20 * R[:, 0]]]), np.array([1]))])
        rows = np.arange(20, cam.height - 20)
        u_edge = ((img - 20) / 20)[rows].sum(axis=1) - 0.5
        s = np.linspace(0, 1, 20001)
        rvec, tvec = T.inverse().as_rvec_tvec()
        uvp, _ = cv2.projectPoints((p0 + s[:, None] * (p1 - p0)).reshape(-1, 1, 3), rvec, tvec, cam.K, cam.D)
        uvp = uvp.reshape(-1, 2)
        o = np.argsort(uvp[:, 1])
        ok = (u_edge > 1) & (u_edge < cam.width - 2)
        res.append((u_edge - np.interp(rows, uvp[o, 1], uvp[o, 0]))[ok])
    e = np.concatenate(res)
    print(
        f"| thermal edge placement (20 random slanted edges, 8x8 edge supersampling): mean / mean abs / "
        f"max abs | {e.mean():+.4f} / {np.abs(e).mean():.4f} / {np.abs(e).max():.3f} px |"
    )
    # laser noise on a plane
    spec = rig.laser
    lr = LaserRenderer(spec, rig.T_world_laser, [room], np.array([0.8]))
    g = lr.geometry()
    a = spec.angles()
    front = np.abs(a) < np.deg2rad(15)
    truth = 10.5 / np.cos(a[front])
    r = np.concatenate([lr.scan(g, 0, rng).ranges[front] - truth for _ in range(50)])
    print(
        f"| laser range error on the wall 10.5 m ahead (sigma {spec.range_sigma} m): mean / std | "
        f"{r.mean() * 1e3:+.2f} mm / {r.std() * 1e3:.2f} mm |"
    )


if __name__ == "__main__":
    speed()
    accuracy()
