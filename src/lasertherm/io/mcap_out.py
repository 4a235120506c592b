"""Write the fused stream to one MCAP file that Foxglove opens (``lasertherm fuse --mcap fused.mcap``).

The channels are those of :mod:`lasertherm.io.fusion_messages` (scan, thermal image in °C, CameraInfo,
overlay, detections, person markers standing on the floor, ``/tf_static``): ROS 2 message types, CDR-encoded,
``ros2msg`` schemas embedded, written with the MCAP storage plugin of ``rosbags``' rosbag2 writer (chunk CRCs
set, so that readers that check them, like the ``mcap`` package's, pass); the ``.mcap`` is moved out of the
temporary bag folder, so the output is a single file. Log times are the scan's header stamps. The file
appears under its name only when complete (atomic).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import struct
import tempfile
import zlib
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError
from lasertherm.fusion.pipeline import FusionResult
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.fusion_messages import (
    CAMERA_INFO_TOPIC,
    DEFAULT_LASER_HEIGHT_M,
    DETECTIONS_TOPIC,
    MARKERS_TOPIC,
    OVERLAY_TOPIC,
    SCAN_TOPIC,
    TF_STATIC_TOPIC,
    THERMAL_TOPIC,
    FusionMessages,
    Record,
)
from lasertherm.sensors import LaserScan, ThermalFrame

__all__ = [
    "CAMERA_INFO_TOPIC",
    "DETECTIONS_TOPIC",
    "MARKERS_TOPIC",
    "OVERLAY_TOPIC",
    "SCAN_TOPIC",
    "TF_STATIC_TOPIC",
    "THERMAL_TOPIC",
    "FusionMcapWriter",
]


class FusionMcapWriter:
    """Context manager writing fused frames to an MCAP file (module docstring).

    Args:
        path: output ``.mcap`` file (must not exist as a directory).
        T_camera_laser: extrinsics, written once on ``/tf_static``.
        camera_frame, laser_frame: fixed frame names; None: from the messages' ``header.frame_id``
            (:class:`lasertherm.io.fusion_messages.FusionMessages`).
        image_format: ``jpeg`` (default), ``png`` or ``raw``.
        camera: the thermal camera model (for CameraInfo; None: no CameraInfo channel).
        laser_height_m: the scan plane's height above the floor (person markers stand on the floor).
        default_camera_frame, default_laser_frame: names when the messages carry none.
        messages: a ready builder (overrides the arguments above but ``path``).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        T_camera_laser: RigidTransform,
        camera_frame: str | None = None,
        laser_frame: str | None = None,
        image_format: str = "jpeg",
        *,
        camera: CameraModel | None = None,
        laser_height_m: float = DEFAULT_LASER_HEIGHT_M,
        default_camera_frame: str = "thermal_optical_frame",
        default_laser_frame: str = "laser",
        messages: FusionMessages | None = None,
    ) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.messages = messages or FusionMessages(
            camera,
            T_camera_laser,
            camera_frame=camera_frame,
            laser_frame=laser_frame,
            default_camera_frame=default_camera_frame,
            default_laser_frame=default_laser_frame,
            laser_height_m=laser_height_m,
            image_format=image_format,
        )
        self.path = Path(path)
        if self.path.is_dir():
            raise InputError(f"MCAP output {str(self.path)!r} is a directory; give a file name")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmpdir = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", dir=self.path.parent))
        self._bagdir = self._tmpdir / "bag"
        self._writer = Writer(self._bagdir, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns: dict[str, Any] = {}
        self._closed = False
        self.frames_written = 0

    @property
    def camera_frame(self) -> str:
        return self.messages.camera_frame

    @property
    def laser_frame(self) -> str:
        return self.messages.laser_frame

    def __enter__(self) -> FusionMcapWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def write_record(self, rec: Record) -> None:
        """Write one serialised message (its channel is added on first use)."""
        conn = self._conns.get(rec.topic)
        if conn is None:
            conn = self._writer.add_connection(rec.topic, rec.msgtype, typestore=self.messages.ts)
            self._conns[rec.topic] = conn
        self._writer.write(conn, rec.log_time_ns, rec.data)

    def write(
        self,
        result: FusionResult,
        overlay_bgr: npt.NDArray[np.uint8] | None,
        scan: LaserScan | None = None,
        frame: ThermalFrame | None = None,
    ) -> list[Record]:
        """Write one fused frame (every channel it has); returns the records written."""
        recs = self.messages.frame(result, overlay_bgr, scan, frame)
        for rec in recs:
            self.write_record(rec)
        self.frames_written += 1
        return recs

    # ---- finishing ---------------------------------------------------------------------------------
    def close(self) -> None:
        """Finish the file (chunk CRCs set) and move it to ``path``."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.close()
            files = sorted(self._bagdir.glob("*.mcap"))
            if len(files) != 1:
                raise InputError(f"MCAP writer produced {len(files)} files, expected one")
            set_chunk_crcs(files[0])
            os.replace(files[0], self.path)
        finally:
            shutil.rmtree(self._tmpdir, ignore_errors=True)

    def abort(self) -> None:
        """Discard everything written."""
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(Exception):
            self._writer.close()
        shutil.rmtree(self._tmpdir, ignore_errors=True)


def set_chunk_crcs(path: str | os.PathLike[str]) -> int:
    """Fill in the CRC-32 of every uncompressed chunk whose CRC field is 0 ("not computed", as rosbags
    writes it), in place; returns the number of chunks set. The MCAP spec (mcap.dev/spec, Chunk record:
    ``message_start_time u64, message_end_time u64, uncompressed_size u64, uncompressed_crc u32,
    compression string, records bytes``) lets readers check the CRC; now they can."""
    p = Path(path)
    buf = bytearray(p.read_bytes())
    pos, n = 8, 0
    while pos + 9 <= len(buf):
        op = buf[pos]
        (length,) = struct.unpack_from("<Q", buf, pos + 1)
        cs = pos + 9
        if op == 0x06 and cs + 32 <= len(buf):
            (crc,) = struct.unpack_from("<I", buf, cs + 24)
            (clen,) = struct.unpack_from("<I", buf, cs + 28)
            compression = bytes(buf[cs + 32 : cs + 32 + clen])
            rpos = cs + 32 + clen
            (rlen,) = struct.unpack_from("<Q", buf, rpos)
            if crc == 0 and compression == b"":
                struct.pack_into("<I", buf, cs + 24, zlib.crc32(buf[rpos + 8 : rpos + 8 + rlen]))
                n += 1
        if op in (0x0F, 0x02):
            break
        pos = cs + length
    p.write_bytes(bytes(buf))
    return n
