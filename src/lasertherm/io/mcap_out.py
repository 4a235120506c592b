"""Write fused results to one MCAP file that Foxglove opens (``lasertherm fuse --mcap fused.mcap``).

Topics (ROS 2 message types, CDR-encoded, ``ros2msg`` schemas embedded, written with the MCAP storage plugin
of ``rosbags``' rosbag2 writer; the ``.mcap`` is moved out of the temporary bag folder, so the output is a
single file):

- ``/fusion/overlay`` — ``sensor_msgs/msg/CompressedImage`` (``jpeg`` or ``png``) of the overlay picture
  (or ``sensor_msgs/msg/Image`` ``bgr8`` with ``image_format="raw"``), frame id = the thermal camera's.
- ``/fusion/detections`` — ``std_msgs/msg/String``, the same JSON object per frame as the JSONL output.
- ``/fusion/markers`` — ``visualization_msgs/msg/MarkerArray`` in the laser frame: per person a cylinder
  (diameter = width, behind the nearest point along its bearing) and a text label; a DELETEALL first.
- ``/tf_static`` — ``tf2_msgs/msg/TFMessage`` with the laser in the camera frame (``T_camera_laser``), so
  that a 3D panel can relate the markers to the camera.

Log times are the scan's header stamps. The file appears under its name only when complete (atomic).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError
from lasertherm.fusion.pipeline import FusionResult
from lasertherm.geometry.transforms import RigidTransform

OVERLAY_TOPIC = "/fusion/overlay"
DETECTIONS_TOPIC = "/fusion/detections"
MARKERS_TOPIC = "/fusion/markers"
#: a person without a range gets only a text label this far along its bearing (metres)
NO_RANGE_LABEL_M = 1.5
TF_STATIC_TOPIC = "/tf_static"


class FusionMcapWriter:
    """Context manager writing :class:`FusionResult` frames to an MCAP file (module docstring).

    Args:
        path: output ``.mcap`` file (must not exist as a directory).
        T_camera_laser: extrinsics, written once on ``/tf_static``.
        camera_frame, laser_frame: frame ids used in headers.
        image_format: ``jpeg`` (default), ``png`` or ``raw``.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        T_camera_laser: RigidTransform,
        camera_frame: str = "thermal",
        laser_frame: str = "laser",
        image_format: str = "jpeg",
    ) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        if image_format not in ("jpeg", "png", "raw"):
            raise InputError(f"MCAP image format must be jpeg, png or raw, not {image_format!r}")
        self.path = Path(path)
        if self.path.is_dir():
            raise InputError(f"MCAP output {str(self.path)!r} is a directory; give a file name")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.image_format = image_format
        self.camera_frame = camera_frame
        self.laser_frame = laser_frame
        self.T_camera_laser = T_camera_laser
        self.ts = get_typestore(Stores.ROS2_HUMBLE)
        self._tmpdir = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", dir=self.path.parent))
        self._bagdir = self._tmpdir / "bag"
        self._writer = Writer(self._bagdir, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns: dict[str, Any] = {}
        self._closed = False
        self._tf_written = False
        self.frames_written = 0

    def __enter__(self) -> FusionMcapWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    # ---- messages ----------------------------------------------------------------------------------
    def _m(self, msgtype: str, **fields: Any) -> Any:
        return self.ts.types[msgtype](**fields)

    def _header(self, stamp_ns: int, frame_id: str) -> Any:
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        return self._m(
            "std_msgs/msg/Header",
            stamp=self._m("builtin_interfaces/msg/Time", sec=sec, nanosec=nsec),
            frame_id=frame_id,
        )

    def _write(self, topic: str, msgtype: str, stamp_ns: int, msg: Any) -> None:
        conn = self._conns.get(topic)
        if conn is None:
            conn = self._writer.add_connection(topic, msgtype, typestore=self.ts)
            self._conns[topic] = conn
        self._writer.write(conn, int(stamp_ns), self.ts.serialize_cdr(msg, msgtype))

    def _vec3(self, msgtype: str, x: float, y: float, z: float) -> Any:
        return self._m(msgtype, x=float(x), y=float(y), z=float(z))

    def _marker(
        self,
        stamp_ns: int,
        mid: int,
        mtype: int,
        xyz: tuple[float, float, float],
        scale: tuple[float, float, float],
        rgba: tuple[float, float, float, float],
        text: str = "",
        action: int = 0,
    ) -> Any:
        M = self.ts.types["visualization_msgs/msg/Marker"]
        pose = self._m(
            "geometry_msgs/msg/Pose",
            position=self._vec3("geometry_msgs/msg/Point", *xyz),
            orientation=self._m("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=0.0, w=1.0),
        )
        empty = np.zeros(0, dtype=np.uint8)
        return M(
            header=self._header(stamp_ns, self.laser_frame),
            ns="persons",
            id=int(mid),
            type=int(mtype),
            action=int(action),
            pose=pose,
            scale=self._vec3("geometry_msgs/msg/Vector3", *scale),
            color=self._m("std_msgs/msg/ColorRGBA", r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
            lifetime=self._m("builtin_interfaces/msg/Duration", sec=0, nanosec=500_000_000),
            frame_locked=False,
            points=[],
            colors=[],
            texture_resource="",
            texture=self._m(
                "sensor_msgs/msg/CompressedImage", header=self._header(0, ""), format="", data=empty
            ),
            uv_coordinates=[],
            text=text,
            mesh_resource="",
            mesh_file=self._m("visualization_msgs/msg/MeshFile", filename="", data=empty),
            mesh_use_embedded_materials=False,
        )

    def _write_tf_static(self, stamp_ns: int) -> None:
        q = self.T_camera_laser.as_quaternion()
        t = self.T_camera_laser.t
        tf = self._m(
            "geometry_msgs/msg/TransformStamped",
            header=self._header(stamp_ns, self.camera_frame),
            child_frame_id=self.laser_frame,
            transform=self._m(
                "geometry_msgs/msg/Transform",
                translation=self._vec3("geometry_msgs/msg/Vector3", *t),
                rotation=self._m("geometry_msgs/msg/Quaternion", x=q[0], y=q[1], z=q[2], w=q[3]),
            ),
        )
        self._write(
            TF_STATIC_TOPIC,
            "tf2_msgs/msg/TFMessage",
            stamp_ns,
            self._m("tf2_msgs/msg/TFMessage", transforms=[tf]),
        )

    def write(self, result: FusionResult, overlay_bgr: npt.NDArray[np.uint8] | None) -> None:
        """Write one fused frame: the overlay picture (if given), the JSON detections and the markers."""
        stamp = result.stamp_ns
        if not self._tf_written:
            self._write_tf_static(stamp)
            self._tf_written = True
        if overlay_bgr is not None:
            img = np.ascontiguousarray(overlay_bgr, dtype=np.uint8)
            if self.image_format == "raw":
                h, w = img.shape[:2]
                msg = self._m(
                    "sensor_msgs/msg/Image",
                    header=self._header(stamp, self.camera_frame),
                    height=h,
                    width=w,
                    encoding="bgr8",
                    is_bigendian=0,
                    step=int(img.strides[0]),
                    data=np.frombuffer(img.tobytes(), dtype=np.uint8),
                )
                self._write(OVERLAY_TOPIC, "sensor_msgs/msg/Image", stamp, msg)
            else:
                ext = ".jpg" if self.image_format == "jpeg" else ".png"
                params = [cv2.IMWRITE_JPEG_QUALITY, 90] if ext == ".jpg" else []
                ok, buf = cv2.imencode(ext, img, params)
                if not ok:
                    raise InputError("could not encode the overlay picture")
                msg = self._m(
                    "sensor_msgs/msg/CompressedImage",
                    header=self._header(stamp, self.camera_frame),
                    format=self.image_format,
                    data=np.asarray(buf, dtype=np.uint8).ravel(),
                )
                self._write(OVERLAY_TOPIC, "sensor_msgs/msg/CompressedImage", stamp, msg)
        text = json.dumps(result.to_json_dict(), separators=(",", ":"))
        self._write(DETECTIONS_TOPIC, "std_msgs/msg/String", stamp, self._m("std_msgs/msg/String", data=text))
        markers = [self._marker(stamp, 0, 3, (0, 0, 0), (1, 1, 1), (0, 0, 0, 0), action=3)]  # DELETEALL
        for k, p in enumerate(result.persons):
            c, s = np.cos(p.bearing_rad), np.sin(p.bearing_rad)
            if p.range_m is None:  # no range: a label along the bearing only (no invented position)
                cx, cy = NO_RANGE_LABEL_M * c, NO_RANGE_LABEL_M * s
                label = f"#{p.track_id} {p.temperature_c:.1f} C no range"
                markers.append(
                    self._marker(
                        stamp, 2 * k + 2, 9, (cx, cy, 0.5), (0.0, 0.0, 0.2), (0.4, 0.9, 1, 1), text=label
                    )
                )
                continue
            rad = max((p.width_m or 0.1) / 2.0, 0.05)
            cx, cy = (p.range_m + rad) * c, (p.range_m + rad) * s
            rgba = (1.0, 0.55, 0.1, 0.8) if not p.in_blind_zone else (1.0, 0.1, 0.1, 0.8)
            markers.append(self._marker(stamp, 2 * k + 1, 3, (cx, cy, 0.0), (2 * rad, 2 * rad, 1.7), rgba))
            label = f"#{p.track_id} {p.temperature_c:.1f} C {p.range_m:.2f} m"
            markers.append(
                self._marker(stamp, 2 * k + 2, 9, (cx, cy, 1.0), (0.0, 0.0, 0.25), (1, 1, 1, 1), text=label)
            )
        arr = self._m("visualization_msgs/msg/MarkerArray", markers=markers)
        self._write(MARKERS_TOPIC, "visualization_msgs/msg/MarkerArray", stamp, arr)
        self.frames_written += 1

    # ---- finishing ---------------------------------------------------------------------------------
    def close(self) -> None:
        """Finish the file and move it to ``path``."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.close()
            files = sorted(self._bagdir.glob("*.mcap"))
            if len(files) != 1:
                raise InputError(f"MCAP writer produced {len(files)} files, expected one")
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
