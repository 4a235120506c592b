"""Property tests: CameraInfo messages as drivers publish them — uncalibrated (K all zero), unknown
distortion names, wrong array lengths, NaN, zero or huge sizes — turned into a CameraModel: either a valid
camera or the documented CameraModelError. Simulated messages (built here)."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from robust_common import PROPERTY, all_finite, assert_one_line

from lasertherm.errors import LaserthermError
from lasertherm.geometry.camera import camera_from_camera_info


def _info(**over: Any) -> SimpleNamespace:
    msg = SimpleNamespace(
        header=SimpleNamespace(frame_id="thermal"),
        width=382,
        height=288,
        distortion_model="plumb_bob",
        d=[-0.2, 0.1, 0.0, 0.0, 0.0],
        k=[300.0, 0.0, 190.0, 0.0, 300.0, 144.0, 0.0, 0.0, 1.0],
        r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p=[300.0, 0.0, 190.0, 0.0, 0.0, 300.0, 144.0, 0.0, 0.0, 0.0, 1.0, 0.0],
    )
    for key, value in over.items():
        setattr(msg, key, value)
    return msg


FIELD_VALUES: dict[str, list[Any]] = {
    "width": [0, -1, 1, 10**7, 382],
    "height": [0, -5, 1, 288],
    "distortion_model": ["", "plumb_bob", "fisheye", "equidistant", "rational_polynomial", "PLUMB_BOB"],
    "d": [[], [0.0] * 5, [0.0] * 8, [0.1] * 14, [math.nan] * 5, [1e308] * 5],
    "k": [
        [0.0] * 9,
        [300.0, 0, 190, 0, 300, 144, 0, 0, 1],
        [math.nan] * 9,
        [1.0] * 8,
        [300.0, 0, 1e9, 0, 300, 144, 0, 0, 1],
    ],
    "r": [[0.0] * 9, [1.0, 0, 0, 0, 1, 0, 0, 0, 1], [1.0] * 4],
    "p": [[0.0] * 12, [1.0] * 11],
}


@PROPERTY
@given(st.fixed_dictionaries({k: st.sampled_from(v) for k, v in FIELD_VALUES.items()}))
def test_camera_info_gives_a_camera_or_camera_model_error(fields: dict[str, Any]) -> None:
    try:
        cam = camera_from_camera_info(_info(**fields))
    except LaserthermError as err:
        assert_one_line(err)
        return
    assert cam.width > 0 and cam.height > 0
    assert all_finite(cam.K, cam.D, cam.R_rect, cam.P)


def test_uncalibrated_camera_info_is_refused() -> None:
    """Drivers publish K = 0 when the camera was never calibrated."""
    with pytest.raises(LaserthermError, match="focal"):
        camera_from_camera_info(_info(k=[0.0] * 9, p=[0.0] * 12, d=[]))


def test_camera_info_roundtrip_values() -> None:
    cam = camera_from_camera_info(_info())
    assert cam.size == (382, 288)
    assert np.array_equal(cam.K, np.array([[300.0, 0, 190], [0, 300, 144], [0, 0, 1]]))


def test_every_single_field_value() -> None:
    failures = []
    for key, values in FIELD_VALUES.items():
        for value in [*values, None, "x", [[1.0]]]:
            try:
                camera_from_camera_info(_info(**{key: value}))
            except LaserthermError:
                pass
            except Exception as err:  # collect every undocumented exception
                failures.append(f"{key}={str(value)[:30]}: {type(err).__name__}: {err}")
    assert not failures, "\n".join(failures)
