"""The fused stream as ROS 2 messages: what ``fuse --mcap`` writes and ``fuse --live`` serves (Foxglove).

One builder, :class:`FusionMessages`, turns each fused frame into CDR-serialised ROS 2 messages (rosbags'
Humble type store) on these channels, all with ``ros2msg`` schemas, so that one file (or one live
connection) shows everything in Foxglove:

- ``/fusion/scan`` (``sensor_msgs/msg/LaserScan``): the scan of the pair, as read (laser frame);
- ``/fusion/thermal/image`` (``sensor_msgs/msg/Image`` ``32FC1``): the thermal frame in °C (camera frame);
- ``/fusion/thermal/camera_info`` (``sensor_msgs/msg/CameraInfo``): the thermal camera model;
- ``/fusion/overlay`` (``sensor_msgs/msg/CompressedImage`` ``jpeg``/``png``, or ``Image`` ``bgr8`` with
  ``image_format="raw"``): the overlay picture;
- ``/fusion/detections`` (``std_msgs/msg/String``): the JSON line of ``fuse -o``;
- ``/fusion/markers`` (``visualization_msgs/msg/MarkerArray``): DELETEALL, then per person a cylinder
  standing on the floor and a label (laser frame);
- ``/tf_static`` (``tf2_msgs/msg/TFMessage``): the laser in the camera frame (``T_camera_laser``), once.

Frame names: the thermal images' and the scans' ``header.frame_id`` (checked by ROS's rules,
:func:`lasertherm.io.tf_export.frame_from_header`), else the names given (the extrinsics file's).

Person markers (:func:`person_markers`, also used by the ROS 1 node): a cylinder ``PERSON_HEIGHT_M`` tall
whose diameter is the person's width, touching the nearest body point along its bearing and **standing on the
floor**: the laser frame's z is up (REP-103) and the laser is ``laser_height_m`` above a level floor, so the
cylinder spans ``z = -laser_height_m`` to ``-laser_height_m + PERSON_HEIGHT_M``; the label floats above it.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from lasertherm.errors import InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.sensors import LaserScan, ThermalFrame

#: Height of a person's marker, metres.
PERSON_HEIGHT_M = 1.7
#: Default height of the scan plane above the floor, metres: a laser scanning at torso height, as the
#: simulator's rig (``lasertherm.sim.default_rig``, 1.0 m). Set it for your robot (``--laser-height``).
DEFAULT_LASER_HEIGHT_M = 1.0
#: A person without a range gets only a text label this far along its bearing, metres (no invented position).
NO_RANGE_LABEL_M = 1.5

SCAN_TOPIC = "/fusion/scan"
THERMAL_TOPIC = "/fusion/thermal/image"
CAMERA_INFO_TOPIC = "/fusion/thermal/camera_info"
OVERLAY_TOPIC = "/fusion/overlay"
DETECTIONS_TOPIC = "/fusion/detections"
MARKERS_TOPIC = "/fusion/markers"
TF_STATIC_TOPIC = "/tf_static"

#: Every channel and its message type (the overlay's type depends on the image format).
CHANNELS: dict[str, str] = {
    SCAN_TOPIC: "sensor_msgs/msg/LaserScan",
    THERMAL_TOPIC: "sensor_msgs/msg/Image",
    CAMERA_INFO_TOPIC: "sensor_msgs/msg/CameraInfo",
    OVERLAY_TOPIC: "sensor_msgs/msg/CompressedImage",
    DETECTIONS_TOPIC: "std_msgs/msg/String",
    MARKERS_TOPIC: "visualization_msgs/msg/MarkerArray",
    TF_STATIC_TOPIC: "tf2_msgs/msg/TFMessage",
}


@dataclass(frozen=True)
class PersonMarker:
    """What a person's markers show (``fuse --mcap``, ``--live`` and the ROS 1 node draw the same).

    Attributes:
        x, y: centre of the body cylinder in the laser frame, metres: ``(range + d/2) (cos b, sin b)``, i.e.
            the cylinder touches the nearest body point at bearing ``b``.
        z: centre height of the cylinder in the laser frame, metres: ``PERSON_HEIGHT_M / 2 - laser_height``
            (it stands on the floor).
        diameter: the cluster's width (at least 0.1 m), metres; height: ``PERSON_HEIGHT_M``.
        label_z: height of the text label, metres (0.2 m above the head).
        label: ``"#<track> <temperature> C <range> m"`` (``" (held <age> s)"`` after a range held in smoke).
        in_blind_zone: the person is closer than the camera's blind-zone range.
        has_range: False for a person seen only in the thermal image (``range_m`` null): then ``x, y`` is
            where its label goes, :data:`NO_RANGE_LABEL_M` along its bearing, and no body is drawn.
    """

    x: float
    y: float
    z: float
    diameter: float
    height: float
    label_z: float
    label: str
    in_blind_zone: bool
    has_range: bool = True


def person_markers(result: Any, laser_height_m: float = DEFAULT_LASER_HEIGHT_M) -> list[PersonMarker]:
    """The persons of a :class:`lasertherm.fusion.FusionResult` as marker descriptions (module docstring)."""
    if not (math.isfinite(laser_height_m) and 0.0 <= laser_height_m <= 10.0):
        raise InputError(f"laser height above the floor must be 0..10 m, got {laser_height_m}")
    out: list[PersonMarker] = []
    floor = -float(laser_height_m)
    for p in result.persons:
        c, s = math.cos(p.bearing_rad), math.sin(p.bearing_rad)
        if p.range_m is None:  # no range (smoke, below the scan plane): a label along the bearing only
            label = f"#{p.track_id} {p.temperature_c:.1f} C no range"
            x, y = NO_RANGE_LABEL_M * c, NO_RANGE_LABEL_M * s
            z = floor + PERSON_HEIGHT_M / 2
            out.append(PersonMarker(x, y, z, 0.0, PERSON_HEIGHT_M, z, label, False, has_range=False))
            continue
        rad = max(float(p.width_m or 0.1) / 2.0, 0.05)
        reach = float(p.range_m) + rad
        label = f"#{p.track_id} {p.temperature_c:.1f} C {p.range_m:.2f} m"
        age = float(getattr(p, "range_age_s", 0.0) or 0.0)
        if age > 0.0:  # a range held in dense smoke (docs/fusion.md): the label says how old it is
            label += f" (held {age:.1f} s)"
        out.append(
            PersonMarker(
                reach * c,
                reach * s,
                floor + PERSON_HEIGHT_M / 2,
                2 * rad,
                PERSON_HEIGHT_M,
                floor + PERSON_HEIGHT_M + 0.2,
                label,
                bool(p.in_blind_zone),
            )
        )
    return out


@functools.cache
def schema_text(msgtype: str) -> str:
    """The ``ros2msg`` schema text of a ROS 2 ``msgtype`` (its definition and those it depends on, as rosbags
    writes MCAP schemas)."""
    from rosbags.typesys import Stores, get_typestore

    text: str = get_typestore(Stores.ROS2_HUMBLE).generate_msgdef(msgtype, ros_version=2)[0]
    return text


@dataclass(frozen=True)
class Record:
    """One serialised message: ``topic``, ROS 2 ``msgtype``, log time (ns) and CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


class FusionMessages:
    """Builds the channels' messages (module docstring) for each fused frame.

    Args:
        camera: the thermal camera model (for ``camera_info``).
        T_camera_laser: the extrinsics (``/tf_static``).
        camera_frame, laser_frame: fixed frame names (``fuse --camera-frame/--laser-frame``); None: the first
            thermal image's / scan's ``header.frame_id``, else ``default_camera_frame`` /
            ``default_laser_frame`` (the extrinsics file's names, else ``thermal_optical_frame`` / ``laser``).
        laser_height_m: scan plane above the floor, metres (:data:`DEFAULT_LASER_HEIGHT_M`).
        image_format: the overlay as ``jpeg`` (default), ``png`` or ``raw`` (``bgr8`` Image).
    """

    def __init__(
        self,
        camera: CameraModel | None,
        T_camera_laser: RigidTransform,
        *,
        camera_frame: str | None = None,
        laser_frame: str | None = None,
        default_camera_frame: str = "thermal_optical_frame",
        default_laser_frame: str = "laser",
        laser_height_m: float = DEFAULT_LASER_HEIGHT_M,
        image_format: str = "jpeg",
    ) -> None:
        from rosbags.typesys import Stores, get_typestore

        from lasertherm.io.tf_export import validate_frame_id

        if image_format not in ("jpeg", "png", "raw"):
            raise InputError(f"MCAP image format must be jpeg, png or raw, not {image_format!r}")
        person_markers(_NoPersons, laser_height_m)  # validate the height
        self.camera = camera
        self.T_camera_laser = T_camera_laser
        self.camera_frame = validate_frame_id(camera_frame or default_camera_frame, "--camera-frame")
        self.laser_frame = validate_frame_id(laser_frame or default_laser_frame, "--laser-frame")
        self._fixed = (camera_frame is not None, laser_frame is not None)
        self.laser_height_m = float(laser_height_m)
        self.image_format = image_format
        self.ts = get_typestore(Stores.ROS2_HUMBLE)
        self._frames_named = False
        self._tf_sent = False

    # ---- channels ----------------------------------------------------------------------------------
    def channels(self) -> dict[str, str]:
        """``{topic: msgtype}`` of every channel."""
        out = dict(CHANNELS)
        if self.image_format == "raw":
            out[OVERLAY_TOPIC] = "sensor_msgs/msg/Image"
        return out

    def schema(self, msgtype: str) -> str:
        """The ``ros2msg`` schema text of ``msgtype`` (:func:`schema_text`)."""
        return schema_text(msgtype)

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

    def _rec(self, topic: str, msgtype: str, stamp_ns: int, msg: Any) -> Record:
        return Record(topic, msgtype, int(stamp_ns), bytes(self.ts.serialize_cdr(msg, msgtype)))

    def _vec3(self, msgtype: str, x: float, y: float, z: float) -> Any:
        return self._m(msgtype, x=float(x), y=float(y), z=float(z))

    def _name_frames(self, scan: LaserScan | None, frame: ThermalFrame | None) -> None:
        """Take the frame names from the first messages (``header.frame_id``), else keep the given ones."""
        if self._frames_named:
            return
        from lasertherm.io.tf_export import frame_from_header

        self._frames_named = True
        if frame is not None and not self._fixed[0]:
            self.camera_frame = frame_from_header(
                frame.frame_id, self.camera_frame, "thermal image", "--camera-frame"
            )
        if scan is not None and not self._fixed[1]:
            self.laser_frame = frame_from_header(scan.frame_id, self.laser_frame, "scan", "--laser-frame")
        if self.camera_frame == self.laser_frame:
            raise InputError(
                f"the scans and the thermal images are both in frame {self.camera_frame!r}; "
                "pass --camera-frame or --laser-frame"
            )

    def tf_static(self, stamp_ns: int) -> Record:
        """``/tf_static``: the laser in the camera frame."""
        q, t = self.T_camera_laser.as_quaternion(), self.T_camera_laser.t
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
        msg = self._m("tf2_msgs/msg/TFMessage", transforms=[tf])
        return self._rec(TF_STATIC_TOPIC, "tf2_msgs/msg/TFMessage", stamp_ns, msg)

    def scan_message(self, scan: LaserScan) -> Any:
        n = scan.n_beams
        return self._m(
            "sensor_msgs/msg/LaserScan",
            header=self._header(scan.stamp_ns, self.laser_frame),
            angle_min=float(scan.angle_min),
            angle_max=float(scan.angle_min + scan.angle_increment * (n - 1)),
            angle_increment=float(scan.angle_increment),
            time_increment=float(getattr(scan, "time_increment", 0.0)),
            scan_time=float(getattr(scan, "scan_time", 0.0)),
            range_min=float(scan.range_min),
            range_max=float(scan.range_max),
            ranges=np.asarray(scan.ranges, dtype=np.float32),
            intensities=np.asarray(scan.intensities, dtype=np.float32),
        )

    def thermal_message(self, frame: ThermalFrame) -> Any:
        t = np.ascontiguousarray(frame.temperature_c, dtype="<f4")
        h, w = t.shape
        return self._m(
            "sensor_msgs/msg/Image",
            header=self._header(frame.stamp_ns, self.camera_frame),
            height=h,
            width=w,
            encoding="32FC1",
            is_bigendian=0,
            step=4 * w,
            data=np.frombuffer(t.tobytes(), dtype=np.uint8),
        )

    def camera_info_message(self, stamp_ns: int) -> Any:
        cam = self.camera
        assert cam is not None
        roi = self._m(
            "sensor_msgs/msg/RegionOfInterest", x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        return self._m(
            "sensor_msgs/msg/CameraInfo",
            header=self._header(stamp_ns, self.camera_frame),
            height=int(cam.height),
            width=int(cam.width),
            distortion_model=str(cam.distortion_model),
            d=np.asarray(cam.D, dtype=np.float64).ravel(),
            k=np.asarray(cam.K, dtype=np.float64).ravel(),
            r=np.asarray(cam.R_rect, dtype=np.float64).ravel(),
            p=np.asarray(cam.P, dtype=np.float64).ravel(),
            binning_x=0,
            binning_y=0,
            roi=roi,
        )

    def overlay_message(self, stamp_ns: int, overlay_bgr: npt.NDArray[np.uint8]) -> tuple[str, Any]:
        img = np.ascontiguousarray(overlay_bgr, dtype=np.uint8)
        if self.image_format == "raw":
            h, w = img.shape[:2]
            return "sensor_msgs/msg/Image", self._m(
                "sensor_msgs/msg/Image",
                header=self._header(stamp_ns, self.camera_frame),
                height=h,
                width=w,
                encoding="bgr8",
                is_bigendian=0,
                step=int(img.strides[0]),
                data=np.frombuffer(img.tobytes(), dtype=np.uint8),
            )
        ext = ".jpg" if self.image_format == "jpeg" else ".png"
        params = [cv2.IMWRITE_JPEG_QUALITY, 90] if ext == ".jpg" else []
        ok, buf = cv2.imencode(ext, img, params)
        if not ok:
            raise InputError("could not encode the overlay picture")
        return "sensor_msgs/msg/CompressedImage", self._m(
            "sensor_msgs/msg/CompressedImage",
            header=self._header(stamp_ns, self.camera_frame),
            format=self.image_format,
            data=np.asarray(buf, dtype=np.uint8).ravel(),
        )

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
        pose = self._m(
            "geometry_msgs/msg/Pose",
            position=self._vec3("geometry_msgs/msg/Point", *xyz),
            orientation=self._m("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=0.0, w=1.0),
        )
        empty = np.zeros(0, dtype=np.uint8)
        return self._m(
            "visualization_msgs/msg/Marker",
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

    def markers_message(self, result: Any) -> Any:
        stamp = result.stamp_ns
        markers = [self._marker(stamp, 0, 3, (0, 0, 0), (1, 1, 1), (0, 0, 0, 0), action=3)]  # DELETEALL
        for k, pm in enumerate(person_markers(result, self.laser_height_m)):
            if not pm.has_range:
                markers.append(
                    self._marker(
                        stamp, 2 * k + 2, 9, (pm.x, pm.y, pm.label_z), (0.0, 0.0, 0.2), (0.4, 0.9, 1, 1),
                        text=pm.label,
                    )
                )  # fmt: skip
                continue
            rgba = (1.0, 0.1, 0.1, 0.8) if pm.in_blind_zone else (1.0, 0.55, 0.1, 0.8)
            body = (pm.x, pm.y, pm.z)
            markers.append(
                self._marker(stamp, 2 * k + 1, 3, body, (pm.diameter, pm.diameter, pm.height), rgba)
            )
            markers.append(
                self._marker(
                    stamp,
                    2 * k + 2,
                    9,
                    (pm.x, pm.y, pm.label_z),
                    (0.0, 0.0, 0.25),
                    (1, 1, 1, 1),
                    text=pm.label,
                )
            )
        return self._m("visualization_msgs/msg/MarkerArray", markers=markers)

    def frame(
        self,
        result: Any,
        overlay_bgr: npt.NDArray[np.uint8] | None = None,
        scan: LaserScan | None = None,
        frame: ThermalFrame | None = None,
    ) -> list[Record]:
        """Every channel's message for one fused frame (``/tf_static`` before the first), log time = the
        scan's stamp (``result.stamp_ns``)."""
        self._name_frames(scan, frame)
        stamp = int(result.stamp_ns)
        out: list[Record] = []
        if not self._tf_sent:
            out.append(self.tf_static(stamp))
            self._tf_sent = True
        if scan is not None:
            out.append(self._rec(SCAN_TOPIC, CHANNELS[SCAN_TOPIC], stamp, self.scan_message(scan)))
        if frame is not None:
            out.append(self._rec(THERMAL_TOPIC, CHANNELS[THERMAL_TOPIC], stamp, self.thermal_message(frame)))
            if self.camera is not None:
                info = self.camera_info_message(frame.stamp_ns)
                out.append(self._rec(CAMERA_INFO_TOPIC, CHANNELS[CAMERA_INFO_TOPIC], stamp, info))
        if overlay_bgr is not None:
            msgtype, msg = self.overlay_message(stamp, overlay_bgr)
            out.append(self._rec(OVERLAY_TOPIC, msgtype, stamp, msg))
        text = json.dumps(result.to_json_dict(), separators=(",", ":"))
        detections = self._m("std_msgs/msg/String", data=text)
        out.append(self._rec(DETECTIONS_TOPIC, CHANNELS[DETECTIONS_TOPIC], stamp, detections))
        out.append(self._rec(MARKERS_TOPIC, CHANNELS[MARKERS_TOPIC], stamp, self.markers_message(result)))
        return out


class _NoPersonsType:
    persons: Sequence[Any] = ()


_NoPersons = _NoPersonsType()
