"""Read and write the ROS ``camera_calibration`` YAML (the file camera drivers load)."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from lasertherm.errors import CameraModelError, InputError
from lasertherm.geometry.camera import N_COEFFS, CameraModel
from lasertherm.io.files import dump_yaml, load_yaml, write_text_atomic


def _matrix_entry(data: dict[str, Any], key: str, rows: int, cols: int, path: str) -> np.ndarray:
    entry = data.get(key)
    if entry is None:
        raise CameraModelError(f"camera file {path!r} lacks {key!r}; is it a ROS camera_calibration YAML?")
    if isinstance(entry, dict):
        values = entry.get("data")
        r, c = entry.get("rows", rows), entry.get("cols", cols)
    else:
        values, r, c = entry, rows, cols
    if not isinstance(values, list) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in values
    ):
        raise CameraModelError(f"camera file {path!r}: {key}.data must be a list of numbers")
    try:
        arr = np.asarray(values, dtype=np.float64)
    except OverflowError as err:
        raise CameraModelError(f"camera file {path!r}: {key}.data holds a number too large") from err
    if key == "distortion_coefficients":
        return arr
    if (r, c) != (rows, cols) or len(values) != rows * cols:
        raise CameraModelError(f"camera file {path!r}: {key} must be {rows}x{cols} ({rows * cols} numbers)")
    return arr.reshape(rows, cols)


def camera_from_dict(data: dict[str, Any], path: str = "<dict>") -> CameraModel:
    """Build a camera from the parsed YAML mapping; raises :class:`CameraModelError` on any problem."""
    for key in ("image_width", "image_height"):
        value = data.get(key)
        if value is None:
            raise CameraModelError(f"camera file {path!r} lacks {key!r}")
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not 1 <= value <= 1_000_000
            or int(value) != value
        ):
            raise CameraModelError(
                f"camera file {path!r}: {key} must be a positive integer (pixels), got {value!r}"
            )
    K = _matrix_entry(data, "camera_matrix", 3, 3, path)
    model = data.get("distortion_model", "plumb_bob")
    if model not in (N_COEFFS if isinstance(model, str) else ()):
        raise CameraModelError(
            f"camera file {path!r}: unknown distortion_model {model!r}; use one of {sorted(N_COEFFS)}"
        )
    D = _matrix_entry(data, "distortion_coefficients", 1, N_COEFFS[model], path)
    R = _matrix_entry(data, "rectification_matrix", 3, 3, path) if "rectification_matrix" in data else None
    P = _matrix_entry(data, "projection_matrix", 3, 4, path) if "projection_matrix" in data else None
    name = data.get("camera_name", "camera")
    return CameraModel(int(data["image_width"]), int(data["image_height"]), K, model, D, str(name), R, P)


def load_camera_yaml(path: str | os.PathLike[str]) -> CameraModel:
    """Load a ROS camera_calibration YAML file."""
    p = str(path)
    try:
        return camera_from_dict(load_yaml(p, "camera file"), p)
    except CameraModelError:
        raise
    except InputError:
        raise


def camera_to_dict(camera: CameraModel) -> dict[str, Any]:
    """The ROS camera_calibration mapping of a camera (exact float round trip through YAML)."""
    assert camera.R_rect is not None
    assert camera.P is not None

    def mat(a: np.ndarray) -> dict[str, Any]:
        rows, cols = (1, a.size) if a.ndim == 1 else a.shape
        return {"rows": int(rows), "cols": int(cols), "data": [float(v) for v in np.ravel(a)]}

    return {
        "image_width": camera.width,
        "image_height": camera.height,
        "camera_name": camera.name,
        "camera_matrix": mat(camera.K),
        "distortion_model": camera.distortion_model,
        "distortion_coefficients": mat(camera.D),
        "rectification_matrix": mat(camera.R_rect),
        "projection_matrix": mat(camera.P),
    }


def save_camera_yaml(camera: CameraModel, path: str | os.PathLike[str], comment: str | None = None) -> None:
    """Write the camera as ROS camera_calibration YAML, atomically."""
    text = dump_yaml(camera_to_dict(camera))
    if comment:
        text = "".join(f"# {line}\n" for line in comment.splitlines()) + text
    write_text_atomic(path, text)
