"""Writing lasertherm types (scans, multi-echo scans, thermal frames, images, CameraInfo, strings) to a
ROS 1 ``.bag`` or a ROS 2 bag folder (sqlite3 ``.db3`` or ``.mcap`` storage) through `rosbags`:
:class:`BagWriter`, atomic (the bag appears under its name only when it was closed without error). ROS 1
connections store the message definitions as ``rosbag record`` does (:func:`ros1_message_definition`).
Re-exported by :mod:`lasertherm.io.bags`.
"""

from __future__ import annotations

import contextlib
import functools
import os
import shutil
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from lasertherm.errors import EncodingError, InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.sensors import Image, LaserScan, MultiEchoScan, ThermalEncoding, ThermalFrame

BagFormat = Literal["bag", "db3", "mcap"]
BAG_FORMATS: tuple[str, ...] = ("bag", "db3", "mcap")


@functools.cache
def _ros1_definitions() -> dict[str, tuple[str, str]]:
    import importlib.resources
    import json

    text = (importlib.resources.files("lasertherm") / "data" / "ros1_message_definitions.json").read_text(
        encoding="utf-8"
    )
    return {k: (v["definition"], v["md5sum"]) for k, v in json.loads(text).items()}


def ros1_message_definition(msgtype: str) -> tuple[str, str] | None:
    """``(definition, md5sum)`` of a ROS 1 message type as ``rosbag record`` stores it (genpy's full text of
    Debian's ROS 1 message packages, ``scripts/ros1-message-definitions.py``), or None for other types.
    ``msgtype`` in either spelling (``sensor_msgs/LaserScan`` or ``sensor_msgs/msg/LaserScan``)."""
    return _ros1_definitions().get(msgtype.replace("/msg/", "/"))


class BagWriter:
    """Write lasertherm types to a ROS 1 ``.bag`` (``fmt="bag"``) or a ROS 2 bag folder (``"db3"`` or
    ``"mcap"``). The output appears at ``path`` only after :meth:`close` succeeds (atomic rename).

    Use as a context manager. The receive time of each message (the bag's own time, which ``rosbag
    record`` takes when the message arrives) is its header stamp unless ``receive_ns`` is given: a driver's
    messages arrive after the instant their header stamps (a camera's frames tens of ms later).
    """

    def __init__(self, path: str | os.PathLike[str], fmt: str = "bag") -> None:
        from rosbags.typesys import Stores, get_typestore

        if fmt not in BAG_FORMATS:
            raise InputError(f"unknown bag format {fmt!r}; use one of {', '.join(BAG_FORMATS)}")
        self.fmt = fmt
        self.path = Path(path)
        if self.path.exists():
            raise InputError(f"output {str(self.path)!r} exists already; remove it or choose another name")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        from lasertherm.io.files import clean_leftovers

        clean_leftovers(self.path)  # what a killed writer of this bag left (its pid is in the name)
        prefix = f".{self.path.name}.lasertherm-{os.getpid()}-"
        self._tmpdir = Path(tempfile.mkdtemp(prefix=prefix, dir=self.path.parent))
        self._tmp = self._tmpdir / self.path.name
        self._ros1 = fmt == "bag"
        self.typestore = get_typestore(Stores.ROS1_NOETIC if self._ros1 else Stores.ROS2_HUMBLE)
        self._conns: dict[str, Any] = {}
        self._seq: dict[str, int] = {}
        self._writer: Any
        if self._ros1:
            from rosbags.rosbag1 import Writer as Writer1

            self._writer = Writer1(self._tmp)
        else:
            from rosbags.rosbag2 import StoragePlugin
            from rosbags.rosbag2 import Writer as Writer2

            plugin = StoragePlugin.MCAP if fmt == "mcap" else StoragePlugin.SQLITE3
            self._writer = Writer2(self._tmp, version=9, storage_plugin=plugin)
        self._writer.open()
        self._closed = False

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def close(self) -> None:
        """Finish the bag and move it to its final name."""
        if self._closed:
            return
        self._closed = True
        self._writer.close()
        os.replace(self._tmp, self.path)
        shutil.rmtree(self._tmpdir, ignore_errors=True)

    def abort(self) -> None:
        """Discard everything written."""
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(Exception):
            self._writer.close()
        shutil.rmtree(self._tmpdir, ignore_errors=True)

    # ---- message construction ----------------------------------------------------------------------
    def _msg(self, msgtype: str, **fields: Any) -> Any:
        return self.typestore.types[msgtype](**fields)

    def _header(self, stamp_ns: int, frame_id: str, topic: str) -> Any:
        """A header; ROS 1: ``seq`` counts the messages of the topic from 0, as a rospy/roscpp publisher."""
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        stamp = self._msg("builtin_interfaces/msg/Time", sec=sec, nanosec=nsec)
        if self._ros1:
            seq = self._seq.get(topic, 0)
            self._seq[topic] = seq + 1
            return self._msg("std_msgs/msg/Header", seq=seq, stamp=stamp, frame_id=frame_id)
        return self._msg("std_msgs/msg/Header", stamp=stamp, frame_id=frame_id)

    def _add_connection(self, topic: str, msgtype: str) -> Any:
        if self._ros1:
            # The definition text as `rosbag record` stores it (comments, dependent types), so that
            # `rosbag check` finds nothing to migrate; the md5sum is the same either way (checked).
            known = ros1_message_definition(msgtype)
            msgdef, md5sum = self.typestore.generate_msgdef(msgtype)
            if known is not None and known[1] == md5sum:
                msgdef = known[0]
            return self._writer.add_connection(
                topic, msgtype, msgdef=msgdef, md5sum=md5sum, callerid="/lasertherm", latching=0
            )
        return self._writer.add_connection(topic, msgtype, typestore=self.typestore)

    def _write(
        self, topic: str, msgtype: str, stamp_ns: int, msg: Any, receive_ns: int | None = None
    ) -> None:
        conn = self._conns.get(topic)
        if conn is None:
            conn = self._add_connection(topic, msgtype)
            self._conns[topic] = conn
        elif conn.msgtype != msgtype:
            raise InputError(f"topic {topic!r} already carries {conn.msgtype}, cannot write {msgtype}")
        if self._ros1:
            data = self.typestore.serialize_ros1(msg, msgtype)
        else:
            data = self.typestore.serialize_cdr(msg, msgtype)
        self._writer.write(conn, int(stamp_ns if receive_ns is None else receive_ns), data)

    def write_scan(self, topic: str, scan: LaserScan, receive_ns: int | None = None) -> None:
        n = scan.n_beams
        msg = self._msg(
            "sensor_msgs/msg/LaserScan",
            header=self._header(scan.stamp_ns, scan.frame_id, topic),
            angle_min=float(scan.angle_min),
            angle_max=float(scan.angle_min + (n - 1) * scan.angle_increment),
            angle_increment=float(scan.angle_increment),
            time_increment=float(scan.time_increment),
            scan_time=float(scan.scan_time),
            range_min=float(scan.range_min),
            range_max=float(scan.range_max) if np.isfinite(scan.range_max) else 1e9,
            ranges=np.asarray(scan.ranges, dtype=np.float32),
            intensities=np.asarray(scan.intensities, dtype=np.float32),
        )
        self._write(topic, "sensor_msgs/msg/LaserScan", scan.stamp_ns, msg, receive_ns)

    def write_multi_echo(self, topic: str, scan: MultiEchoScan, receive_ns: int | None = None) -> None:
        """A ``sensor_msgs/MultiEchoLaserScan`` (NaN echoes of a beam are left out)."""
        n = scan.n_beams
        echo_t = "sensor_msgs/msg/LaserEcho"
        r32 = np.asarray(scan.ranges, dtype=np.float32)
        i32 = np.asarray(scan.intensities, dtype=np.float32) if scan.intensities.shape[1] else None
        ranges, intens = [], []
        for i in range(n):
            ok = np.isfinite(r32[i])
            ranges.append(self._msg(echo_t, echoes=r32[i][ok]))
            intens.append(
                self._msg(echo_t, echoes=(i32[i][ok] if i32 is not None else np.zeros(0, np.float32)))
            )
        msg = self._msg(
            "sensor_msgs/msg/MultiEchoLaserScan",
            header=self._header(scan.stamp_ns, scan.frame_id, topic),
            angle_min=float(scan.angle_min),
            angle_max=float(scan.angle_min + (n - 1) * scan.angle_increment),
            angle_increment=float(scan.angle_increment),
            time_increment=0.0,
            scan_time=0.0,
            range_min=float(scan.range_min),
            range_max=float(scan.range_max) if np.isfinite(scan.range_max) else 1e9,
            ranges=ranges,
            intensities=intens,
        )
        self._write(topic, "sensor_msgs/msg/MultiEchoLaserScan", scan.stamp_ns, msg, receive_ns)

    def _write_pixels(
        self,
        topic: str,
        stamp_ns: int,
        frame_id: str,
        arr: npt.NDArray[Any],
        enc: str,
        *,
        receive_ns: int | None = None,
        big_endian: bool = False,
    ) -> None:
        a = np.ascontiguousarray(arr)
        h, w = a.shape[:2]
        order: Literal["<", ">"] = ">" if big_endian else "<"
        msg = self._msg(
            "sensor_msgs/msg/Image",
            header=self._header(stamp_ns, frame_id, topic),
            height=h,
            width=w,
            encoding=enc,
            is_bigendian=int(big_endian and a.dtype.itemsize > 1),
            step=int(a.strides[0]),
            data=np.frombuffer(a.astype(a.dtype.newbyteorder(order), copy=False).tobytes(), dtype=np.uint8),
        )
        self._write(topic, "sensor_msgs/msg/Image", stamp_ns, msg, receive_ns)

    def write_thermal(
        self,
        topic: str,
        frame: ThermalFrame,
        encoding: str = "mono16",
        thermal: ThermalEncoding | None = None,
        receive_ns: int | None = None,
        big_endian: bool = False,
    ) -> None:
        """Write a thermal frame as ``mono16`` or ``16UC1`` (raw counts by ``thermal``, default Optris; the
        encodings thermal drivers publish counts in) or ``32FC1`` (°C). ``big_endian``: the pixels' bytes
        most significant first (``is_bigendian`` 1), as some drivers send them."""
        if encoding in ("mono16", "16UC1"):
            arr: npt.NDArray[Any] = (thermal or ThermalEncoding()).encode(frame.temperature_c)
        elif encoding == "32FC1":
            arr = np.asarray(frame.temperature_c, dtype=np.float32)
        else:
            raise EncodingError(f"thermal frames are written as mono16, 16UC1 or 32FC1, not {encoding!r}")
        self._write_pixels(
            topic, frame.stamp_ns, frame.frame_id, arr, encoding, receive_ns=receive_ns, big_endian=big_endian
        )

    def write_image(self, topic: str, image: Image) -> None:
        self._write_pixels(topic, image.stamp_ns, image.frame_id, np.asarray(image.pixels), image.encoding)

    def write_camera_info(
        self, topic: str, camera: CameraModel, stamp_ns: int, frame_id: str, receive_ns: int | None = None
    ) -> None:
        assert camera.R_rect is not None
        assert camera.P is not None
        roi = self._msg(
            "sensor_msgs/msg/RegionOfInterest", x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        mats = {
            "D": np.asarray(camera.D, dtype=np.float64),
            "K": np.ravel(camera.K).astype(np.float64),
            "R": np.ravel(camera.R_rect).astype(np.float64),
            "P": np.ravel(camera.P).astype(np.float64),
        }
        if not self._ros1:
            mats = {k.lower(): v for k, v in mats.items()}
        msg = self._msg(
            "sensor_msgs/msg/CameraInfo",
            header=self._header(stamp_ns, frame_id, topic),
            height=camera.height,
            width=camera.width,
            distortion_model=camera.distortion_model,
            binning_x=0,
            binning_y=0,
            roi=roi,
            **mats,
        )
        self._write(topic, "sensor_msgs/msg/CameraInfo", stamp_ns, msg, receive_ns)

    def write_string(self, topic: str, stamp_ns: int, text: str) -> None:
        self._write(topic, "std_msgs/msg/String", stamp_ns, self._msg("std_msgs/msg/String", data=text))
