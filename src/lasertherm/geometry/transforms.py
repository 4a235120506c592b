"""Rigid transforms in 3D.

A :class:`RigidTransform` named ``T_to_from`` maps points in frame ``from`` into frame ``to``:
``p_to = T_to_from @ p_from`` (docs/conventions.md). It converts to and from the OpenCV Rodrigues
``rvec``/``tvec``, the ROS quaternion ``(x, y, z, w)`` and URDF ``xyz``/``rpy``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

Array = npt.NDArray[np.float64]


def _rotation() -> type[Rotation]:
    """SciPy's ``Rotation``, imported on first use: a command that never converts a rotation (``lasertherm
    fuse`` reads ``T_camera_laser`` as a matrix) does not pay for ``scipy.spatial``'s import."""
    from scipy.spatial.transform import Rotation

    rotation: type[Rotation] = Rotation
    return rotation


def _as_float_array(value: Any, shape: tuple[int, ...], name: str) -> Array:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f"{name} must be numeric with shape {shape}") from err
    if arr.shape != shape:
        raise InputError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contains NaN or Inf")
    return arr


def is_rotation(R: Array, tol: float = 1e-6) -> bool:
    """True if ``R`` (3×3) is orthonormal with ``det(R) = +1`` within ``tol`` (False, without numpy's overflow
    warning, for entries so large that ``Rᵀ R`` overflows)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return bool(
            R.shape == (3, 3)
            and np.allclose(R.T @ R, np.eye(3), atol=tol)
            and abs(float(np.linalg.det(R)) - 1.0) < tol
        )


@dataclass(frozen=True)
class RigidTransform:
    """A proper rigid transform ``p_to = R @ p_from + t``.

    Attributes:
        R: (3, 3) rotation matrix, orthonormal, ``det = +1``.
        t: (3,) translation in metres.
    """

    R: Array
    t: Array

    def __post_init__(self) -> None:
        R = _as_float_array(self.R, (3, 3), "rotation matrix")
        t = _as_float_array(self.t, (3,), "translation")
        if not is_rotation(R, tol=1e-5):
            raise InputError(
                "rotation matrix is not orthonormal with det +1 (a reflection or a non-rigid matrix); "
                "check the transform's source"
            )
        # Re-orthonormalise tiny numerical drift so that compositions stay proper.
        U, _, Vt = np.linalg.svd(R)
        R = U @ Vt
        R.setflags(write=False)
        t = t.copy()
        t.setflags(write=False)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", t)

    # ---- constructors -------------------------------------------------------------------------------
    @classmethod
    def identity(cls) -> RigidTransform:
        return cls(np.eye(3), np.zeros(3))

    @classmethod
    def from_matrix(cls, T: Any) -> RigidTransform:
        """From a 4×4 homogeneous matrix (nested lists or array); the last row must be ``0 0 0 1``."""
        M = _as_float_array(T, (4, 4), "4x4 transform")
        if not np.allclose(M[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
            raise InputError("the last row of a 4x4 rigid transform must be [0, 0, 0, 1]")
        return cls(M[:3, :3], M[:3, 3])

    @classmethod
    def from_rvec_tvec(cls, rvec: Any, tvec: Any) -> RigidTransform:
        """From OpenCV's Rodrigues vector and translation: ``p_to = R(rvec) p_from + tvec``."""
        r = _as_float_array(np.ravel(np.asarray(rvec, dtype=np.float64)), (3,), "rvec")
        t = _as_float_array(np.ravel(np.asarray(tvec, dtype=np.float64)), (3,), "tvec")
        return cls(_rotation().from_rotvec(r).as_matrix(), t)

    @classmethod
    def from_quaternion(cls, q_xyzw: Any, t: Any) -> RigidTransform:
        """From a ROS-order quaternion ``(x, y, z, w)`` (normalised here) and a translation."""
        q = _as_float_array(q_xyzw, (4,), "quaternion")
        n = float(np.linalg.norm(q))
        if n < 1e-12:
            raise InputError("quaternion has zero norm")
        return cls(_rotation().from_quat(q / n).as_matrix(), t)

    @classmethod
    def from_xyz_rpy(cls, xyz: Any, rpy: Any) -> RigidTransform:
        """From URDF ``xyz`` and ``rpy`` (fixed axes: ``R = Rz(yaw) Ry(pitch) Rx(roll)``)."""
        rpy_arr = _as_float_array(rpy, (3,), "rpy")
        return cls(_rotation().from_euler("xyz", rpy_arr).as_matrix(), xyz)

    # ---- conversions --------------------------------------------------------------------------------
    @property
    def matrix(self) -> Array:
        """The 4×4 homogeneous matrix."""
        M = np.eye(4)
        M[:3, :3] = self.R
        M[:3, 3] = self.t
        return M

    def as_rvec_tvec(self) -> tuple[Array, Array]:
        """OpenCV ``(rvec, tvec)``, each shape (3,)."""
        return _rotation().from_matrix(self.R).as_rotvec(), self.t.copy()

    def as_quaternion(self) -> Array:
        """ROS-order quaternion ``(x, y, z, w)`` with ``w >= 0``."""
        q = _rotation().from_matrix(self.R).as_quat()
        return np.asarray(-q if q[3] < 0 else q, dtype=np.float64)

    def as_xyz_rpy(self) -> tuple[Array, Array]:
        """URDF ``(xyz, rpy)`` of the *from* frame in the *to* frame (fixed axes x, y, z)."""
        return self.t.copy(), _rotation().from_matrix(self.R).as_euler("xyz")

    # ---- algebra ------------------------------------------------------------------------------------
    def inverse(self) -> RigidTransform:
        """``T_from_to`` from ``T_to_from``."""
        return RigidTransform(self.R.T, -self.R.T @ self.t)

    def __matmul__(self, other: RigidTransform) -> RigidTransform:
        """Compose: ``T_a_c = T_a_b @ T_b_c``."""
        if not isinstance(other, RigidTransform):
            return NotImplemented
        return RigidTransform(self.R @ other.R, self.R @ other.t + self.t)

    def apply(self, p_from: npt.ArrayLike) -> Array:
        """Map points: ``p_to = R p_from + t``. ``p_from`` has shape (3,) or (N, 3)."""
        p = np.asarray(p_from, dtype=np.float64)
        if p.shape[-1] != 3:
            raise InputError(f"points must have 3 coordinates in the last axis, got shape {p.shape}")
        return np.asarray(p @ self.R.T + self.t, dtype=np.float64)

    def rotation_angle_to(self, other: RigidTransform) -> float:
        """Angle (radians, 0..π) of the relative rotation ``dR = R_self^T R_other``:
        ``atan2(|vee(dR - dRᵀ)| / 2, (trace(dR) - 1) / 2)`` (sine and cosine of the angle), accurate at every
        angle; ``arccos`` of the cosine alone cannot tell angles below ≈ 2e-8 rad from 0 or from 2e-8."""
        dR = self.R.T @ other.R
        c = (np.trace(dR) - 1.0) / 2.0
        s = 0.5 * float(np.linalg.norm([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]))
        return float(np.arctan2(s, c))

    def translation_distance_to(self, other: RigidTransform) -> float:
        """Euclidean distance (metres) between the two translations."""
        return float(np.linalg.norm(self.t - other.t))
