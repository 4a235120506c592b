"""Sinks for the results of :func:`lasertherm.fuse`: each takes every :class:`~lasertherm.fusion.FusionResult`
(:meth:`write`), then commits (:meth:`close`) or discards (:meth:`abort`) what it wrote.

- :class:`JsonlSink`: one JSON line per result (the ``lasertherm fuse`` schema, docs/fusion.md), written
  atomically.
- :class:`OverlaySink`: an overlay PNG per result (``overlay_<i:06d>.png``), each written atomically.
- :class:`McapSink`: the Foxglove channels (scan, thermal image, CameraInfo, overlay, detections, markers,
  ``/tf_static``) into an MCAP file and/or a live view.

Re-exported by :mod:`lasertherm.api.fusion_run` and :mod:`lasertherm` (``lt.JsonlSink`` ...).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError
from lasertherm.fusion.pipeline import FusionResult
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.files import OutputSet, write_staged
from lasertherm.sensors import ThermalFrame

__all__ = ["FusionSink", "JsonlSink", "McapSink", "OverlaySink"]


class FusionSink(Protocol):
    """Takes the results of a run: :meth:`write` each, then :meth:`close` (commit) or :meth:`abort`."""

    def write(self, result: FusionResult) -> None: ...

    def close(self) -> None: ...

    def abort(self) -> None: ...


class _OwnedOutputs:
    """Commit / abort for a sink that staged its own outputs (``_own``), or nothing when the caller's
    :class:`OutputSet` owns them (``_own is None``: the caller commits the run's outputs together)."""

    _own: OutputSet | None

    def close(self) -> None:
        if self._own is not None:
            self._own.commit()

    def abort(self) -> None:
        if self._own is not None:
            self._own.abort()


class JsonlSink(_OwnedOutputs):
    """One JSON line per result (:meth:`FusionResult.to_json_dict`, the ``lasertherm fuse`` schema); the file
    appears, complete, on :meth:`close` (atomic write), never on :meth:`abort`. ``fh``: a file staged by the
    caller's :class:`lasertherm.io.files.OutputSet` instead (the caller commits it with its other outputs)."""

    def __init__(self, path: str | os.PathLike[str], fh: Any = None) -> None:
        self.path = Path(path)
        self._own = OutputSet() if fh is None else None
        self._fh = self._own.file(self.path, "w") if self._own is not None else fh

    def write(self, result: FusionResult) -> None:
        self._fh.write(json.dumps(result.to_json_dict(), separators=(",", ":")) + "\n")


def overlay_image(result: FusionResult) -> npt.NDArray[np.uint8]:
    """The overlay picture of one result (:func:`lasertherm.report.overlay.render_overlay`): BGR uint8,
    drawn on the result's thermal frame."""
    from lasertherm.report.overlay import render_overlay

    if not isinstance(result.frame, ThermalFrame):
        raise InputError("an overlay needs the result's thermal frame (results of lasertherm.fuse carry it)")
    return render_overlay(result.frame, result)


class OverlaySink(_OwnedOutputs):
    """An overlay PNG per result, ``overlay_<i:06d>.png`` for the ``i``-th result (the ``i``-th JSONL line),
    each written atomically; :meth:`abort` removes the ones written."""

    def __init__(self, directory: str | os.PathLike[str], folder: Path | None = None) -> None:
        self.directory = Path(directory)
        self._own = OutputSet() if folder is None else None
        staged = self._own.folder(self.directory) if self._own is not None else folder
        if staged is None:
            raise InputError("OverlaySink: no staged folder")  # unreachable: one of the two is given
        self._folder: Path = staged
        self.written: list[Path] = []
        self._n = 0

    def write(self, result: FusionResult, image: npt.NDArray[np.uint8] | None = None) -> None:
        img = overlay_image(result) if image is None else image
        ok, buf = cv2.imencode(".png", img)
        if ok:
            name = f"overlay_{self._n:06d}.png"
            write_staged(self._folder / name, buf.tobytes())
            self.written.append(self.directory / name)
        self._n += 1


class McapSink:
    """The Foxglove channels of :mod:`lasertherm.io.fusion_messages` (scan, thermal image, CameraInfo,
    overlay, detections, person markers, ``/tf_static``) into an MCAP file (:mod:`lasertherm.io.mcap_out`)
    and/or a live view (:class:`lasertherm.ros.live.LiveView`, anything with ``send(records)``): the same
    records to both.

    Args:
        path: the ``.mcap`` file (None: live only).
        T_camera_laser: extrinsics (``/tf_static``).
        camera: the thermal camera (CameraInfo; None: no CameraInfo channel).
        live: the live view, or None.
        laser_height_m: the scan plane above the floor, for the person markers.
        frame_names: fixed (camera, laser) TF names; None: the images' / scans' ``header.frame_id``.
        default_frame_names: names where the messages carry none (the extrinsics file's).
    """

    def __init__(
        self,
        path: str | os.PathLike[str] | None,
        T_camera_laser: RigidTransform,
        *,
        camera: CameraModel | None = None,
        live: Any = None,
        laser_height_m: float | None = None,
        frame_names: tuple[str | None, str | None] = (None, None),
        default_frame_names: tuple[str | None, str | None] = (None, None),
    ) -> None:
        from lasertherm.io.fusion_messages import DEFAULT_LASER_HEIGHT_M, FusionMessages

        self.messages = FusionMessages(
            camera,
            T_camera_laser,
            camera_frame=frame_names[0],
            laser_frame=frame_names[1],
            default_camera_frame=default_frame_names[0] or "thermal_optical_frame",
            default_laser_frame=default_frame_names[1] or "laser",
            laser_height_m=DEFAULT_LASER_HEIGHT_M if laser_height_m is None else laser_height_m,
        )
        self.path = None if path is None else Path(path)
        self.live = live
        self._w = None
        if path is not None:
            from lasertherm.io.mcap_out import FusionMcapWriter

            self._w = FusionMcapWriter(str(path), T_camera_laser, messages=self.messages)

    def write(self, result: FusionResult, image: npt.NDArray[np.uint8] | None = None) -> None:
        records = self.messages.frame(
            result, overlay_image(result) if image is None else image, result.scan, result.frame
        )
        if self._w is not None:
            for rec in records:
                self._w.write_record(rec)
        if self.live is not None:
            self.live.send(records)

    def close(self) -> None:
        if self._w is not None:
            self._w.close()

    def abort(self) -> None:
        if self._w is not None:
            self._w.abort()
