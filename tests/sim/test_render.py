"""Simulator rendering: pixel rays against cv2.projectPoints, edge placement, laser noise and mixed pixels.

Data: simulated (lasertherm.sim), no real data.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sim import default_rig
from lasertherm.sim.raycast import Box, RoomInterior, Sphere, Triangles
from lasertherm.sim.render import CameraRenderer, LaserRenderer, PixelRays, _world_rays
from lasertherm.sim.rig import LaserSpec


def _project(rig_cam, T_cam_world: RigidTransform, p_world: np.ndarray) -> np.ndarray:
    rvec, tvec = T_cam_world.as_rvec_tvec()
    uv, _ = cv2.projectPoints(p_world.reshape(-1, 1, 3), rvec, tvec, rig_cam.K, rig_cam.D)
    return uv.reshape(-1, 2)


@pytest.mark.parametrize("which", ["thermal", "noir"])
def test_pixel_rays_land_where_cv2_projects(which: str) -> None:
    rig = default_rig()
    cam = getattr(rig, which)
    T_world_cam = rig.T_world_camera if which == "thermal" else rig.T_world_noir
    rays = PixelRays(cam)
    rng = np.random.default_rng(3)
    # pixel centres (every pixel) and random sub-pixel positions (bilinear map), including the borders
    uv_c = np.stack(np.meshgrid(np.arange(cam.width), np.arange(cam.height)), -1).reshape(-1, 2).astype(float)
    uv_s = rng.uniform([-0.5, -0.5], [cam.width - 0.5, cam.height - 0.5], (20000, 2))
    for uv, xy in ((uv_c, rays.centers), (uv_s, rays.at(uv_s))):
        o, d = _world_rays(T_world_cam, xy)
        dist = rng.uniform(0.3, 12.0, (d.shape[0], 1))
        back = _project(cam, T_world_cam.inverse(), o + dist * d)
        err = np.linalg.norm(back - uv, axis=1)
        assert err.max() <= 0.01, err.max()


def test_rendered_edge_is_placed_where_cv2_projects_it() -> None:
    """A hot half-plane (huge triangle) in front of a cold wall: per row, the covered area equals the
    edge's cv2.projectPoints position (mean error <= 0.05 px) before blur."""
    rig = default_rig()
    cam = rig.thermal
    T_world_cam = rig.T_world_camera
    room = RoomInterior(np.zeros(3), np.array([12.0, 8.0, 3.0]), 0, 0, 0)
    ren = CameraRenderer(cam, T_world_cam, [room], np.array([20.0, 40.0]), supersample=8)
    # a slanted edge 2 m in front of the camera; the triangle covers everything left of it
    c = T_world_cam.t
    R = T_world_cam.R
    x_ax, y_ax, z_ax = R[:, 0], R[:, 1], R[:, 2]
    p0 = c + 2.0 * z_ax + 0.1 * x_ax - 3 * y_ax
    p1 = c + 2.0 * z_ax + 0.3 * x_ax + 3 * y_ax
    far_left = c + 2.0 * z_ax - 20 * x_ax
    tri = Triangles(np.array([[p0, p1, far_left]]), np.array([1]))
    img = ren.render([tri])
    cover = (img - 20.0) / 20.0
    rows = np.arange(20, cam.height - 20)
    u_edge = cover[rows].sum(axis=1) - 0.5
    s = np.linspace(0, 1, 20001)
    pts = p0[None] + s[:, None] * (p1 - p0)[None]
    uv = _project(cam, T_world_cam.inverse(), pts)
    order = np.argsort(uv[:, 1])
    u_true = np.interp(rows.astype(float), uv[order, 1], uv[order, 0])
    err = u_edge - u_true
    assert np.mean(np.abs(err)) <= 0.05, np.mean(np.abs(err))
    assert abs(np.mean(err)) <= 0.02


def test_hot_sphere_pixel_is_where_cv2_projects_it() -> None:
    rig = default_rig()
    cam = rig.thermal
    T = rig.T_world_camera
    room = RoomInterior(np.zeros(3), np.array([12.0, 8.0, 3.0]), 0, 0, 0)
    ren = CameraRenderer(cam, T, [room], np.array([20.0, 60.0]))
    rng = np.random.default_rng(0)
    for _ in range(5):
        p_cam = np.array([rng.uniform(-0.55, 0.55), rng.uniform(-0.35, 0.35), 1.0]) * rng.uniform(1.5, 3.0)
        p_world = T.apply(p_cam)
        img = ren.render([Sphere(p_world, 0.015, 1)])
        uv = _project(cam, T.inverse(), p_world)[0]
        assert img[round(uv[1]), round(uv[0])] > 50.0
        # centroid of the covered area: within a small fraction of a pixel
        w = img - 20.0
        vv, uu = np.mgrid[0 : cam.height, 0 : cam.width]
        cu, cv = (w * uu).sum() / w.sum(), (w * vv).sum() / w.sum()
        assert np.hypot(cu - uv[0], cv - uv[1]) < 0.1


def _wall_laser(sigma: float) -> tuple[LaserRenderer, LaserSpec]:
    spec = LaserSpec(range_sigma=sigma)
    T = RigidTransform(np.eye(3), np.array([1.0, 4.0, 1.0]))
    room = RoomInterior(np.zeros(3), np.array([12.0, 8.0, 3.0]), 0, 0, 0)
    return LaserRenderer(spec, T, [room], np.array([0.8, 0.8])), spec


def test_scan_of_a_plane_has_the_configured_noise() -> None:
    ren, spec = _wall_laser(0.008)
    geom = ren.geometry()
    rng = np.random.default_rng(1)
    a = spec.angles()
    front = np.abs(a) < np.deg2rad(15)
    # the wall x = 12 is 11 m ahead: range = 11 / cos(a)
    assert np.allclose(geom.center_range[front], 11.0 / np.cos(a[front]), atol=1e-9)
    res = np.concatenate([ren.scan(geom, 0, rng).ranges[front] - 11.0 / np.cos(a[front]) for _ in range(10)])
    assert abs(np.std(res) - 0.008) < 0.0004
    assert abs(np.mean(res)) < 0.0005


def test_no_return_is_inf_and_mixed_pixels_only_at_depth_edges() -> None:
    spec = LaserSpec(range_sigma=0.0, range_max=30.0)
    T = RigidTransform(np.eye(3), np.array([1.0, 4.0, 1.0]))
    box = Box(np.array([3.0, 3.7, 0.0]), np.array([3.4, 4.3, 2.0]), 1)
    far = Box(np.array([40.0, -30.0, 0.0]), np.array([41.0, 30.0, 2.0]), 0)  # beyond range_max
    ren = LaserRenderer(spec, T, [box, far], np.array([0.8, 0.8]))
    geom = ren.geometry()
    scan = ren.scan(geom, 0, np.random.default_rng(0))
    a = spec.angles()
    on_box = np.isfinite(geom.center_range)
    assert 30 < on_box.sum() < 400
    # REP-117: no echo within range_max is +inf; a beam half on the box and half in the void is no mixed
    # pixel (nothing to blend with) and keeps the box's range
    echo = np.isfinite(geom.echo_range)
    assert np.all(np.isposinf(scan.ranges[~echo]))
    assert not np.any(geom.mixed)
    assert np.all(echo[on_box])
    assert np.all(scan.ranges[echo] < 2.6)
    # with a wall behind, the echo lands between foreground and background
    wall = Box(np.array([6.0, -30.0, 0.0]), np.array([6.5, 30.0, 2.0]), 0)
    ren2 = LaserRenderer(spec, T, [box, wall], np.array([0.8, 0.8]))
    g2 = ren2.geometry()
    mixed = np.nonzero(g2.mixed)[0]
    assert mixed.size >= 2
    for i in mixed:
        assert 2.0 - 1e-9 < g2.echo_range[i] < 5.0 / np.cos(a[i]) + 1e-9
    clean = ~g2.mixed
    assert np.allclose(g2.echo_range[clean], g2.center_range[clean], atol=1e-9)


def test_visibility_is_tested_from_the_cameras_own_centre() -> None:
    """A laser spot on the wall that the laser sees but a box hides from the (higher) NoIR camera is not
    visible to the NoIR camera, and the NoIR stripe has no light there."""
    from lasertherm.sim.frames import laser_spots_laser
    from lasertherm.sim.scene import Materials, build_room
    from lasertherm.sim.session_common import _Sensors

    rig = default_rig()
    mats = Materials()
    scene = build_room(mats, furniture=False)
    sensors = _Sensors.build(rig, scene, with_noir=True)
    # a shelf 1.5 m ahead just above the scan plane: the laser passes under it and hits the far wall, while
    # the NoIR camera (21 cm higher) would have to look through it to see the spots
    shelf = Box(np.array([2.9, 3.5, 1.03]), np.array([3.1, 4.5, 1.3]), 3)
    geom = sensors.laser.geometry([shelf])
    p_laser, ok = laser_spots_laser(geom, rig.laser)
    ahead = ok & (np.abs(rig.laser.angles()) < np.deg2rad(3))
    assert np.all(geom.center_range[ahead] > 10.0)  # the laser reaches the far wall under the shelf
    assert sensors.noir is not None
    vis = sensors.noir.visible(rig.T_world_laser.apply(p_laser[ahead]), [shelf])
    assert not np.any(vis)
    assert np.all(sensors.noir.visible(rig.T_world_laser.apply(p_laser[ahead]), []))
    img = sensors.noir_image([shelf], geom, np.random.default_rng(0), 0)
    img_free = sensors.noir_image([], geom, np.random.default_rng(0), 0)
    region = (slice(150, 330), slice(300, 340))
    assert img_free.pixels[region].max() > 100
    assert img.pixels[region].max() < 40
