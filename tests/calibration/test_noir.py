"""The NoIR-assisted method (issue 9). Data: simulated — small synthetic NoIR images drawn here (a diamond
of two faint plates, a broad Gaussian laser stripe with a kink at the hinge, far-wall stripes, noise; exact
crossings known), synthetic two-camera plate geometry, and one short simulator recording
(lasertherm.sim.simulate_extrinsics with NoIR frames)."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from lasertherm.calibration.noir import (
    NoirConfig,
    RigGeometry,
    affine_map_half,
    apply_homography,
    calibrate_noir,
    find_outline,
    find_ridge_points,
    match_outlines,
    observe_noir_image,
    observe_recording,
    plane_homography,
    refine_rig,
    rig_geometry,
    solve_noir,
    to_extrinsics_result,
)
from lasertherm.errors import CalibrationError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sim import default_rig, simulate_extrinsics

CAM = CameraModel(
    640, 480, np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]]), "plumb_bob", np.zeros(5)
)
TOP, RIGHT, BOTTOM, LEFT = (
    np.array(p, dtype=float) for p in ((330, 150), (450, 300), (320, 420), (190, 290))
)


def _seg_dist(u: np.ndarray, v: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((u - a[0]) * ab[0] + (v - a[1]) * ab[1]) / (ab @ ab), 0, 1)
    return np.hypot(u - (a[0] + t * ab[0]), v - (a[1] + t * ab[1]))


def crossings(right_frac: float = 0.08) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p_left = LEFT + 0.1 * (BOTTOM - LEFT)
    apex = TOP + 0.55 * (BOTTOM - TOP)
    p_right = RIGHT + right_frac * (BOTTOM - RIGHT)
    return p_left, apex, p_right


def render(
    seed: int = 0, holes: bool = False, stripe_peak: float = 110.0, stripe_sigma: float = 2.5
) -> np.ndarray:
    """A NoIR-like frame (uint8): dark room, two faint plates (38 and 46 DN), a Gaussian stripe (σ px)."""
    ss = 4
    big = np.zeros((480 * ss, 640 * ss), np.float64)
    for poly, dn in (((LEFT, TOP, BOTTOM), 38.0), ((TOP, RIGHT, BOTTOM), 46.0)):
        pts = np.array([(p * ss + (ss - 1) / 2) * 16 for p in poly], dtype=np.int32)
        cv2.fillPoly(big, [pts], dn, lineType=cv2.LINE_8, shift=4)
    img = cv2.resize(big, (640, 480), interpolation=cv2.INTER_AREA)
    img = np.where(img > 0, img, 8.0)
    img = cv2.GaussianBlur(img, (0, 0), 0.7)
    p_left, apex, p_right = crossings()
    segs = [
        (p_left, apex),
        (apex, p_right),
        (np.array([0.0, 250]), np.array([170.0, 252])),
        (np.array([470.0, 246]), np.array([639.0, 243])),
    ]
    v, u = np.mgrid[0:480, 0:640].astype(np.float64)
    d = np.full(u.shape, np.inf)
    for a, b in segs:
        d = np.minimum(d, _seg_dist(u, v, a, b))
    stripe = stripe_peak * np.exp(-0.5 * (d / stripe_sigma) ** 2)
    if holes:  # laser-cut holes in the plates: the stripe vanishes over two short stretches
        for c in (p_left + 0.45 * (apex - p_left), apex + 0.6 * (p_right - apex)):
            stripe[np.hypot(u - c[0], v - c[1]) < 7] = 0.0
    rng = np.random.default_rng(seed)
    return np.clip(np.rint(img + stripe + rng.normal(0, 2.0, img.shape)), 0, 255).astype(np.uint8)


def to_uv(xy: np.ndarray) -> np.ndarray:
    uv, _ = CAM.project(np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1))
    return uv


def test_ridge_points_lie_on_the_stripe_not_on_plate_edges() -> None:
    img = render()
    rp = find_ridge_points(cv2.createCLAHE(2.0, (8, 8)).apply(img))
    p_left, apex, p_right = crossings()
    segs = [
        (p_left, apex),
        (apex, p_right),
        (np.array([0.0, 250]), np.array([170.0, 252])),
        (np.array([470.0, 246]), np.array([639.0, 243])),
    ]
    d = np.min([_seg_dist(rp.uv[:, 0], rp.uv[:, 1], a, b) for a, b in segs], axis=0)
    ends = np.array([e for seg in segs for e in seg])
    away = np.min(np.linalg.norm(rp.uv[:, None] - ends[None], axis=2), axis=1) > 8.0  # not at a stripe's end
    assert rp.uv.shape[0] > 400
    assert np.mean(d[away] < 0.3) > 0.99
    assert np.median(d) < 0.15
    assert np.all(d < 8)  # nothing along the plate edges far from the stripe


@pytest.mark.parametrize(("holes", "sigma"), [(False, 2.5), (True, 2.5), (False, 1.2), (False, 5.0)])
def test_crossings_and_corners_subpixel(holes: bool, sigma: float) -> None:
    """Sub-pixel crossings for a thin, a broad and a holed stripe."""
    ob = observe_noir_image(render(seed=1, holes=holes, stripe_sigma=sigma), CAM)
    truth = np.stack(crossings())
    got = to_uv(ob.crossings_xy)
    assert np.all(np.linalg.norm(got - truth, axis=1) < 0.3), got - truth
    corners = np.stack([TOP, RIGHT, BOTTOM, LEFT])
    err = [np.min(np.linalg.norm(corners - c, axis=1)) for c in ob.corners_uv]
    assert max(err) < 0.3
    hinge = {tuple(np.round(ob.corners_uv[i])) for i in ob.hinge}
    assert hinge == {tuple(TOP), tuple(BOTTOM)}
    assert list(ob.crossing_half[[1]]) == [-1]


def test_painting_out_the_line_is_needed() -> None:
    """Without inpainting the stripe is the brightest thing: the outline search finds the stripe, not the
    plates (or only a fragment) — with it, the outline is exact (previous test)."""
    img = render(seed=2)
    raw = find_outline(img.astype(np.float64), CAM, np.zeros(img.shape, np.uint8))
    corners = np.stack([TOP, RIGHT, BOTTOM, LEFT])
    if raw is not None:
        err = [np.min(np.linalg.norm(corners - c, axis=1)) for c in raw.corners_uv]
        assert max(err) > 5.0


def test_grazing_crossings_are_dropped() -> None:
    img = render(seed=3)
    ob = observe_noir_image(img, CAM)
    p_left, apex, p_right = crossings()
    # angle between the stripe and the edge it crosses, from the drawing
    e_left, e_right = BOTTOM - LEFT, BOTTOM - RIGHT
    ang = [
        np.degrees(np.arccos(abs(a @ b) / np.linalg.norm(a) / np.linalg.norm(b)))
        for a, b in ((apex - p_left, e_left), (p_right - apex, e_right))
    ]
    assert ob.crossing_angle_deg[0] == pytest.approx(ang[0], abs=1.0)
    assert ob.crossing_angle_deg[2] == pytest.approx(ang[1], abs=1.0)
    gate = (ang[0] + ang[1]) / 2  # drops the shallower crossing only
    ob2 = observe_noir_image(img, CAM, replace(NoirConfig(), min_crossing_angle_deg=gate))
    dropped = ~np.all(np.isfinite(ob2.crossings_xy), axis=1)
    assert dropped.tolist() == [ang[0] < gate, False, ang[1] < gate]


def test_no_line_or_no_target_fails_with_reason() -> None:
    dark = np.full((480, 640), 8, np.uint8)
    with pytest.raises(CalibrationError, match="scan line"):
        observe_noir_image(dark, CAM)


# ---- NoIR -> thermal mapping ---------------------------------------------------------------------------


def two_views() -> tuple[CameraModel, CameraModel, RigidTransform, RigidTransform]:
    noir = CameraModel(
        640,
        480,
        np.array([[530.0, 0, 321.3], [0, 530.0, 238.6], [0, 0, 1]]),
        "plumb_bob",
        np.array([-0.12, 0.05, 0.0004, 0.0003, 0.0]),
    )
    thermal = CameraModel(
        382,
        288,
        np.array([[290.0, 0, 190.7], [0, 290.0, 144.2], [0, 0, 1]]),
        "plumb_bob",
        np.array([-0.25, 0.1, 0.0008, -0.0006, 0.0]),
    )
    R = cv2.Rodrigues(np.deg2rad(np.array([1.5, -2.0, 0.8])))[0]
    T_thermal_noir = RigidTransform(R, np.array([-0.004, 0.052, 0.003]))
    return noir, thermal, T_thermal_noir, RigidTransform.identity()


def random_plates(n: int, seed: int) -> list[np.ndarray]:
    """n triangles (3, 3) in the NoIR frame, 1.2–3 m away, tilted."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        c = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3), rng.uniform(1.2, 3.0)])
        R = cv2.Rodrigues(rng.normal(0, 0.5, 3))[0]
        tri = np.array([[0, -0.4, 0], [0.48, 0, 0], [0, 0.4, 0]]) @ R.T + c
        out.append(tri)
    return out


def test_plane_homography_is_exact_affine_is_not() -> None:
    noir, thermal, T_tn, _ = two_views()
    plates = random_plates(14, seed=4)

    def xy(cam: CameraModel, T: RigidTransform, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        uv, _ = cam.project(T.apply(p))
        return cam.undistort_pixels(uv), uv

    corners_n = np.concatenate([xy(noir, RigidTransform.identity(), t)[0] for t in plates])
    corners_t = np.concatenate([xy(thermal, T_tn, t)[0] for t in plates])
    rig = rig_geometry(corners_n, corners_t, threshold=1e-3)
    pairs = [(xy(noir, RigidTransform.identity(), t)[0], xy(thermal, T_tn, t)[0]) for t in plates]
    rig = refine_rig(rig, pairs)
    t_true = T_tn.t / np.linalg.norm(T_tn.t)
    assert np.degrees(np.arccos(np.clip((np.trace(rig.R.T @ T_tn.R) - 1) / 2, -1, 1))) < 1e-3
    assert np.linalg.norm(rig.t - t_true) < 1e-4
    worst_h, worst_a = 0.0, 0.0
    for tri in plates[:6]:
        edge_pts = tri[0] + np.linspace(0.1, 0.9, 5)[:, None] * (tri[1] - tri[0])  # on the outer edge
        nx, nuv = xy(noir, RigidTransform.identity(), tri)
        tx, tuv = xy(thermal, T_tn, tri)
        px, puv = xy(noir, RigidTransform.identity(), edge_pts)
        _, true_uv = xy(thermal, T_tn, edge_pts)
        H = plane_homography(rig, nx, tx)
        h_uv, _ = thermal.project(np.concatenate([apply_homography(H, px), np.ones((5, 1))], axis=1))
        a_uv = affine_map_half(nuv, tuv, puv)
        worst_h = max(worst_h, float(np.max(np.linalg.norm(h_uv - true_uv, axis=1))))
        worst_a = max(worst_a, float(np.max(np.linalg.norm(a_uv - true_uv, axis=1))))
    assert worst_h < 1e-3
    assert worst_a > 0.05  # lens distortion and perspective: the affine map is only exact at the corners


def test_match_outlines_cyclic_shift() -> None:
    a = np.array([[0.0, -0.2], [-0.2, 0.0], [0.0, 0.2], [0.25, 0.0]])
    b = np.roll(a + np.array([0.01, -0.02]), 1, axis=0)
    perm = match_outlines(a, b)
    assert np.allclose(b[perm], a + np.array([0.01, -0.02]))


def test_rig_geometry_needs_points() -> None:
    with pytest.raises(CalibrationError):
        rig_geometry(np.zeros((4, 2)), np.zeros((4, 2)))
    g = RigGeometry(np.eye(3), np.array([1.0, 0, 0]), 0, 0)
    assert refine_rig(g, []) is g


# ---- the simulator --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def recording():  # type: ignore[no-untyped-def]
    """A short simulator recording (6 still poses) and its per-pose NoIR observations (computed once)."""
    session = simulate_extrinsics(default_rig(), n_poses=6, seed=3, still_s=0.9, move_s=0.4, with_noir=True)
    rig = session.rig
    poses, rejected = observe_recording(
        session.scans, session.thermal, session.noir, rig.thermal, rig.noir, session.target
    )
    return session, poses, rejected


@pytest.mark.parametrize("mapping", ["homography", "affine"])
def test_simulated_recording_meets_accuracy(recording, mapping: str) -> None:  # type: ignore[no-untyped-def]
    session, poses, rejected = recording
    rig = session.rig
    assert len(poses) >= 5, rejected
    res = solve_noir(poses, rig.thermal, rig.noir, replace(NoirConfig(), mapping=mapping), rejected)
    rot = np.degrees(res.T_camera_laser.rotation_angle_to(rig.T_camera_laser))
    trans = res.T_camera_laser.translation_distance_to(rig.T_camera_laser)
    assert rot <= 0.5
    assert trans <= 0.020
    assert res.pnp.rmse_px < 1.0
    out = to_extrinsics_result(res)
    assert out.method == "noir"
    assert out.sigma.shape == (6,)
    assert np.all(out.sigma > 0) and np.all(np.isfinite(out.sigma))
    assert out.poses_used == tuple(p.label for p in poses)
    assert out.residuals["pnp_rmse_px"] == pytest.approx(res.pnp.rmse_px)


def test_recording_without_noir_frames_fails(recording) -> None:  # type: ignore[no-untyped-def]
    session, _, _ = recording
    rig = session.rig
    with pytest.raises(CalibrationError, match="NoIR"):
        calibrate_noir(session.scans, session.thermal, [], rig.thermal, rig.noir, session.target)
    with pytest.raises(CalibrationError, match="usable pose"):
        calibrate_noir(
            session.scans[:150],
            session.thermal[:30],
            session.noir[:15],
            rig.thermal,
            rig.noir,
            session.target,
        )


def test_calibrate_extrinsics_method_noir_cli(recording, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    """End to end through the bag: ``lasertherm calibrate-extrinsics BAG --method noir``."""
    import yaml

    from lasertherm.cli.main import main
    from lasertherm.io.extrinsics_yaml import load_extrinsics
    from lasertherm.io.sessions import write_session

    session, _, _ = recording
    files = write_session(session, tmp_path)
    out = tmp_path / "extrinsics.yaml"
    args = [
        "calibrate-extrinsics",
        str(files.bag),
        "--camera",
        str(files.thermal_yaml),
        "--target",
        str(files.target_yaml),
        "-o",
        str(out),
        "--method",
        "noir",
    ]
    assert main(args) == 2  # no --noir-camera: one-line error, no file
    assert "--noir-camera" in capsys.readouterr().err
    assert not out.exists()
    assert main([*args, "--noir-camera", str(files.noir_yaml)]) == 0
    T = load_extrinsics(out)
    assert np.degrees(T.rotation_angle_to(session.rig.T_camera_laser)) <= 0.5
    assert T.translation_distance_to(session.rig.T_camera_laser) <= 0.020
    assert yaml.safe_load(out.read_text())["method"] == "noir"
