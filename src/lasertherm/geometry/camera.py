"""Camera models: pinhole with OpenCV/ROS distortion: ``plumb_bob``, ``rational_polynomial``, ``equidistant``.

Frames and pixels follow docs/conventions.md: camera optical frame x right, y down, z forward; pixel (0, 0)
is the centre of the top-left pixel. Projection is implemented here in vectorised numpy (so that it is fast
for thousands of beams and differentiable by finite differences) and tested against ``cv2.projectPoints`` /
``cv2.fisheye.projectPoints``. Unprojection uses OpenCV's iterative undistortion.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.errors import CameraModelError

Array = npt.NDArray[np.float64]
DistortionModel = Literal["plumb_bob", "rational_polynomial", "equidistant"]

N_COEFFS: dict[str, int] = {"plumb_bob": 5, "rational_polynomial": 8, "equidistant": 4}


def _image_size(width: Any, height: Any) -> tuple[int, int]:
    """``(width, height)`` as positive ints; :class:`CameraModelError` otherwise."""
    if isinstance(width, bool) or isinstance(height, bool):
        raise CameraModelError("image_width and image_height must be integers")
    try:
        w, h = int(width), int(height)
    except (TypeError, ValueError) as err:
        raise CameraModelError("image_width and image_height must be integers") from err
    if w != width or h != height or w <= 0 or h <= 0:
        raise CameraModelError(f"image size must be positive integers, got {width}x{height}")
    return w, h


def _coefficients(D_in: Any, model: str) -> Array:
    """The model's distortion coefficients, zero-padded to its count (trailing zeros beyond it dropped)."""
    n = N_COEFFS[model]
    D = np.ravel(np.asarray(D_in, dtype=np.float64)) if np.size(D_in) else np.zeros(0)
    if D.size > n:
        if np.any(D[n:] != 0):
            raise CameraModelError(f"{model} takes {n} distortion coefficients, got {D.size}")
        D = D[:n]
    D = np.concatenate([D, np.zeros(n - D.size)])
    if not np.all(np.isfinite(D)):
        raise CameraModelError("distortion_coefficients contain NaN or Inf")
    return D


@dataclass(frozen=True)
class CameraModel:
    """A calibrated camera.

    Attributes:
        width, height: image size in pixels.
        K: (3, 3) camera matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` in pixels.
        distortion_model: ``plumb_bob`` ``[k1 k2 p1 p2 k3]``, ``rational_polynomial``
            ``[k1 k2 p1 p2 k3 k4 k5 k6]`` or ``equidistant`` ``[k1 k2 k3 k4]``.
        D: distortion coefficients, shape (n,) for the model's n (shorter vectors are zero-padded).
        name: camera name (ROS ``camera_name``).
        R_rect, P: ROS rectification (3, 3) and projection (3, 4) matrices; default identity and ``[K | 0]``.
    """

    width: int
    height: int
    K: Array
    distortion_model: DistortionModel = "plumb_bob"
    D: Array = field(default_factory=lambda: np.zeros(5))
    name: str = "camera"
    R_rect: Array | None = None
    P: Array | None = None

    def __post_init__(self) -> None:
        w, h = _image_size(self.width, self.height)
        if self.distortion_model not in N_COEFFS:
            raise CameraModelError(
                f"unknown distortion_model {self.distortion_model!r}; use one of {sorted(N_COEFFS)}"
            )
        K = _matrix(self.K, (3, 3), "camera_matrix")
        fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
        if not (fx > 0 and fy > 0):
            raise CameraModelError(f"focal lengths must be positive, got fx={fx}, fy={fy}")
        if not np.allclose(K[2], [0, 0, 1]) or K[1, 0] != 0 or K[0, 1] != 0:
            raise CameraModelError("camera_matrix must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]")
        if not (-w <= cx <= 2 * w and -h <= cy <= 2 * h):
            raise CameraModelError(f"principal point ({cx}, {cy}) is far outside the {w}x{h} image")
        D = _coefficients(self.D, self.distortion_model)
        R_rect = np.eye(3) if self.R_rect is None else _matrix(self.R_rect, (3, 3), "rectification_matrix")
        if self.P is None:
            P = np.zeros((3, 4))
            P[:, :3] = K
        else:
            P = _matrix(self.P, (3, 4), "projection_matrix")
        for arr in (K, D, R_rect, P):
            arr.setflags(write=False)
        object.__setattr__(self, "width", w)
        object.__setattr__(self, "height", h)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "D", D)
        object.__setattr__(self, "R_rect", R_rect)
        object.__setattr__(self, "P", P)

    # ---- convenience --------------------------------------------------------------------------------
    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)``."""
        return (self.width, self.height)

    @classmethod
    def from_fov(
        cls,
        width: int,
        height: int,
        hfov_rad: float,
        vfov_rad: float | None = None,
        D: npt.ArrayLike | None = None,
        distortion_model: DistortionModel = "plumb_bob",
        name: str = "camera",
    ) -> CameraModel:
        """Pinhole camera with the given field of view, principal point at the image centre.

        ``fx = (width / 2) / tan(hfov / 2)``; ``fy`` likewise from ``vfov`` (``fy = fx`` if omitted).
        """
        fx = (width / 2.0) / np.tan(hfov_rad / 2.0)
        fy = fx if vfov_rad is None else (height / 2.0) / np.tan(vfov_rad / 2.0)
        K = np.array([[fx, 0.0, (width - 1) / 2.0], [0.0, fy, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
        n = N_COEFFS[distortion_model]
        Dv = np.zeros(n) if D is None else np.asarray(D, dtype=np.float64)
        return cls(width, height, K, distortion_model, Dv, name)

    # ---- projection ---------------------------------------------------------------------------------
    def distort_normalized(self, xy: Array) -> Array:
        """Apply the distortion to normalised coordinates ``(X/Z, Y/Z)``, shape (N, 2) -> (N, 2)."""
        x, y = xy[:, 0], xy[:, 1]
        D = self.D
        if self.distortion_model == "equidistant":
            r = np.hypot(x, y)
            theta = np.arctan(r)
            t2 = theta * theta
            theta_d = theta * (1 + t2 * (D[0] + t2 * (D[1] + t2 * (D[2] + t2 * D[3]))))
            with np.errstate(invalid="ignore", divide="ignore"):
                scale = np.where(r > 1e-12, theta_d / np.where(r > 1e-12, r, 1.0), 1.0)
            return np.stack([x * scale, y * scale], axis=1)
        k1, k2, p1, p2, k3 = D[0], D[1], D[2], D[3], D[4]
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        if self.distortion_model == "rational_polynomial":
            k4, k5, k6 = D[5], D[6], D[7]
            radial = radial / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd, yd], axis=1)

    def project(self, p_camera: npt.ArrayLike) -> tuple[Array, npt.NDArray[np.bool_]]:
        """Project camera-frame points to pixels.

        Args:
            p_camera: (N, 3) points in the camera optical frame, metres.
        Returns:
            ``(uv, in_front)``: (N, 2) distorted pixel coordinates ``(u, v)`` (NaN where ``Z <= 0``) and the
            (N,) mask ``Z > 0``. Whether a pixel is inside the image is :meth:`in_image`.
        """
        p = np.asarray(p_camera, dtype=np.float64).reshape(-1, 3)
        z = p[:, 2]
        in_front = np.isfinite(z) & (z > 1e-9)
        with np.errstate(invalid="ignore", divide="ignore"):
            xy = p[:, :2] / np.where(in_front, z, np.nan)[:, None]
        xyd = self.distort_normalized(xy)
        uv = np.empty_like(xyd)
        uv[:, 0] = self.K[0, 0] * xyd[:, 0] + self.K[0, 1] * xyd[:, 1] + self.K[0, 2]
        uv[:, 1] = self.K[1, 1] * xyd[:, 1] + self.K[1, 2]
        return uv, in_front

    def in_image(self, uv: npt.ArrayLike, margin: float = 0.0) -> npt.NDArray[np.bool_]:
        """Mask of pixels inside the image: ``-0.5 + margin <= u <= width - 0.5 - margin`` (and v)."""
        a = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            return np.asarray(
                (a[:, 0] >= -0.5 + margin)
                & (a[:, 0] <= self.width - 0.5 - margin)
                & (a[:, 1] >= -0.5 + margin)
                & (a[:, 1] <= self.height - 0.5 - margin),
                dtype=np.bool_,
            )

    def undistort_pixels(self, uv: npt.ArrayLike) -> Array:
        """Normalised, undistorted coordinates ``(X/Z, Y/Z)`` of distorted pixels; (N, 2) -> (N, 2)."""
        pts = np.ascontiguousarray(
            np.asarray(uv, dtype=np.float64).reshape(-1, 1, 2)
        )  # OpenCV needs contiguous
        if pts.shape[0] == 0:
            return np.zeros((0, 2))
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
        if self.distortion_model == "equidistant":
            out = cv2.fisheye.undistortPoints(pts, self.K, self.D.reshape(1, 4), criteria=crit)
        elif hasattr(cv2, "undistortPointsIter"):  # OpenCV 4.x: the iteration criteria live here
            out = cv2.undistortPointsIter(pts, self.K, self.D, None, None, crit)
        else:  # OpenCV 5: undistortPoints takes them
            out = cv2.undistortPoints(pts, self.K, self.D, criteria=crit)
        return np.asarray(out, dtype=np.float64).reshape(-1, 2)

    def unproject(self, uv: npt.ArrayLike) -> Array:
        """Unit ray directions in the camera frame for distorted pixels; (N, 2) -> (N, 3)."""
        xy = self.undistort_pixels(uv)
        rays = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
        return np.asarray(rays / np.linalg.norm(rays, axis=1, keepdims=True), dtype=np.float64)

    def opencv_distortion(self) -> Array:
        """The coefficients in the shape OpenCV wants: (1, n)."""
        return self.D.reshape(1, -1).copy()

    def horizontal_fov(self) -> tuple[float, float]:
        """Angles ``atan(X/Z)`` (radians) of the image's left and right edge along the principal row.

        Returns ``(left, right)``; left is negative (x points right in the optical frame)."""
        uv = np.array([[-0.5, self.cy], [self.width - 0.5, self.cy]])
        xy = self.undistort_pixels(uv)
        return float(np.arctan(xy[0, 0])), float(np.arctan(xy[1, 0]))

    def vertical_fov(self) -> tuple[float, float]:
        """Elevation limits (radians, ``atan(Y/Z)``) of the top and bottom edge along the principal column."""
        uv = np.array([[self.cx, -0.5], [self.cx, self.height - 0.5]])
        xy = self.undistort_pixels(uv)
        return float(np.arctan(xy[0, 1])), float(np.arctan(xy[1, 1]))

    def with_size_check(self, width: int, height: int, source: str = "the images") -> CameraModel:
        """Return self if ``(width, height)`` matches, else raise a :class:`CameraModelError`."""
        if (width, height) != (self.width, self.height):
            raise CameraModelError(
                f"camera file is for {self.width}x{self.height} images but {source} are {width}x{height}; "
                "use the camera file that belongs to this camera"
            )
        return self


def _matrix(value: Any, shape: tuple[int, int], name: str) -> Array:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise CameraModelError(f"{name} must be a numeric {shape[0]}x{shape[1]} matrix") from err
    if arr.size == shape[0] * shape[1] and arr.shape != shape:
        arr = arr.reshape(shape)
    if arr.shape != shape:
        raise CameraModelError(f"{name} must be {shape[0]}x{shape[1]}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise CameraModelError(f"{name} contains NaN or Inf")
    return arr


def camera_from_camera_info(msg: Any) -> CameraModel:
    """Build a :class:`CameraModel` from a ``sensor_msgs/CameraInfo`` message (ROS 1 or ROS 2 field names)."""
    try:
        K = np.asarray(getattr(msg, "k", None) if hasattr(msg, "k") else msg.K, dtype=np.float64)
        D = np.asarray(getattr(msg, "d", None) if hasattr(msg, "d") else msg.D, dtype=np.float64)
        R = np.asarray(getattr(msg, "r", None) if hasattr(msg, "r") else msg.R, dtype=np.float64)
        P = np.asarray(getattr(msg, "p", None) if hasattr(msg, "p") else msg.P, dtype=np.float64)
        model = str(msg.distortion_model) or "plumb_bob"
        frame = str(msg.header.frame_id) or "camera"
        return CameraModel(
            int(msg.width),
            int(msg.height),
            K.reshape(3, 3),
            model,  # type: ignore[arg-type]
            D,
            frame,
            R.reshape(3, 3),
            P.reshape(3, 4),
        )
    except (AttributeError, ValueError, TypeError) as err:
        raise CameraModelError(f"not a usable CameraInfo message: {err}") from err
