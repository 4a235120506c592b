"""lasertherm: fuse a 2D laser scanner with a thermal camera.

The front door (docs/api.md)::

    import lasertherm as lt
    run = lt.open_recording("rescue_run.bag")
    for res in lt.fuse(run, lt.load_camera("thermal.yaml"), lt.load_extrinsics("extrinsics.yaml")):
        print(res.stamp_ns, [(p.range_m, p.temperature_c) for p in res.persons])

The names are imported on first use (``import lasertherm`` itself stays light, so the CLI starts fast).

Subpackages, one concern each (algorithms never import IO, plotting or ROS; tests/test_import_contract.py):

- ``geometry``    rigid transforms and camera models
- ``calibration`` intrinsic and extrinsic calibration, the V target
- ``fusion``      beam projection, temperature per beam, persons, hottest object
- ``evaluation``  Bland–Altman agreement
- ``sim``         ground-truth simulator of the laser / thermal / NoIR rig (in memory)
- ``io``          ROS bags, recordings, camera / extrinsics / target YAML, image folders, atomic file output
- ``report``      figures, overlays and the HTML report
- ``api``         the front door: open, calibrate, fuse, simulate (what the names below are)
- ``demo``        the whole chain on simulated data, with the HTML report
- ``ros``         the live ROS 1 node
- ``cli``         the ``lasertherm`` command line (thin wrappers)

See docs/conventions.md for frames, units and names.
"""

from __future__ import annotations

# isort: off
from lasertherm import _startup  # noqa: F401  (first: a Ctrl-C while the command starts is one line)

# isort: on
import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: Public name -> the module that defines it (imported on first access, PEP 562).
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(
        [
            "EXTRINSICS_METHODS",
            "ExtrinsicsCalibration",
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
            "simulate_dataset",
        ],
        "lasertherm.api",
    ),
    "FusionConfig": "lasertherm.fusion.config",
    "FusionPipeline": "lasertherm.fusion.pipeline",
    "FusionResult": "lasertherm.fusion.pipeline",
    "IntrinsicsConfig": "lasertherm.calibration.intrinsics",
    "ExtrinsicsConfig": "lasertherm.calibration.extrinsics",
    "PatternSpec": "lasertherm.calibration.patterns",
    "DetectorConfig": "lasertherm.calibration.patterns",
    "Target": "lasertherm.calibration.target",
    "default_target": "lasertherm.calibration.target",
    "CameraModel": "lasertherm.geometry.camera",
    "RigidTransform": "lasertherm.geometry.transforms",
    "LaserScan": "lasertherm.sensors",
    "ThermalFrame": "lasertherm.sensors",
    "Image": "lasertherm.sensors",
    "ThermalEncoding": "lasertherm.sensors",
    "write_session": "lasertherm.io.sessions",
    "LaserthermError": "lasertherm.errors",
    "LaserthermWarning": "lasertherm.errors",
}

#: Everything ``from lasertherm import *`` gives (tests check it matches :data:`_EXPORTS`).
__all__ = [
    "EXTRINSICS_METHODS",
    "CameraModel",
    "DetectorConfig",
    "ExtrinsicsCalibration",
    "ExtrinsicsConfig",
    "FuseSummary",
    "FusionConfig",
    "FusionPipeline",
    "FusionResult",
    "FusionRun",
    "Image",
    "IntrinsicsCalibration",
    "IntrinsicsConfig",
    "JsonlSink",
    "LaserScan",
    "LaserthermError",
    "LaserthermWarning",
    "McapSink",
    "OverlaySink",
    "PatternSpec",
    "Recording",
    "RigidTransform",
    "SimulateResult",
    "Target",
    "ThermalEncoding",
    "ThermalFrame",
    "__version__",
    "calibrate_extrinsics",
    "calibrate_intrinsics",
    "default_target",
    "fuse",
    "fuse_to_files",
    "load_camera",
    "load_extrinsics",
    "load_target",
    "open_recording",
    "simulate_dataset",
    "write_session",
]

if TYPE_CHECKING:
    from lasertherm.api import (
        EXTRINSICS_METHODS,
        ExtrinsicsCalibration,
        FuseSummary,
        FusionRun,
        IntrinsicsCalibration,
        JsonlSink,
        McapSink,
        OverlaySink,
        Recording,
        SimulateResult,
        calibrate_extrinsics,
        calibrate_intrinsics,
        fuse,
        fuse_to_files,
        load_camera,
        load_extrinsics,
        load_target,
        open_recording,
        simulate_dataset,
    )
    from lasertherm.calibration.extrinsics import ExtrinsicsConfig
    from lasertherm.calibration.intrinsics import IntrinsicsConfig
    from lasertherm.calibration.patterns import DetectorConfig, PatternSpec
    from lasertherm.calibration.target import Target, default_target
    from lasertherm.errors import LaserthermError, LaserthermWarning
    from lasertherm.fusion.config import FusionConfig
    from lasertherm.fusion.pipeline import FusionPipeline, FusionResult
    from lasertherm.geometry.camera import CameraModel
    from lasertherm.geometry.transforms import RigidTransform
    from lasertherm.io.sessions import write_session
    from lasertherm.sensors import Image, LaserScan, ThermalEncoding, ThermalFrame


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'lasertherm' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later accesses skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})
