"""The front door: the paper's whole job as Python functions that return result objects.

``import lasertherm as lt`` gives these names (docs/api.md):

- :func:`open_recording` — a bag of any kind (ROS 1 ``.bag``, ROS 2 folder, ``.db3``, ``.mcap``) as typed
  streams (:class:`Recording`: ``scans()``, ``thermal()``, ``images()``, ``camera_info()``);
- :func:`load_camera`, :func:`load_target`, :func:`load_extrinsics` — the YAML files the tools exchange;
- :func:`calibrate_intrinsics` -> :class:`IntrinsicsCalibration`, :func:`calibrate_extrinsics` ->
  :class:`ExtrinsicsCalibration` (``to_dict()``, ``save()``);
- :func:`fuse` — yields a :class:`~lasertherm.fusion.FusionResult` per fused frame; sinks
  (:class:`JsonlSink`, :class:`OverlaySink`, :class:`McapSink`) write them, :func:`fuse_to_files` is
  ``lasertherm fuse``;
- :func:`simulate_dataset` — simulated recordings with known truth, written as bags.

The CLI commands, the demo, the benchmarks and the ROS node call these. Layering: this package may use
every library layer (algorithms, io, report, sim) but never ``lasertherm.cli``.
"""

from __future__ import annotations

import importlib
import os
from typing import TYPE_CHECKING, Any

#: Public name -> the module of this package that defines it, imported on first access (PEP 562): a
#: command imports only what it runs (``lasertherm fuse`` never the calibrations' SciPy modules or the
#: simulator, ≈ 0.5 s of a start-up).
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(
        [
            "EXTRINSICS_METHODS",
            "ExtrinsicsCalibration",
            "ExtrinsicsInputs",
            "IntrinsicsCalibration",
            "calibrate_extrinsics",
            "calibrate_intrinsics",
            "read_extrinsics_inputs",
        ],
        "lasertherm.api.calibrations",
    ),
    **dict.fromkeys(["SimulateResult", "simulate_dataset"], "lasertherm.api.datasets"),
    **dict.fromkeys(
        ["FuseSummary", "FusionRun", "JsonlSink", "McapSink", "OverlaySink", "fuse", "fuse_to_files"],
        "lasertherm.api.fusion_run",
    ),
    **dict.fromkeys(["Recording", "open_recording"], "lasertherm.io.recording"),
}

if TYPE_CHECKING:
    from lasertherm.api.calibrations import (
        EXTRINSICS_METHODS,
        ExtrinsicsCalibration,
        ExtrinsicsInputs,
        IntrinsicsCalibration,
        calibrate_extrinsics,
        calibrate_intrinsics,
        read_extrinsics_inputs,
    )
    from lasertherm.api.datasets import SimulateResult, simulate_dataset
    from lasertherm.api.fusion_run import (
        FuseSummary,
        FusionRun,
        JsonlSink,
        McapSink,
        OverlaySink,
        fuse,
        fuse_to_files,
    )
    from lasertherm.calibration.target import Target
    from lasertherm.geometry.camera import CameraModel
    from lasertherm.geometry.transforms import RigidTransform
    from lasertherm.io.recording import Recording, open_recording

__all__ = [
    "EXTRINSICS_METHODS",
    "ExtrinsicsCalibration",
    "ExtrinsicsInputs",
    "FuseSummary",
    "FusionRun",
    "IntrinsicsCalibration",
    "JsonlSink",
    "McapSink",
    "OverlaySink",
    "Recording",
    "SimulateResult",
    "calibrate_extrinsics",
    "calibrate_intrinsics",
    "fuse",
    "fuse_to_files",
    "load_camera",
    "load_extrinsics",
    "load_target",
    "open_recording",
    "read_extrinsics_inputs",
    "simulate_dataset",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'lasertherm.api' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later accesses skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})


def load_camera(path: str | os.PathLike[str]) -> CameraModel:
    """A camera model from a ROS camera_calibration YAML (plumb_bob, rational_polynomial, equidistant)."""
    from lasertherm.io.camera_yaml import load_camera_yaml

    return load_camera_yaml(path)


def load_target(path: str | os.PathLike[str]) -> Target:
    """The calibration target from a target YAML (two triangles, any vertex order; docs/extrinsics.md)."""
    from lasertherm.io.target_yaml import load_target as _load_target

    return _load_target(path)


def load_extrinsics(path: str | os.PathLike[str]) -> RigidTransform:
    """``T_camera_laser`` from any YAML mapping with that key (what ``calibrate-extrinsics`` writes)."""
    from lasertherm.io.extrinsics_yaml import load_extrinsics as _load_extrinsics

    return _load_extrinsics(path)
