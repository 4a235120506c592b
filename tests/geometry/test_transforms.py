"""RigidTransform: conversions and algebra (synthetic data)."""

from __future__ import annotations

import warnings

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lasertherm.errors import InputError
from lasertherm.geometry.transforms import RigidTransform, is_rotation

angles = st.floats(-3.0, 3.0, allow_nan=False)
coords = st.floats(-5.0, 5.0, allow_nan=False)


def _transform(r: tuple[float, float, float], t: tuple[float, float, float]) -> RigidTransform:
    return RigidTransform.from_rvec_tvec(np.array(r) * 0.9, np.array(t))


@settings(max_examples=60, deadline=None)
@given(st.tuples(angles, angles, angles), st.tuples(coords, coords, coords))
def test_representations_round_trip(r: tuple[float, float, float], t: tuple[float, float, float]) -> None:
    T = _transform(r, t)
    rvec, tvec = T.as_rvec_tvec()
    assert np.allclose(RigidTransform.from_rvec_tvec(rvec, tvec).matrix, T.matrix, atol=1e-10)
    assert np.allclose(RigidTransform.from_quaternion(T.as_quaternion(), T.t).matrix, T.matrix, atol=1e-10)
    xyz, rpy = T.as_xyz_rpy()
    assert np.allclose(RigidTransform.from_xyz_rpy(xyz, rpy).matrix, T.matrix, atol=1e-9)
    assert np.allclose(RigidTransform.from_matrix(T.matrix).matrix, T.matrix)
    assert T.as_quaternion()[3] >= 0


@settings(max_examples=40, deadline=None)
@given(st.tuples(angles, angles, angles), st.tuples(coords, coords, coords))
def test_inverse_and_compose(r: tuple[float, float, float], t: tuple[float, float, float]) -> None:
    T_a_b = _transform(r, t)
    T_b_c = _transform((0.1, -0.2, 0.3), (1.0, 2.0, -0.5))
    p_c = np.array([[0.3, -1.2, 2.0], [1.0, 0.0, 0.0]])
    assert np.allclose((T_a_b @ T_b_c).apply(p_c), T_a_b.apply(T_b_c.apply(p_c)))
    assert np.allclose((T_a_b.inverse() @ T_a_b).matrix, np.eye(4), atol=1e-12)


def test_rvec_matches_opencv_rodrigues() -> None:
    rvec = np.array([0.3, -0.5, 1.1])
    T = RigidTransform.from_rvec_tvec(rvec, [0, 0, 0])
    R_cv, _ = cv2.Rodrigues(rvec)
    assert np.allclose(T.R, R_cv, atol=1e-12)


def test_rpy_convention_is_fixed_axes_zyx() -> None:
    # yaw 90 deg about z: x axis maps to y
    T = RigidTransform.from_xyz_rpy([0, 0, 0], [0, 0, np.pi / 2])
    assert np.allclose(T.apply([1.0, 0, 0]), [0, 1, 0])
    roll, pitch, yaw = 0.1, 0.2, 0.3
    Rx = np.array([[1, 0, 0], [0, np.cos(roll), -np.sin(roll)], [0, np.sin(roll), np.cos(roll)]])
    Ry = np.array([[np.cos(pitch), 0, np.sin(pitch)], [0, 1, 0], [-np.sin(pitch), 0, np.cos(pitch)]])
    Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    T = RigidTransform.from_xyz_rpy([0, 0, 0], [roll, pitch, yaw])
    assert np.allclose(T.R, Rz @ Ry @ Rx)


def test_reflection_and_bad_matrix_rejected() -> None:
    with pytest.raises(InputError, match="det"):
        RigidTransform(np.diag([1.0, 1.0, -1.0]), np.zeros(3))
    with pytest.raises(InputError, match="last row"):
        RigidTransform.from_matrix([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]])
    with pytest.raises(InputError, match="shape"):
        RigidTransform.from_matrix(np.eye(3))
    with pytest.raises(InputError, match="NaN"):
        RigidTransform(np.eye(3), [np.nan, 0, 0])


def test_error_metrics() -> None:
    a = RigidTransform.identity()
    b = RigidTransform.from_rvec_tvec([0, 0, np.deg2rad(2.0)], [0.003, 0.004, 0])
    assert a.rotation_angle_to(b) == pytest.approx(np.deg2rad(2.0))
    assert a.translation_distance_to(b) == pytest.approx(0.005)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 3e-9, 1e-7, 1e-3, 0.5, 2.0, np.pi - 1e-3, np.pi - 1e-9, np.pi])
def test_rotation_angle_is_accurate_at_every_angle(angle: float) -> None:
    """The angle between two poses about a skew axis, from tiny (where arccos of the cosine alone reads
    ≈ 2e-8 for anything below it) to a half turn; either way round."""
    axis = np.array([0.3, -0.5, 0.81])
    axis /= np.linalg.norm(axis)
    a = RigidTransform.from_rvec_tvec([0.4, -1.1, 0.7], [1.0, 2.0, 3.0])
    b = a @ RigidTransform.from_rvec_tvec(angle * axis, [0.0, 0.0, 0.0])
    assert a.rotation_angle_to(b) == pytest.approx(angle, rel=1e-6, abs=1e-15)
    assert b.rotation_angle_to(a) == pytest.approx(angle, rel=1e-6, abs=1e-15)


def test_is_rotation_of_huge_entries_is_false_without_a_warning() -> None:
    """A mutated extrinsics file with entries near 1e300 (tests/robustness/test_property_yaml.py) is no
    rotation; ``Rᵀ R`` overflows, and numpy's overflow warning was printed to the user before the error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not is_rotation(np.full((3, 3), 1e300))
        assert is_rotation(np.eye(3))
