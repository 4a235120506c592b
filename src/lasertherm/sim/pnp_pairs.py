"""Hand-picked laser/pixel pair sets like those of real 2D-laser–camera calibrations (for ``solve-pnp``).

A rig: laser frame x forward, y left, z up (the scan plane z = 0); a pinhole camera (undistorted pixels)
``height_m`` above the scan plane, a few cm to the side, looking forward with a small random tilt. Points:
``n`` laser points in the scan plane on ``rows`` ranges (a target or wall edges at a few distances, so the
pixels crowd into a few image rows — nearly collinear when the camera is close to the plane), bearings
spread over the camera's horizontal view. Pixels: the true projections plus Gaussian clicking noise of
``noise_rms_px`` (RMS of the 2D error, i.e. ``noise_rms_px / sqrt(2)`` per axis; with ``heavy_tails``
Student t with 4 degrees of freedom of the same RMS, as careless clicking gives), rounded to whole pixels if
``integer_clicks``; a fraction ``outlier_fraction`` of the pairs replaced by gross mistakes (the pixel of
another point, or a pixel 20-60 noise RMS off).

Used by ``tests/calibration/test_pnp_families.py`` and ``benchmarks/pnp_pairs.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]

#: Laser axes -> camera optical axes for a camera looking along the laser's x axis.
R_CAMERA_LASER_NOMINAL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


@dataclass(frozen=True)
class PairSet:
    """A simulated pair set with its truth.

    Attributes:
        p_laser: (N, 3) laser points, metres (z = 0). uv: (N, 2) undistorted pixels (clicked).
        camera: the pinhole camera (no distortion). T_camera_laser: the true transform.
        outlier: (N,) mask of the gross mistakes.
    """

    p_laser: Array
    uv: Array
    camera: CameraModel
    T_camera_laser: RigidTransform
    outlier: npt.NDArray[np.bool_]


def pair_set(
    *,
    width: int = 640,
    height: int = 480,
    hfov_deg: float = 60.0,
    n: int = 24,
    rows: int = 3,
    ranges_m: tuple[float, float] = (1.5, 6.0),
    height_m: float = 0.12,
    noise_rms_px: float = 3.0,
    integer_clicks: bool = True,
    outlier_fraction: float = 0.0,
    tilt_deg: float = 3.0,
    heavy_tails: bool = False,
    seed: int = 0,
) -> PairSet:
    """One pair set (module docstring). Points whose pixel falls outside the image are drawn again."""
    rng = np.random.default_rng(seed)
    fx = width / (2.0 * math.tan(math.radians(hfov_deg) / 2.0))
    K = np.array(
        [[fx, 0.0, (width - 1) / 2.0 + rng.uniform(-5, 5)], [0.0, fx, (height - 1) / 2.0], [0, 0, 1]]
    )
    K[1, 2] += rng.uniform(-5, 5)
    camera = CameraModel(width, height, K)
    tilt = Rotation.from_euler("xyz", rng.uniform(-tilt_deg, tilt_deg, 3), degrees=True).as_matrix()
    R = tilt @ R_CAMERA_LASER_NOMINAL
    centre = np.array([rng.uniform(-0.05, 0.1), rng.uniform(-0.1, 0.1), height_m])
    T = RigidTransform(R, -R @ centre)
    row_ranges = np.linspace(ranges_m[0], ranges_m[1], rows) * rng.uniform(0.9, 1.1, rows)
    half = math.radians(hfov_deg) / 2.0
    P: list[Array] = []
    UV: list[Array] = []
    k = 0
    while len(P) < n and k < 100 * n:
        r = row_ranges[k % rows] * rng.uniform(0.97, 1.03)
        b = rng.uniform(-0.9 * half, 0.9 * half)
        p = np.array([r * math.cos(b), r * math.sin(b), 0.0])
        uv, _ = camera.project(T.apply(p[None]))
        k += 1
        if camera.in_image(uv, margin=2.0)[0]:
            P.append(p)
            UV.append(uv[0])
    p_laser = np.asarray(P)
    uv_true = np.asarray(UV)
    if heavy_tails:  # Student t with 4 degrees of freedom (variance 2), scaled to the same RMS
        uv = uv_true + rng.standard_t(4, uv_true.shape) * noise_rms_px / 2.0
    else:
        uv = uv_true + rng.normal(0.0, noise_rms_px / math.sqrt(2.0), uv_true.shape)
    outlier = np.zeros(len(P), dtype=np.bool_)
    n_out = round(outlier_fraction * len(P))
    if n_out:
        idx = rng.choice(len(P), size=n_out, replace=False)
        outlier[idx] = True
        for i in idx:
            if rng.random() < 0.5:  # the pixel of another point of the set (a mismatched pair)
                j = int(rng.integers(len(P)))
                while np.linalg.norm(uv_true[j] - uv_true[i]) < 20 * max(noise_rms_px, 1.0):
                    j = int(rng.integers(len(P)))
                uv[i] = uv_true[j]
            else:  # a slip of the mouse
                a = rng.uniform(0, 2 * math.pi)
                uv[i] = uv_true[i] + rng.uniform(20, 60) * max(noise_rms_px, 1.0) * np.array(
                    [math.cos(a), math.sin(a)]
                )
    if integer_clicks:
        uv = np.round(uv)
    return PairSet(p_laser, np.asarray(uv, dtype=np.float64), camera, T, outlier)
