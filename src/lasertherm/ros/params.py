"""The ROS 1 node's private parameters (``~name``): :class:`NodeParams`, their defaults and checks.

Read once at start-up through a getter (``rospy.get_param``) with command-line overrides; every value is
type-checked and range-checked here, so a bad parameter stops the node with one line before it subscribes.
Pure (no ROS). Re-exported by :mod:`lasertherm.ros.node`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from lasertherm.errors import InputError
from lasertherm.fusion.config import FusionConfig
from lasertherm.io.fusion_messages import DEFAULT_LASER_HEIGHT_M
from lasertherm.io.tf_export import DEFAULT_CAMERA_FRAME, DEFAULT_LASER_FRAME, validate_frame_id

#: The fusion's defaults (the node's ``~band_*`` / ``~hottest_window_c`` defaults are these).
_FUSION_DEFAULTS = FusionConfig()


@dataclass(frozen=True)
class NodeParams:
    """The node's private parameters (``~name``), with their defaults.

    Attributes:
        scan_topic: ``sensor_msgs/LaserScan`` or ``sensor_msgs/MultiEchoLaserScan`` input (the type is the
            publisher's; of a multi-echo scan each beam's echo on a solid surface, as ``fuse`` reads it).
        thermal_topic: ``sensor_msgs/Image`` input (mono16/16UC1 raw counts or 32FC1 °C).
        camera_info_topic: thermal ``sensor_msgs/CameraInfo`` (used when ``camera_file`` is empty).
        camera_file: ROS camera_calibration YAML of the thermal camera (takes precedence over the topic).
        extrinsics_file: extrinsics YAML with ``T_camera_laser`` (required).
        slop: seconds; the largest stamp difference of a scan/frame pair (``fuse --tolerance-ms``; the
            default is the same).
        queue_size: frames kept waiting for their scan (beyond that the oldest is paired at once).
        pair_timeout: seconds (wall clock) without a scan after which waiting frames are paired with the
            scans at hand (the end of a bag; a stalled laser).
        camera_frame, laser_frame: TF frame names; markers are stamped in ``laser_frame``. Empty (default):
            the names stored in the extrinsics file (``laser_in_camera``: ``calibrate-extrinsics`` takes
            them from the bag's ``header.frame_id``), else ``thermal_optical_frame`` / ``laser``.
        publish_overlay: publish ``~overlay`` (rendered only while someone subscribes to it).
        overlay_scale: integer upscaling of the thermal image in the overlay picture.
        publish_tf: publish the extrinsics on ``/tf_static``.
        tf_laser_is_parent: publish the camera as the child of the laser (``T_laser_camera``) instead of the
            laser as the child of the camera (``T_camera_laser``); a TF frame has one parent, so use this
            when the laser already hangs in the robot's tree (``base_link -> laser``).
        thermal_encoding: mono16 scale: ``optris``, ``lepton-centikelvin`` or ``SCALE,OFFSET``.
        camera_info_timeout: seconds to wait for the first CameraInfo.
        band_low_c, band_high_c: human surface-temperature band, °C (``fuse --band``).
        hottest_window_c: the paper's window below ``t_max`` for the hottest target, °C (``fuse --window``).
        thermal_latency: the camera's delay (``fuse --thermal-latency``): empty (pair by the stamps),
            seconds, ``auto`` (estimated on the first ``auto_latency_s`` seconds, nothing published before)
            or a file written by ``time-offset -o``.
        auto_latency_s: seconds of the warm-up for ``thermal_latency: auto``.
        laser_height_m: the scan plane's height above the floor, metres: the person markers stand on the
            floor (``fuse --laser-height``).
        live: ``[HOST:]PORT``: also serve the channels of ``fuse --mcap`` over the Foxglove WebSocket
            protocol (:class:`lasertherm.ros.live.LiveView`, as ``fuse --live``); empty: off.
    """

    scan_topic: str = "/scan"
    thermal_topic: str = "/thermal/image_raw"
    camera_info_topic: str = "/thermal/camera_info"
    camera_file: str = ""
    extrinsics_file: str = ""
    slop: float = FusionConfig.tolerance_ms / 1e3
    queue_size: int = 200
    pair_timeout: float = 2.0
    camera_frame: str = ""
    laser_frame: str = ""
    publish_overlay: bool = True
    overlay_scale: int = 2
    publish_tf: bool = True
    tf_laser_is_parent: bool = False
    thermal_encoding: str = "optris"
    camera_info_timeout: float = 10.0
    band_low_c: float = _FUSION_DEFAULTS.band_c[0]
    band_high_c: float = _FUSION_DEFAULTS.band_c[1]
    hottest_window_c: float = _FUSION_DEFAULTS.hottest_window_c
    thermal_latency: str = ""
    auto_latency_s: float = 10.0
    laser_height_m: float = DEFAULT_LASER_HEIGHT_M
    live: str = ""

    def fusion_config(self) -> Any:
        """The :class:`lasertherm.fusion.FusionConfig` of these parameters (defaults as ``fuse``)."""
        return FusionConfig(
            band_c=(self.band_low_c, self.band_high_c),
            hottest_window_c=self.hottest_window_c,
            tolerance_ms=self.slop * 1e3,
        )

    @classmethod
    def from_getter(
        cls, get: Callable[[str, Any], Any], overrides: Mapping[str, Any] | None = None
    ) -> NodeParams:
        """Read every field through ``get(name, default)`` (e.g. ``rospy.get_param("~" + name, default)``).

        ``overrides`` (command-line options) win over the getter where not None. Types are checked.
        """
        values: dict[str, Any] = {}
        for f in fields(cls):
            default = f.default
            if overrides and overrides.get(f.name) is not None:
                value = overrides[f.name]
            else:
                value = get(f.name, default)
            values[f.name] = _coerce(f.name, value, default)
        params = cls(**values)
        if not (params.slop > 0 and math.isfinite(params.slop)):
            raise InputError(f"~slop must be a positive number of seconds, got {params.slop}")
        if not (math.isfinite(params.laser_height_m) and 0.0 <= params.laser_height_m <= 10.0):
            raise InputError(f"~laser_height_m must be 0..10 m, got {params.laser_height_m}")
        if not (params.pair_timeout > 0 and math.isfinite(params.pair_timeout)):
            raise InputError(f"~pair_timeout must be a positive number of seconds, got {params.pair_timeout}")
        if not 1 <= params.overlay_scale <= 8:
            raise InputError(f"~overlay_scale must be an integer from 1 to 8, got {params.overlay_scale}")
        if params.queue_size < 1:
            raise InputError(f"~queue_size must be at least 1, got {params.queue_size}")
        if params.thermal_latency:
            from lasertherm.io.latency_yaml import parse_thermal_latency

            parse_thermal_latency(params.thermal_latency)  # refuses a bad value before anything runs
        if not (params.auto_latency_s > 0 and math.isfinite(params.auto_latency_s)):
            raise InputError(
                f"~auto_latency_s must be a positive number of seconds, got {params.auto_latency_s}"
            )
        if params.live:
            from lasertherm.ros.live import parse_address

            parse_address(params.live, "~live")
        if not params.extrinsics_file:
            raise InputError(
                "no extrinsics: set ~extrinsics_file (or --extrinsics) to a YAML with T_camera_laser"
            )
        for name in ("camera_frame", "laser_frame"):
            if getattr(params, name):
                validate_frame_id(getattr(params, name), f"~{name}")
        if params.camera_frame and params.camera_frame == params.laser_frame:
            raise InputError(f"~camera_frame and ~laser_frame are both {params.camera_frame!r}")
        return params

    def with_frames(self, camera_frame: str | None, laser_frame: str | None) -> NodeParams:
        """Fill empty ``camera_frame`` / ``laser_frame`` from the extrinsics file's names (None: not stored
        there), else the defaults ``thermal_optical_frame`` / ``laser``."""
        from dataclasses import replace

        camera = self.camera_frame or camera_frame or DEFAULT_CAMERA_FRAME
        laser = self.laser_frame or laser_frame or DEFAULT_LASER_FRAME
        if camera == laser:
            raise InputError(f"camera and laser frame are both {camera!r}; set ~camera_frame or ~laser_frame")
        return replace(self, camera_frame=camera, laser_frame=laser)


def _coerce(name: str, value: Any, default: Any) -> Any:
    try:
        if isinstance(default, bool):
            if isinstance(value, str):
                if value.lower() in ("true", "1", "yes"):
                    return True
                if value.lower() in ("false", "0", "no"):
                    return False
                raise ValueError(value)
            return bool(value)
        if isinstance(default, int):
            if isinstance(value, bool) or float(value) != int(value):
                raise ValueError(value)
            return int(value)
        if isinstance(default, float):
            return float(value)
        return str(value)
    except (TypeError, ValueError) as err:
        raise InputError(f"parameter ~{name} must be a {type(default).__name__}, got {value!r}") from err
