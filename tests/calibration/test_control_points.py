"""Control-point refinement on fronto-parallel views (lasertherm.calibration.control_points). Simulated: a
circle board rendered by exact (supersampled) ray casting through a pinhole camera, seen at a steep angle,
so that each circle's image centroid is off the projection of its centre (the perspective bias)."""

from __future__ import annotations

import cv2
import numpy as np

from lasertherm.calibration.control_points import level_set_centres, refine_view
from lasertherm.calibration.patterns import PatternSpec, detect_grid

K = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])
PATTERN = PatternSpec("circles", 6, 9, 0.04)
RADIUS = 0.015


def _render(rvec: np.ndarray, tvec: np.ndarray, ss: int = 3) -> np.ndarray:
    """640x480 frame: bright circles (radius 15 mm) on a dark board, each pixel the mean of ss x ss rays."""
    R = cv2.Rodrigues(rvec)[0]
    h, w = 480, 640
    off = (np.arange(ss) + 0.5) / ss - 0.5
    us = (np.arange(w)[:, None] + off[None, :]).ravel()
    vs = (np.arange(h)[:, None] + off[None, :]).ravel()
    U, V = np.meshgrid(us, vs)
    rays = np.stack([(U.ravel() - K[0, 2]) / K[0, 0], (V.ravel() - K[1, 2]) / K[1, 1], np.ones(U.size)])
    # board plane z_board = 0: p = R X + t, X = R^T (s ray - t); z-component of X is 0
    n = R[:, 2]
    s = (n @ tvec) / (n @ rays)
    X = R.T @ (rays * s - tvec[:, None])
    sp = PATTERN.spacing
    j = np.clip(np.rint(X[0] / sp), 0, PATTERN.cols - 1)  # nearest circle centre of the grid
    i = np.clip(np.rint(X[1] / sp), 0, PATTERN.rows - 1)
    d2 = (X[0] - j * sp) ** 2 + (X[1] - i * sp) ** 2
    inside = (d2 <= RADIUS**2).astype(np.float64).reshape(V.shape)
    img = inside.reshape(h, ss, w, ss).mean(axis=(1, 3))
    return np.asarray(np.clip(40 + 180 * img, 0, 255), np.uint8)


def test_refinement_removes_the_perspective_bias() -> None:
    rvec = np.array([0.1, 0.8, 0.1])  # 46 degrees about the board's vertical
    tvec = np.array([-0.16, -0.1, 0.6])
    frame = _render(rvec, tvec)
    truth = cv2.projectPoints(PATTERN.object_points(), rvec, tvec, K, None)[0].reshape(-1, 2)
    det = detect_grid(frame, PATTERN)
    assert det is not None
    if np.linalg.norm(det.uv[0] - truth[0]) > np.linalg.norm(det.uv[0] - truth[-1]):
        truth = truth[::-1]
    before = np.sqrt(np.mean(np.sum((det.uv - truth) ** 2, axis=1)))
    refined = refine_view(frame, det.uv, PATTERN, K, np.zeros(5), rvec, tvec, "hot")
    after = np.sqrt(np.mean(np.sum((refined - truth) ** 2, axis=1)))
    assert before > 0.1  # the centroids of the tilted circles' images are biased ...
    assert after < 0.4 * before  # ... the refined points are not


def test_level_set_centres_of_round_blobs() -> None:
    yy, xx = np.mgrid[0:60, 0:60].astype(float)
    img = np.zeros((60, 60))
    true = np.array([[20.3, 18.7], [41.6, 40.2]])
    for c in true:
        img += 1.0 / (1.0 + np.exp((np.hypot(xx - c[0], yy - c[1]) - 6.0) / 0.8))
    found = level_set_centres(img, np.rint(true), 12.0)
    assert np.max(np.abs(found - true)) < 0.05
