"""Thermal side of the extrinsic calibration: outline of the heated V target, sub-pixel corners, PnP
candidates (simulated images from tests/calibration/synth_v.py)."""

from __future__ import annotations

import numpy as np
import pytest
from synth_v import make_thermal, pose_laser_target, small_camera, true_extrinsic

from lasertherm.calibration.target import Target, default_target, turned_right_triangles
from lasertherm.calibration.thermal_target import detect_target, outline_model, plate_pose_candidates
from lasertherm.errors import CalibrationError


@pytest.mark.parametrize(
    ("angle", "height", "width", "gap"),
    [(150.0, 0.8, 0.5, 0.0), (130.0, 0.6, 0.45, 0.0), (150.0, 0.8, 0.5, 0.015)],
)
def test_quadrilateral_corners_sub_pixel(angle: float, height: float, width: float, gap: float) -> None:
    """The quadrilateral shortcut (used by the NoIR method): sub-pixel corners where the outer edges meet."""
    target = default_target(angle, height, width, gap)
    cam = small_camera()
    T_camera_target = true_extrinsic() @ pose_laser_target(15.0, 10.0, -6.0, 1.9, 0.2, 0.45 * height)
    frame = make_thermal(
        target, T_camera_target, cam, blur=1.0, netd=0.08, rng=np.random.default_rng(1), ss=2
    )
    obs = detect_target(frame.temperature_c, cam, target)
    assert obs is not None
    # the outline's corners: outer vertices, and where the outer edges (extended) meet at the hinge ends
    o = [int(np.argmax(target.hinge_distances(k))) for k in range(2)]
    outer = [target.plates[k][o[k]] for k in range(2)]
    inner = [sorted(np.delete(target.plates[k], o[k], axis=0), key=lambda v: float(v[2])) for k in range(2)]
    corners = list(outer)
    for end in (0, 1):  # lower and upper hinge end: where the outer edges (extended) meet
        a0, a1 = outer[0], inner[0][end]
        b0, b1 = outer[1], inner[1][end]
        st = np.linalg.lstsq(np.stack([a1 - a0, b0 - b1], axis=1), b0 - a0, rcond=None)[0]
        corners.append(a0 + st[0] * (a1 - a0))
    truth, _ = cam.project(T_camera_target.apply(np.array(corners)))
    d = np.linalg.norm(obs.corners_uv[:, None] - truth[None], axis=2).min(axis=1)
    assert d.max() < 0.15  # sub-pixel corners from undistorted edge-line fits


@pytest.mark.parametrize(
    "target",
    [
        default_target(),
        default_target(130.0, 0.6, 0.45, 0.015),
        turned_right_triangles(),
        turned_right_triangles(140.0, gap=0.02, widths=(0.5, 0.4)),
    ],
    ids=["diamond", "diamond-130-slit", "turned", "turned-asym-gap"],
)
def test_plate_edges_fit_gives_the_true_pose(target: Target) -> None:
    """Model-based fit of every plate's own edges (simulated image, synth_v): the true pose (or, for a
    symmetric target, its half-turn twin) is among the hypotheses to a small fraction of a degree, and each
    plate has at least two edges of its own."""
    cam = small_camera()
    outline = outline_model(target)
    T_camera_target = true_extrinsic() @ pose_laser_target(15.0, 10.0, -6.0, 1.9, 0.2, 0.35)
    frame = make_thermal(
        target, T_camera_target, cam, blur=1.0, netd=0.08, rng=np.random.default_rng(1), ss=2
    )
    cands = plate_pose_candidates(frame.temperature_c, cam, target, outline)
    assert not isinstance(cands, str), cands
    errs = [
        min(
            c.T_camera_target.rotation_angle_to(T_camera_target),
            abs(np.pi - c.T_camera_target.rotation_angle_to(T_camera_target)),
        )
        for c in cands
    ]
    assert np.rad2deg(min(errs)) < 0.3
    best = cands[int(np.argmin(errs))]
    assert best.edges is not None
    assert all(int(np.sum(best.edges.plate == k)) >= 2 for k in range(2))


def test_edges_unbiased_with_blur_and_warm_gradient() -> None:
    """A plate warmer at the top than at the bottom must not shift the edges (local mid levels)."""
    target = default_target()
    cam = small_camera()
    outline = outline_model(target)
    T_camera_target = true_extrinsic() @ pose_laser_target(-10.0, 0.0, 0.0, 1.7, 0.0, 0.4)
    frame = make_thermal(target, T_camera_target, cam, blur=1.3, ss=2)
    img = frame.temperature_c.astype(np.float64)
    hot = img > 30
    grad = np.linspace(3.0, -3.0, cam.height)[:, None] * np.ones((1, cam.width))
    img = img + np.where(hot, grad, 0.0)
    obs = detect_target(img, cam, target)
    assert obs is not None
    truth, _ = cam.project(T_camera_target.apply(outline.corners_target))
    d = np.linalg.norm(obs.corners_uv[:, None] - truth[None], axis=2).min(axis=1)
    assert d.max() < 0.2


def test_no_target_in_cold_or_flat_images() -> None:
    cam = small_camera()
    assert detect_target(np.full((cam.height, cam.width), 21.0), cam) is None
    rng = np.random.default_rng(0)
    assert detect_target(21.0 + rng.normal(0, 0.1, (cam.height, cam.width)), cam) is None
    with pytest.raises(CalibrationError):
        detect_target(np.zeros((10, 10)), cam)
    nan = np.full((cam.height, cam.width), np.nan)
    assert detect_target(nan, cam) is None
    saturated = np.full((cam.height, cam.width), 21.0)
    saturated[40:100, 50:150] = 500.0  # a saturated rectangle is a quadrilateral but not the V's PnP
    obs = detect_target(saturated, cam)
    if obs is not None:
        assert np.all(np.isfinite(obs.corners_uv))


def test_outline_of_non_v_target_is_refused() -> None:
    from lasertherm.calibration.target import Target

    one = Target(np.array([[[0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]]))
    with pytest.raises(CalibrationError):
        outline_model(one)
