"""Step 1 of the NoIR method: the laser's scan line in a NoIR image as a bright ridge.

:func:`equalize` (CLAHE, 8 bit), :func:`ridge_strength` (scale-normalised Hessian ridge strength
``max_σ σ² max(0, −λ_min(H_σ))`` and its arg-max scale, (H, W) each), :func:`find_ridge_points` (column-wise
maxima with a parabolic sub-pixel peak: :class:`RidgePoints`, distorted pixels ``uv`` (N, 2)) and, for step
2, :func:`line_mask` / :func:`paint_out_line` (the line painted out with ``cv2.inpaint`` so that the outline
detector does not see it).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from scipy import ndimage

from lasertherm.calibration.noir.config import NoirConfig

Array = npt.NDArray[np.float64]


def equalize(gray: npt.ArrayLike, config: NoirConfig | None = None) -> npt.NDArray[np.uint8]:
    """CLAHE-equalised 8-bit copy of a gray image (uint8 or uint16 / float, rescaled to 0..255 first)."""
    cfg = config or NoirConfig()
    g = np.asarray(gray)
    if g.dtype != np.uint8:
        f = np.asarray(g, dtype=np.float64)
        lo, hi = float(np.nanmin(f)), float(np.nanmax(f))
        g = np.clip(np.rint((f - lo) / max(hi - lo, 1e-9) * 255.0), 0, 255).astype(np.uint8)
    clahe = cv2.createCLAHE(clipLimit=cfg.clahe_clip, tileGridSize=(cfg.clahe_tile, cfg.clahe_tile))
    return np.asarray(clahe.apply(g), dtype=np.uint8)


@dataclass(frozen=True)
class RidgePoints:
    """Ridge (scan line) points of an image.

    Attributes:
        uv: (N, 2) sub-pixel positions, distorted pixels.
        strength: (N,) scale-normalised ridge strength.
        scale: (N,) the Gaussian scale (px) at which the strength peaked (≈ the stripe's width).
    """

    uv: Array
    strength: Array
    scale: Array


def ridge_strength(image: npt.ArrayLike, scales: Sequence[float]) -> tuple[Array, Array]:
    """Scale-normalised bright-ridge strength ``max_σ σ² max(0, −λ_min)`` and the arg-max scale, (H, W) each.

    ``λ_min`` is the smaller eigenvalue of the Hessian of the image smoothed with a Gaussian of σ."""
    img = np.asarray(image, dtype=np.float64)
    best = np.zeros_like(img)
    best_s = np.zeros_like(img)
    for s in scales:
        ixx = ndimage.gaussian_filter(img, s, order=(0, 2))
        iyy = ndimage.gaussian_filter(img, s, order=(2, 0))
        ixy = ndimage.gaussian_filter(img, s, order=(1, 1))
        lam = (ixx + iyy) / 2.0 - np.sqrt(((ixx - iyy) / 2.0) ** 2 + ixy**2)
        r = s * s * np.maximum(-lam, 0.0)
        upd = r > best
        best = np.where(upd, r, best)
        best_s = np.where(upd, s, best_s)
    return best, best_s


def find_ridge_points(
    image: npt.ArrayLike, config: NoirConfig | None = None, mask: npt.ArrayLike | None = None
) -> RidgePoints:
    """Scan-line points: per column, the local maxima (along v) of the ridge strength above the threshold.

    The threshold is ``ridge_rel`` times the median of the per-column maxima that belong to the stripe (the
    upper half of them), so it adapts to the stripe's brightness; ``mask`` (H, W) limits the search."""
    cfg = config or NoirConfig()
    R, S = ridge_strength(image, cfg.ridge_scales)
    if mask is not None:
        R = np.where(np.asarray(mask, dtype=bool), R, 0.0)
    colmax = R.max(axis=0)
    pos = colmax[colmax > 0]
    if pos.size == 0:
        return RidgePoints(np.zeros((0, 2)), np.zeros(0), np.zeros(0))
    typical = float(np.median(pos[pos >= np.median(pos)]))
    thr = cfg.ridge_rel * typical
    up = np.zeros_like(R)
    dn = np.zeros_like(R)
    up[1:] = R[:-1]
    dn[:-1] = R[1:]
    peak = (thr < R) & (up <= R) & (dn < R)
    peak[0] = False
    peak[-1] = False
    vs, us = np.nonzero(peak)
    # a line is darker on both sides; a step edge (a plate's border) also has a ridge response, but on one
    # side it stays bright: keep peaks whose smaller side drop is at least ``ridge_symmetry`` of the larger
    img = np.asarray(ndimage.gaussian_filter(np.asarray(image, dtype=np.float64), 1.0), dtype=np.float64)
    k = np.ceil(2.0 * S[vs, us] + 1.0).astype(np.int64)
    h = img.shape[0]
    top = img[np.clip(vs - k, 0, h - 1), us]
    bot = img[np.clip(vs + k, 0, h - 1), us]
    mid = img[vs, us]
    d_lo = np.minimum(mid - top, mid - bot)
    d_hi = np.maximum(mid - top, mid - bot)
    sym = (d_lo > 0) & (d_lo >= cfg.ridge_symmetry * d_hi)
    vs, us = vs[sym], us[sym]
    # a line runs on: keep peaks in chains (8-connected) spanning at least ``ridge_min_run`` columns —
    # drops the isolated responses of the plates' corner tips and of noise
    chain = np.zeros(R.shape, np.uint8)
    chain[vs, us] = 1
    _, lab, stats, _ = cv2.connectedComponentsWithStats(chain, connectivity=8)
    long_enough = stats[:, cv2.CC_STAT_WIDTH] >= cfg.ridge_min_run
    keep = long_enough[lab[vs, us]]
    vs, us = vs[keep], us[keep]
    r0, r1, r2 = R[vs - 1, us], R[vs, us], R[vs + 1, us]
    den = r0 - 2 * r1 + r2
    off = np.where(np.abs(den) > 1e-12, 0.5 * (r0 - r2) / np.where(np.abs(den) > 1e-12, den, 1.0), 0.0)
    off = np.clip(off, -0.5, 0.5)
    uv = np.stack([us.astype(np.float64), vs + off], axis=1)
    return RidgePoints(uv, r1.astype(np.float64), S[vs, us].astype(np.float64))


def line_mask(ridge: RidgePoints, shape: tuple[int, int], config: NoirConfig | None = None) -> Array:
    """(H, W) uint8 mask (255 = scan line) of discs of half-width ``mask_sigmas · scale + mask_extra_px``."""
    cfg = config or NoirConfig()
    m = np.zeros(shape, dtype=np.uint8)
    for (u, v), s in zip(ridge.uv, ridge.scale, strict=True):
        rad = int(np.ceil(cfg.mask_sigmas * s + cfg.mask_extra_px))
        cv2.circle(m, (round(u), round(v)), rad, 255, -1)
    return m  # type: ignore[return-value]


def paint_out_line(gray: npt.ArrayLike, mask: npt.ArrayLike, radius: int = 5) -> npt.NDArray[np.uint8]:
    """The image with the masked scan line inpainted (``cv2.inpaint``, Telea), uint8."""
    g = np.asarray(gray)
    if g.dtype != np.uint8:
        g = np.clip(np.rint(np.asarray(g, dtype=np.float64)), 0, 255).astype(np.uint8)
    return np.asarray(cv2.inpaint(g, np.asarray(mask, dtype=np.uint8), radius, cv2.INPAINT_TELEA), np.uint8)
