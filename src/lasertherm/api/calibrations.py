"""Calibrate from recordings: :func:`calibrate_intrinsics` and :func:`calibrate_extrinsics`.

Both read what they need (a bag of any kind, an image folder, or frames you already have), call the
algorithm (:mod:`lasertherm.calibration`) and return a result object with ``to_dict()`` and ``save()``:

    intr = calibrate_intrinsics("calib.bag", PatternSpec("circles", 6, 9, 0.0375), topic="/thermal/image_raw")
    intr.camera, intr.rms_px, intr.views_used; intr.save("thermal.yaml")
    ext = calibrate_extrinsics("vtarget.bag", intr.camera, load_target("target.yaml"), method="target")
    ext.T_camera_laser, ext.sigma; ext.save("extrinsics.yaml")

Extrinsic methods are dispatched through :data:`EXTRINSICS_METHODS` (name -> runner): ``target``
(:func:`lasertherm.calibration.extrinsics.calibrate_extrinsics_from_target`) and ``noir`` (the paper's
NoIR-assisted way, :func:`lasertherm.calibration.noir.calibrate_noir`).
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from lasertherm import __version__
from lasertherm.calibration.extrinsics import (
    ExtrinsicsConfig,
    ExtrinsicsResult,
    calibrate_extrinsics_from_target,
)
from lasertherm.calibration.intrinsics import IntrinsicsConfig, IntrinsicsResult, calibrate_from_frames
from lasertherm.calibration.laser_features import NOMINAL_T_CAMERA_LASER
from lasertherm.calibration.noir import NoirConfig, calibrate_noir
from lasertherm.calibration.patterns import DetectorConfig, PatternSpec
from lasertherm.calibration.target import Target
from lasertherm.calibration.thermal_target import outline_model
from lasertherm.errors import InputError, LaserthermWarning
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.bags import IMAGE_TYPES, SCAN_TYPES
from lasertherm.io.camera_yaml import save_camera_yaml
from lasertherm.io.extrinsics_yaml import extrinsics_to_dict, save_extrinsics, static_transform_publisher_line
from lasertherm.io.files import write_text_atomic
from lasertherm.io.recording import Recording, open_recording
from lasertherm.io.tf_export import (
    DEFAULT_CAMERA_FRAME,
    DEFAULT_LASER_FRAME,
    frame_from_header,
    validate_frame_id,
)
from lasertherm.sensors import Image, LaserScan, ThermalEncoding, ThermalFrame

__all__ = [
    "EXTRINSICS_METHODS",
    "ExtrinsicsCalibration",
    "ExtrinsicsInputs",
    "IntrinsicsCalibration",
    "calibrate_extrinsics",
    "calibrate_intrinsics",
    "intrinsics_header",
    "iter_source_frames",
    "read_extrinsics_inputs",
    "write_intrinsics_report",
]

#: Encodings of a bag's image topic that carry temperatures (decoded to °C); others give raw pixels.
THERMAL_ENCODINGS = ("mono16", "16uc1", "32fc1")

FrameSource = str | os.PathLike[str] | Recording | Iterable[Any]


# ---- intrinsics ----------------------------------------------------------------------------------------


def iter_source_frames(
    source: str | os.PathLike[str] | Recording,
    topic: str = "/thermal/image_raw",
    thermal: ThermalEncoding | None = None,
    progress: bool = False,
) -> Iterator[tuple[str, npt.NDArray[Any]]]:
    """``(name, pixels)`` of every frame of a bag topic or an image folder / glob / file, in order.

    Bag thermal topics (``mono16``/``16UC1``/``32FC1``) give °C (decoded with ``thermal``); other bag image
    topics and image files give their pixels as stored (8/16 bit; the detector stretches each frame).
    A damaged bag is read as far as it goes: once its frames are read, each note of what was skipped (cut
    off, undecodable messages) is a :class:`LaserthermWarning` (the CLI prints it, as the other commands);
    so is each note of the image reader (files skipped in a folder, palette colours that are not
    temperatures: :func:`lasertherm.io.images.iter_images`).
    """
    from lasertherm.io.images import is_image_source, iter_images

    if not isinstance(source, Recording) and is_image_source(str(source)):
        items: Iterable[Any] = iter_images(str(source), on_note=_warn)
        if progress:
            from tqdm import tqdm

            items = tqdm(items, desc="images", unit="img", leave=False)
        for name, image in items:
            yield name, np.asarray(image.pixels)
        return
    if not isinstance(source, Recording) and not os.path.exists(source):
        raise InputError(f"source {str(source)!r} does not exist; give a bag or an image folder / glob")
    rec = open_recording(source)
    rec.require(topic, IMAGE_TYPES)
    enc = (rec.image_encoding(topic) or "").lower()
    if enc in THERMAL_ENCODINGS:
        for frame in rec.thermal(topic, thermal, progress=progress):
            yield f"{topic}@{frame.stamp_ns * 1e-9:.3f}", np.asarray(frame.temperature_c)
    else:
        for img in rec.images(topic, progress=progress):
            yield f"{topic}@{img.stamp_ns * 1e-9:.3f}", np.asarray(img.pixels)
    for reason in rec.skipped:
        _warn(reason)


def _warn(note: str) -> None:
    warnings.warn(note, LaserthermWarning, stacklevel=2)


def _named_frames(frames: Iterable[Any]) -> Iterator[tuple[str, npt.NDArray[Any]]]:
    """``(name, pixels)`` of Image / ThermalFrame objects, pixel arrays or ``(name, pixels)`` pairs."""
    for k, item in enumerate(frames):
        if isinstance(item, ThermalFrame):
            yield f"frame@{item.stamp_ns * 1e-9:.3f}", np.asarray(item.temperature_c)
        elif isinstance(item, Image):
            yield f"image@{item.stamp_ns * 1e-9:.3f}", np.asarray(item.pixels)
        elif isinstance(item, tuple) and len(item) == 2:
            yield str(item[0]), np.asarray(item[1])
        else:
            yield f"frame {k}", np.asarray(item)


def intrinsics_header(result: IntrinsicsResult, command_line: str | None = None) -> str:
    """The comment at the top of the camera YAML: tool, fit quality, pattern and the command line."""
    lines = [
        f"lasertherm {__version__} calibrate-intrinsics",
        (
            f"RMS reprojection error {result.rms:.4f} px; views used {len(result.used)}, "
            f"rejected {len(result.rejected)}, frames {result.n_frames}"
        ),
        (
            f"pattern {result.pattern.kind} {result.pattern.cols}x{result.pattern.rows}, "
            f"spacing {result.pattern.spacing} m"
        ),
    ]
    if command_line:
        lines.append(f"command: {command_line}")
    return "\n".join(lines)


def write_intrinsics_report(result: IntrinsicsResult, out_dir: str | os.PathLike[str]) -> list[Path]:
    """Figures (detections, per-view errors, coverage) and ``intrinsics.json`` into ``out_dir``."""
    from lasertherm.report.intrinsics_figures import save_intrinsics_figures

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = save_intrinsics_figures(result, out)
    js = out / "intrinsics.json"
    write_text_atomic(js, json.dumps(result.to_dict(), indent=2, allow_nan=False) + "\n")
    return [*paths, js]


@dataclass(frozen=True)
class IntrinsicsCalibration:
    """What :func:`calibrate_intrinsics` returns.

    Attributes:
        result: the algorithm's :class:`lasertherm.calibration.intrinsics.IntrinsicsResult` (every view,
            σ of each parameter, the config used).
    """

    result: IntrinsicsResult

    @property
    def camera(self) -> CameraModel:
        """The calibrated camera model (ROS ``P = [K | 0]``)."""
        return self.result.camera

    @property
    def rms_px(self) -> float:
        """RMS reprojection error of the used views, pixels."""
        return self.result.rms

    @property
    def views_used(self) -> int:
        """Number of views the final solve used."""
        return len(self.result.used)

    @property
    def sigma(self) -> dict[str, float]:
        """1σ of each parameter (``fx fy cx cy k1 ...``; px, distortion unitless)."""
        return self.result.sigma

    def summary(self) -> str:
        """The short human report ``calibrate-intrinsics`` prints."""
        return self.result.summary()

    def to_dict(self) -> dict[str, Any]:
        """JSON-able numbers (``intrinsics.json`` of ``--report``)."""
        return self.result.to_dict()

    def save(
        self, path: str | os.PathLike[str], command_line: str | None = None, run: dict[str, Any] | None = None
    ) -> Path:
        """Write the ROS camera_calibration YAML (atomically), with a header comment (fit quality, and the
        ``command_line`` / ``run`` record that reproduces it, as comments: ROS tools see the plain format);
        returns the path."""
        header = intrinsics_header(self.result, command_line)
        if run:
            header += "\n" + "\n".join(f"{k}: {json.dumps(v)}" for k, v in run.items() if k != "command_line")
        save_camera_yaml(self.result.camera, path, comment=header)
        return Path(path)

    def save_report(self, out_dir: str | os.PathLike[str]) -> list[Path]:
        """Figures and ``intrinsics.json`` into ``out_dir`` (thumbnails need ``keep_frames=True``)."""
        return write_intrinsics_report(self.result, out_dir)


def calibrate_intrinsics(
    source: FrameSource,
    pattern: PatternSpec,
    config: IntrinsicsConfig | None = None,
    detector: DetectorConfig | None = None,
    *,
    topic: str = "/thermal/image_raw",
    thermal_encoding: ThermalEncoding | None = None,
    camera_name: str = "camera",
    keep_frames: bool = False,
    progress: bool = False,
    on_frame: Callable[[int, bool], None] | None = None,
) -> IntrinsicsCalibration:
    """Intrinsic calibration with a circle grid or chessboard (:mod:`lasertherm.calibration.intrinsics`).

    Args:
        source: a bag of any kind or a :class:`Recording` (frames of ``topic``: thermal encodings in °C,
            others as stored), an image folder / glob / file, or an iterable of frames you have
            (:class:`~lasertherm.sensors.Image`, :class:`~lasertherm.sensors.ThermalFrame`, (H, W) arrays or
            ``(name, pixels)`` pairs), consumed once.
        pattern: the board (:class:`lasertherm.calibration.patterns.PatternSpec`).
        config, detector: solver and detector settings (defaults: their dataclasses' defaults).
        topic, thermal_encoding: bag topic and its raw -> °C scale (default Optris).
        camera_name: ``camera_name`` in the saved YAML. keep_frames: keep thumbnails for ``save_report``.
        on_frame: called after each frame with ``(frame_index, found)``.
    Raises:
        InputError, DetectionError (the grid never found), CalibrationError (too few good views).
    """
    if isinstance(source, str | os.PathLike | Recording):
        frames: Iterable[tuple[str, npt.NDArray[Any]]] = iter_source_frames(
            source, topic, thermal_encoding, progress
        )
    else:
        frames = _named_frames(source)
    res = calibrate_from_frames(
        frames, pattern, config, detector, keep_frames=keep_frames, camera_name=camera_name, on_frame=on_frame
    )
    return IntrinsicsCalibration(res)


# ---- extrinsics ----------------------------------------------------------------------------------------


@dataclass
class ExtrinsicsInputs:
    """What an extrinsic method gets: the recording's streams, the camera(s), the target and settings.

    Attributes:
        scans, thermal: the laser scans and thermal frames (°C). noir: NoIR images (``noir`` method only).
        camera: thermal camera. target: the V target. noir_camera: NoIR camera (``noir`` method).
        guess: rough ``T_camera_laser`` of the mount (gates beams to the view, orders the scan's ends).
        noir_mapping: NoIR -> thermal mapping of the ``noir`` method (``homography`` or ``affine``).
    """

    scans: list[LaserScan]
    thermal: list[ThermalFrame]
    camera: CameraModel
    target: Target
    noir: list[Image] | None = None
    noir_camera: CameraModel | None = None
    guess: RigidTransform = field(default_factory=lambda: NOMINAL_T_CAMERA_LASER)
    noir_mapping: Literal["homography", "affine"] = "homography"


def _run_target(inp: ExtrinsicsInputs) -> ExtrinsicsResult:
    return calibrate_extrinsics_from_target(
        inp.scans, inp.thermal, inp.camera, inp.target, ExtrinsicsConfig(T_camera_laser_guess=inp.guess)
    )


def _run_noir(inp: ExtrinsicsInputs) -> ExtrinsicsResult:
    if inp.noir_camera is None:
        raise InputError("--method noir needs --noir-camera noir.yaml (the NoIR camera's intrinsics)")
    return calibrate_noir(
        inp.scans,
        inp.thermal,
        inp.noir or [],
        inp.camera,
        inp.noir_camera,
        inp.target,
        NoirConfig(mapping=inp.noir_mapping, T_camera_laser_guess=inp.guess),
    )


#: Extrinsic calibration methods: name -> (runner, needs NoIR images).
EXTRINSICS_METHODS: dict[str, tuple[Callable[[ExtrinsicsInputs], ExtrinsicsResult], bool]] = {
    "target": (_run_target, False),
    "noir": (_run_noir, True),
}


def read_extrinsics_inputs(
    recording: str | os.PathLike[str] | Recording,
    *,
    scan_topic: str = "/scan",
    thermal_topic: str = "/thermal/image_raw",
    thermal_encoding: ThermalEncoding | None = None,
    noir_topic: str | None = None,
) -> tuple[list[LaserScan], list[ThermalFrame], list[Image] | None]:
    """The scans, thermal frames (°C) and, if ``noir_topic`` is given, NoIR images of a recording.

    What a damaged bag's readers skipped is reported as :class:`LaserthermWarning`. Raises
    :class:`InputError` when a topic is missing or has no readable message.
    """
    rec = open_recording(recording)
    rec.require(scan_topic, SCAN_TYPES)
    rec.require(thermal_topic, IMAGE_TYPES)
    scans = list(rec.scans(scan_topic))
    frames = list(rec.thermal(thermal_topic, thermal_encoding))
    noir = list(rec.images(noir_topic)) if noir_topic is not None else None
    for reason in rec.skipped:
        warnings.warn(reason, LaserthermWarning, stacklevel=2)
    if not scans:
        raise InputError(f"topic {scan_topic} has no readable scans")
    if not frames:
        raise InputError(f"topic {thermal_topic} has no readable thermal frames")
    return scans, frames, noir


@dataclass(frozen=True)
class ExtrinsicsCalibration:
    """What :func:`calibrate_extrinsics` returns.

    Attributes:
        result: the algorithm's :class:`lasertherm.calibration.extrinsics.ExtrinsicsResult` (covariance,
            per-pose transforms, residuals).
        camera_frame, laser_frame: the TF frame names written with it.
        inputs: what the method ran on (for figures: :meth:`save_report`).
    """

    result: ExtrinsicsResult
    camera_frame: str = DEFAULT_CAMERA_FRAME
    laser_frame: str = DEFAULT_LASER_FRAME
    inputs: ExtrinsicsInputs | None = field(default=None, repr=False, compare=False)

    @property
    def T_camera_laser(self) -> RigidTransform:
        """``p_camera = T_camera_laser @ p_laser``."""
        return self.result.T_camera_laser

    @property
    def sigma(self) -> npt.NDArray[np.float64]:
        """(6,) 1σ: rotation about the camera's x, y, z in degrees, then translation along them in mm."""
        return np.asarray(self.result.sigma, dtype=np.float64)

    @property
    def method(self) -> str:
        return self.result.method

    def summary(self) -> str:
        """The short human report ``calibrate-extrinsics`` prints: the transform, σ, residuals, rejected
        poses and ready ``static_transform_publisher`` commands."""
        result = self.result
        T, s, r = result.T_camera_laser, result.sigma, result.residuals
        lines = [f"T_camera_laser ({result.method}, {len(result.poses_used)} poses used):"]
        lines += ["  [" + ", ".join(f"{v: .6f}" for v in row) + "]" for row in T.matrix]
        lines.append(
            f"sigma: rotation {s[0]:.3f} {s[1]:.3f} {s[2]:.3f} deg, "
            f"translation {s[3]:.1f} {s[4]:.1f} {s[5]:.1f} mm"
        )
        if "pnp_rmse_px" in r:
            lines.append(
                f"residuals: PnP reprojection RMS {r['pnp_rmse_px']:.3f} px, median {r['pnp_median_px']:.3f} "
                f"px, max {r['pnp_max_px']:.3f} px ({int(r['pairs_inliers'])} of {int(r['pairs'])} pairs "
                "inliers)"
            )
        elif r:
            lines.append(
                f"residuals: laser-plane {r.get('laser_plane_rms_mm', float('nan')):.2f} mm, "
                f"edge ends {r.get('laser_end_rms_mm', float('nan')):.2f} mm, "
                f"image edges {r.get('image_edge_rms_px', float('nan')):.3f} px"
            )
        lines += [f"rejected {pose}: {reason}" for pose, reason in result.poses_rejected]
        lines += [f"note: {note}" for note in result.notes]  # σ inflated by the model check
        for ros in (1, 2):
            line = static_transform_publisher_line(T, self.camera_frame, self.laser_frame, ros)
            lines.append(f"ROS {ros}: {line}")
        return "\n".join(lines)

    def to_dict(self, command_line: str | None = None, run: dict[str, Any] | None = None) -> dict[str, Any]:
        """The extrinsics YAML mapping (:func:`lasertherm.io.extrinsics_yaml.extrinsics_to_dict`); ``run``
        (the command's record: working directory, version, resolved options) is stored under ``run``."""
        r = self.result
        return extrinsics_to_dict(
            r.T_camera_laser,
            sigma=r.sigma,
            residuals=r.residuals,
            poses_used=r.poses_used,
            poses_rejected=r.poses_rejected,
            method=r.method,
            command_line=command_line,
            camera_frame=self.camera_frame,
            laser_frame=self.laser_frame,
            extra=None if run is None else {"run": run},
        )

    def save(
        self, path: str | os.PathLike[str], command_line: str | None = None, run: dict[str, Any] | None = None
    ) -> Path:
        """Write the extrinsics YAML (atomically; ``fuse --extrinsics`` reads it); returns the path."""
        save_extrinsics(path, self.to_dict(command_line, run))
        return Path(path)

    def save_report(self, out_dir: str | os.PathLike[str]) -> None:
        """Figures (the scan with the fitted V per pose, residuals) into ``out_dir``."""
        from lasertherm.report.extrinsics_figures import write_extrinsics_figures

        if self.inputs is None:
            raise InputError(
                "this result carries no inputs to draw; use the one calibrate_extrinsics returns"
            )
        write_extrinsics_figures(self.result, self.inputs.camera, self.inputs.target, Path(out_dir))


def calibrate_extrinsics(
    recording: str | os.PathLike[str] | Recording,
    camera: CameraModel,
    target: Target,
    method: str = "target",
    *,
    scan_topic: str = "/scan",
    thermal_topic: str = "/thermal/image_raw",
    thermal_encoding: ThermalEncoding | None = None,
    noir_camera: CameraModel | None = None,
    noir_topic: str = "/noir/image_raw",
    noir_mapping: Literal["homography", "affine"] = "homography",
    guess: RigidTransform | None = None,
    camera_frame: str | None = None,
    laser_frame: str | None = None,
) -> ExtrinsicsCalibration:
    """``T_camera_laser`` from a recording of the V target held still at several poses.

    Args:
        recording: a :class:`Recording` or the path of any bag kind.
        camera: the thermal camera (intrinsics). target: the V target (:func:`lasertherm.load_target`).
        method: a key of :data:`EXTRINSICS_METHODS`: ``target`` (from the target's geometry) or ``noir``
            (the paper's NoIR-assisted way; needs ``noir_camera`` and the NoIR images on ``noir_topic``).
        scan_topic, thermal_topic, thermal_encoding: the streams and the raw -> °C scale (default Optris).
        noir_mapping: NoIR -> thermal mapping of the ``noir`` method.
        guess: rough ``T_camera_laser`` of the mount (default: camera looking along the laser's +x).
        camera_frame, laser_frame: TF names written with the result, checked by ROS's rules (default: the
            frames' / scans' ``frame_id``, else ``thermal_optical_frame`` / ``laser``).
    Raises:
        InputError (unknown method, missing topics, a target that is not a V of two triangles) and
        CalibrationError (too few usable poses, degenerate poses) with a one-line reason.
    """
    if method not in EXTRINSICS_METHODS:
        raise InputError(f"unknown method {method!r}; use one of {', '.join(sorted(EXTRINSICS_METHODS))}")
    runner, needs_noir = EXTRINSICS_METHODS[method]
    for name, option in ((camera_frame, "--camera-frame"), (laser_frame, "--laser-frame")):
        if name is not None:
            validate_frame_id(name, option)
    outline_model(target)  # refuse a target that is not a V of two plates before reading the bag
    for note in target.warnings:  # measured vertices off their plate's plane
        warnings.warn(note, LaserthermWarning, stacklevel=2)
    scans, frames, noir = read_extrinsics_inputs(
        recording,
        scan_topic=scan_topic,
        thermal_topic=thermal_topic,
        thermal_encoding=thermal_encoding,
        noir_topic=noir_topic if needs_noir else None,
    )
    inputs = ExtrinsicsInputs(
        scans,
        frames,
        camera,
        target,
        noir,
        noir_camera,
        NOMINAL_T_CAMERA_LASER if guess is None else guess,
        noir_mapping,
    )
    if camera_frame is None:
        camera_frame = frame_from_header(
            frames[0].frame_id, DEFAULT_CAMERA_FRAME, "thermal image", "--camera-frame"
        )
    if laser_frame is None:
        laser_frame = frame_from_header(scans[0].frame_id, DEFAULT_LASER_FRAME, "scan", "--laser-frame")
    result = runner(inputs)
    return ExtrinsicsCalibration(result, camera_frame, laser_frame, inputs)
