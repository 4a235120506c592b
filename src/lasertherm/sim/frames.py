"""Sensor outputs from noiseless renders: thermal frames (blur, NETD, mono16), NoIR images (laser stripe)."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import Image, ThermalEncoding, ThermalFrame
from lasertherm.sim.render import BeamCast, project_cv
from lasertherm.sim.rig import LaserSpec, NoirSpec, ThermalSpec

Array = npt.NDArray[np.float64]


def quantize_mono16(temperature_c: npt.ArrayLike, encoding: ThermalEncoding | None = None) -> Array:
    """Temperatures as they come back from the mono16 encoding (0.1 K steps for Optris)."""
    enc = encoding or ThermalEncoding()
    return np.asarray(enc.decode(enc.encode(temperature_c)), dtype=np.float64)


def thermal_frame(
    temperature_c: Array,
    spec: ThermalSpec,
    rng: np.random.Generator,
    stamp_ns: int,
    frame_id: str = "thermal_optical_frame",
) -> ThermalFrame:
    """Optics and sensor: Gaussian blur (``spec.blur_sigma_px``), NETD noise (Gaussian, ``spec.netd_k``),
    quantised to the mono16 encoding (°C = raw / 10 − 100)."""
    img = np.asarray(temperature_c, dtype=np.float64)
    if spec.blur_sigma_px > 0:
        img = np.asarray(
            cv2.GaussianBlur(img, (0, 0), spec.blur_sigma_px, borderType=cv2.BORDER_REPLICATE), np.float64
        )
    img = img + rng.normal(0.0, spec.netd_k, img.shape)
    return ThermalFrame(int(stamp_ns), quantize_mono16(img).astype(np.float32), frame_id)


def laser_spots_laser(geom: BeamCast, spec: LaserSpec) -> tuple[Array, npt.NDArray[np.bool_]]:
    """(N, 3) true laser spot positions (noiseless centre ranges) in the laser frame and their validity."""
    a = spec.angles()
    ok = np.isfinite(geom.center_range)
    r = np.where(ok, geom.center_range, 0.0)
    return np.stack([r * np.cos(a), r * np.sin(a), np.zeros_like(r)], axis=1), ok


def noir_frame(
    ambient: Array,
    camera: CameraModel,
    spec: NoirSpec,
    rng: np.random.Generator,
    stamp_ns: int,
    spots_noir: Array,
    spot_weights: Array,
    frame_id: str = "noir_optical_frame",
) -> Image:
    """A NoIR image in the dark: the faintly lit scene (``ambient``, DN) with the laser stripe, mono8.

    Args:
        ambient: (h, w) rendered brightness of the scene, DN.
        spots_noir: (N, 3) laser spots visible from the NoIR centre, NoIR optical frame.
        spot_weights: (N,) stripe brightness weights (laser reflectivity).
    The spots are splatted bilinearly at their projected (cv2.projectPoints) positions and blurred with a
    Gaussian of ``spec.stripe_sigma_px``: a broad bright stripe."""
    h, w = camera.height, camera.width
    img = np.asarray(ambient, dtype=np.float64)
    if spec.blur_sigma_px > 0:
        img = np.asarray(
            cv2.GaussianBlur(img, (0, 0), spec.blur_sigma_px, borderType=cv2.BORDER_REPLICATE), np.float64
        )
    acc = np.zeros((h + 2, w + 2))
    front = spots_noir[:, 2] > 1e-3
    if np.any(front):
        uv = project_cv(camera, spots_noir[front])
        wts = spot_weights[front]
        inside = (uv[:, 0] > -1) & (uv[:, 0] < w) & (uv[:, 1] > -1) & (uv[:, 1] < h)
        uv, wts = uv[inside] + 1.0, wts[inside]
        iu, iv = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
        fu, fv = uv[:, 0] - iu, uv[:, 1] - iv
        for du, dv, ww in (
            (0, 0, (1 - fu) * (1 - fv)),
            (1, 0, fu * (1 - fv)),
            (0, 1, (1 - fu) * fv),
            (1, 1, fu * fv),
        ):
            np.add.at(acc, (np.clip(iv + dv, 0, h + 1), np.clip(iu + du, 0, w + 1)), wts * ww)
    stripe = cv2.GaussianBlur(acc, (0, 0), spec.stripe_sigma_px)[1:-1, 1:-1] * spec.stripe_gain
    img = img + stripe + rng.normal(0.0, spec.noise_dn, img.shape)
    return Image(int(stamp_ns), np.clip(np.rint(img), 0, 255).astype(np.uint8), "mono8", frame_id)


def stripe_spots(
    geom: BeamCast,
    spec: LaserSpec,
    T_noir_laser: RigidTransform,
    visible_from_noir: npt.NDArray[np.bool_],
    reflectivity: Array,
) -> tuple[Array, Array]:
    """The laser spots (NoIR frame) the NoIR camera sees and their brightness weights."""
    p_laser, ok = laser_spots_laser(geom, spec)
    keep = ok & visible_from_noir
    refl = reflectivity[np.clip(geom.material, 0, None)]
    return T_noir_laser.apply(p_laser[keep]), refl[keep]
