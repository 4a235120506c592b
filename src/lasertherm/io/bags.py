"""ROS 1 and ROS 2 bags without ROS, through `rosbags`.

Reading: :func:`open_bag` opens a ROS 1 ``.bag``, a ROS 2 bag folder (sqlite3 ``.db3`` or ``.mcap``
storage) or a bare ``.db3`` / ``.mcap`` file of one. Messages stream one by one in bag order (a 2 GB bag is
never loaded into memory) and are converted to lasertherm's types (:mod:`lasertherm.sensors`), stamped with
their *header* stamp in integer nanoseconds.

Writing: :class:`BagWriter` writes the same types to any of the three kinds, atomically (the bag appears
under its name only when it was closed without error).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from lasertherm.errors import BagError, EncodingError, InputError
from lasertherm.geometry.camera import CameraModel, camera_from_camera_info
from lasertherm.io import ros1_salvage, ros2_salvage
from lasertherm.sensors import Image, LaserScan, MultiEchoScan, ThermalEncoding, ThermalFrame, decode_thermal

BagFormat = Literal["bag", "db3", "mcap"]
BAG_FORMATS: tuple[str, ...] = ("bag", "db3", "mcap")

SCAN_TYPES = ("sensor_msgs/msg/LaserScan", "sensor_msgs/msg/MultiEchoLaserScan")
IMAGE_TYPES = ("sensor_msgs/msg/Image",)
CAMERA_INFO_TYPES = ("sensor_msgs/msg/CameraInfo",)

_DTYPES: dict[str, tuple[Any, int]] = {
    "mono8": (np.uint8, 1),
    "8uc1": (np.uint8, 1),
    "mono16": (np.uint16, 1),
    "16uc1": (np.uint16, 1),
    "32fc1": (np.float32, 1),
    "bgr8": (np.uint8, 3),
    "rgb8": (np.uint8, 3),
    "8uc3": (np.uint8, 3),
}


#: Largest image a bag may hold (pixels): refused before any pixel array is built (docs/bad-input.md).
MAX_IMAGE_PIXELS = 40_000_000


def check_bag_path(path: str | os.PathLike[str]) -> None:
    """Refuse, before any reader touches it, a bag path that is not a regular file or folder (a FIFO would
    block, ``/dev/zero`` never ends), and a ROS 2 folder whose ``metadata.yaml`` is a YAML bomb or names
    storage files outside the folder (``../../other.db3``). Raises :class:`BagError`."""
    from lasertherm.io.files import safe_load_limited

    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError as err:
        raise BagError(f"bag {str(p)!r} does not exist; check the path") from err
    except OSError as err:
        from lasertherm.io.files import describe_os_error

        raise BagError(describe_os_error(err, "cannot read bag")) from err
    if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
        raise BagError(
            f"bag {str(p)!r} is not a regular file or folder (a FIFO, device or socket); "
            "give a bag file on disk"
        )
    folder = p if stat.S_ISDIR(st.st_mode) else p.parent
    if not stat.S_ISDIR(st.st_mode) and p.suffix not in (".db3", ".mcap") and p.name != "metadata.yaml":
        return  # a ROS 1 .bag: a single file
    for f in folder.iterdir() if folder.is_dir() else ():
        if f.suffix in (".db3", ".mcap", ".yaml") and not (f.is_file() or f.is_dir()):
            raise BagError(
                f"{str(f)!r} in the bag folder is not a regular file (a FIFO or device); remove it"
            )
    meta = folder / "metadata.yaml"
    if not meta.is_file():
        return
    try:
        raw = meta.read_bytes() if meta.stat().st_size <= 16 * 1024 * 1024 else None
        if raw is None:
            raise BagError(f"{str(meta)!r} is larger than 16 MB; it is not a rosbag2 metadata file")
        info = safe_load_limited(raw.decode("utf-8"))
    except (InputError, UnicodeDecodeError) as err:
        if isinstance(err, BagError):
            raise
        raise BagError(f"{str(meta)!r} is refused: {err}") from err
    except Exception:
        return  # not valid YAML: the readers report it (or salvage the storage files)
    files = _metadata_files(info)
    root = os.path.realpath(folder)
    for name in files:
        target = os.path.realpath(os.path.join(root, name))
        if os.path.isabs(name) or os.path.commonpath([root, target]) != root:
            raise BagError(
                f"{str(meta)!r} names storage file {name!r}, which is outside the bag folder; a bag reads "
                "only its own folder: fix relative_file_paths or copy the file into the folder"
            )


def _metadata_files(info: Any) -> list[str]:
    """``relative_file_paths`` and ``files[].path`` of a parsed metadata.yaml (strings only)."""
    if not isinstance(info, dict):
        return []
    bag = info.get("rosbag2_bagfile_information")
    if not isinstance(bag, dict):
        return []
    names = [str(n) for n in bag.get("relative_file_paths") or [] if isinstance(n, str | bytes | int)]
    for f in bag.get("files") or []:
        if isinstance(f, dict) and isinstance(f.get("path"), str):
            names.append(f["path"])
    return names


def header_stamp_ns(header: Any) -> int:
    """Integer ns of a header stamp: rosbags / ROS 2 (``sec``, ``nanosec``) or rospy (``secs``, ``nsecs``)."""
    st = header.stamp
    if hasattr(st, "secs"):
        return int(st.secs) * 1_000_000_000 + int(st.nsecs)
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


def image_array(msg: Any) -> tuple[npt.NDArray[Any], str]:
    """The pixel array ``(H, W)`` or ``(H, W, 3)`` of a ``sensor_msgs/Image`` and its encoding.

    Handles ``step`` padding and big-endian 16-bit data. Raises :class:`EncodingError` for an unknown
    encoding or a data size that does not match ``height * step``.
    """
    enc = str(msg.encoding)
    key = enc.lower()
    if key not in _DTYPES:
        raise EncodingError(
            f"image encoding {enc!r} is not supported; use one of mono8, mono16, 16UC1, 32FC1, bgr8, rgb8"
        )
    dtype, channels = _DTYPES[key]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h * w > MAX_IMAGE_PIXELS:
        raise EncodingError(
            f"image message declares {w}x{h} pixels, more than the {MAX_IMAGE_PIXELS // 1_000_000} MP any "
            "thermal or NoIR camera makes; the bag is damaged or not a camera recording"
        )
    itemsize = np.dtype(dtype).itemsize
    data = np.asarray(msg.data, dtype=np.uint8)
    if h <= 0 or w <= 0 or step < w * channels * itemsize or data.size < h * step:
        raise EncodingError(
            f"image message of {data.size} bytes does not hold {w}x{h} {enc} pixels (step {step})"
        )
    rows = data[: h * step].reshape(h, step)[:, : w * channels * itemsize]
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    arr = np.ascontiguousarray(rows).view(dt).reshape(h, w, channels) if channels > 1 else None
    if arr is None:
        arr = np.ascontiguousarray(rows).view(dt).reshape(h, w)
    return arr.astype(np.dtype(dtype).newbyteorder("="), copy=False), enc


def _is_bag_path(path: Path) -> bool:
    return path.suffix == ".bag" and path.is_file()


class BagReader:
    """A bag opened for reading. Use :func:`open_bag`; see the module docstring."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        from rosbags.highlevel import AnyReader

        p = Path(path)
        check_bag_path(p)
        if p.is_file() and (p.suffix in (".db3", ".mcap") or p.name == "metadata.yaml"):
            p = p.parent  # a ROS 2 bag is its folder (metadata.yaml + storage files)
        self.path = p
        self.skipped: list[str] = []
        self._salvage: _Salvage | ros2_salvage.Ros2Salvage | None = None
        try:
            self._reader = AnyReader([p])
            self._reader.open()
        except Exception as err:  # rosbags raises several unrelated types for broken files
            detail = str(err).splitlines()[0] if str(err) else ""
            salvage = _open_salvage(p, Path(path))
            if salvage is None:
                why = (
                    ""
                    if p.suffix == ".bag"
                    else ros2_salvage.diagnose(Path(path) if Path(path).is_file() else p)
                )
                raise BagError(
                    f"cannot read bag {str(path)!r} ({type(err).__name__}: {detail}"
                    + (f"; {why}" if why else "")
                    + "); is it a complete ROS 1 .bag or ROS 2 bag folder?"
                ) from err
            self._salvage = salvage
            if not self.complete and Path(path).suffix == ".mcap" and Path(path).is_file():
                # a standalone .mcap: "no metadata.yaml" is not the damage; what was lost is
                self.skipped.append(f"bag is damaged: {salvage.stop_reason or 'unreadable records'}")
            elif not self.complete:
                self.skipped.append(
                    f"bag is damaged ({detail}); read {salvage.fraction:.0%} of it, up to where it breaks off"
                    + (f" ({salvage.stop_reason})" if salvage.stop_reason else "")
                )
        if self._salvage is not None:
            self.is_ros1 = self._salvage.is_ros1
        else:
            self.is_ros1 = not bool(getattr(self._reader, "is2", False))

    # ---- context manager ---------------------------------------------------------------------------
    def __enter__(self) -> BagReader:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        if self._salvage is None:
            with contextlib.suppress(Exception):
                self._reader.close()

    # ---- metadata ----------------------------------------------------------------------------------
    def topics(self) -> dict[str, str]:
        """``{topic: msgtype}`` of every topic in the bag (msgtype in ROS 2 form ``pkg/msg/Name``)."""
        if self._salvage is not None:
            return {c.topic: c.msgtype for c in self._salvage.connections.values()}
        return {c.topic: c.msgtype for c in self._reader.connections}

    def message_count(self, topic: str) -> int:
        if self._salvage is not None:
            return sum(c.msgcount for c in self._salvage.connections.values() if c.topic == topic)
        return sum(int(c.msgcount) for c in self._reader.connections if c.topic == topic)

    @property
    def complete(self) -> bool:
        """False only when data was lost. A standalone ``.mcap`` file (no ``metadata.yaml`` beside it), which
        is read record by record, is complete when it reads to its end with every chunk CRC right."""
        return self._salvage is None or bool(getattr(self._salvage, "complete", False))

    @property
    def damaged(self) -> bool:
        """True if data was lost (truncated or cut-off recording, corrupted chunks); the reasons are in
        :attr:`skipped`."""
        return not self.complete

    @property
    def start_ns(self) -> int:
        if self._salvage is not None:
            return self._salvage.start_ns
        return int(self._reader.start_time)

    @property
    def end_ns(self) -> int:
        if self._salvage is not None:
            return self._salvage.end_ns
        return int(self._reader.end_time)

    def require(self, topic: str, msgtypes: Sequence[str]) -> None:
        """Raise :class:`BagError` (listing the topics present) unless ``topic`` exists with one of
        ``msgtypes``."""
        topics = self.topics()
        if topic not in topics:
            present = ", ".join(f"{t} ({m.rsplit('/', 1)[-1]})" for t, m in sorted(topics.items())) or "none"
            raise BagError(f"topic {topic!r} is not in bag {str(self.path)!r}; topics present: {present}")
        if topics[topic] not in msgtypes:
            raise BagError(
                f"topic {topic!r} carries {topics[topic]}, expected {' or '.join(msgtypes)}; "
                "pick another topic"
            )

    # ---- streaming ---------------------------------------------------------------------------------
    def raw_messages(self, topic: str, msgtypes: Sequence[str], progress: bool = False) -> Iterator[Any]:
        """Deserialised messages of ``topic`` in bag order. Unreadable messages are skipped and counted in
        :attr:`skipped`; a bag that breaks off ends the stream with a note in :attr:`skipped`."""
        self.require(topic, msgtypes)
        total = self.message_count(topic)
        bar = tqdm(total=total, desc=topic, unit="msg", disable=not progress, leave=False)
        n = 0  # messages read (tqdm does not count when disabled)
        if self._salvage is not None:
            try:
                for raw, msgtype in self._salvage.messages(topic):
                    n += 1
                    bar.update(1)
                    try:
                        yield self._salvage.deserialize(raw, msgtype)
                    except Exception as err:
                        self.skipped.append(f"{topic}: message {n} undecodable ({type(err).__name__})")
            finally:
                bar.close()
            return
        conns = [c for c in self._reader.connections if c.topic == topic]
        it = self._reader.messages(connections=conns)
        last_ns: int | None = None
        # A message is handed out only once the next one was read: when the reader breaks off, the
        # message read just before the damage may itself be damaged (no checksum) and is dropped.
        held: tuple[Any, bytes] | None = None
        try:
            while True:
                try:
                    conn, t_ns, raw = next(it)
                except StopIteration:
                    if n < total:  # the index lists more messages than the reader delivered
                        if held is not None:
                            yield from self._decode(topic, n, *held)
                            held = None
                        yield from self._continue_salvaged(topic, n, total, last_ns, None)
                    break
                except Exception as err:
                    if held is not None:
                        self.skipped.append(
                            f"{topic}: message {n} dropped: it was read just before the damage"
                        )
                        held = None
                        n -= 1
                    yield from self._continue_salvaged(topic, n, total, last_ns, err)
                    break
                if held is not None:
                    yield from self._decode(topic, n, *held)
                n += 1
                last_ns = int(t_ns)
                held = (conn, raw)
                bar.update(1)
            if held is not None:
                yield from self._decode(topic, n, *held)
        finally:
            bar.close()

    def _decode(self, topic: str, n: int, conn: Any, raw: bytes) -> Iterator[Any]:
        try:
            msg = self._reader.deserialize(raw, conn.msgtype)
        except Exception as err:
            self.skipped.append(f"{topic}: message {n} undecodable ({type(err).__name__})")
            return
        yield msg

    def _continue_salvaged(
        self, topic: str, n: int, total: int, last_ns: int | None, err: Exception | None
    ) -> Iterator[Any]:
        """The indexed reader broke off after ``n`` messages: walk the file record by record for the
        messages received after ``last_ns`` (those the indexed reader did not reach)."""
        salvage = _open_salvage(self.path, self.path)
        got = 0
        if salvage is not None:
            for raw, msgtype in salvage.messages(topic, after_ns=last_ns):
                try:
                    msg = salvage.deserialize(raw, msgtype)
                except Exception as err2:
                    self.skipped.append(f"{topic}: message {n + got + 1} undecodable ({type(err2).__name__})")
                    continue
                got += 1
                yield msg
        lost = max(total - n - got, 0)
        self.skipped.append(
            f"{topic}: bag is damaged after {n} of {total} messages "
            f"({type(err).__name__ if err is not None else 'reader stopped early'}); "
            f"read {got} more record by record, {lost} lost"
            + (f" ({salvage.stop_reason})" if salvage is not None and salvage.stop_reason else "")
        )

    def scans(self, topic: str = "/scan", progress: bool = False) -> Iterator[LaserScan]:
        """Laser scans of ``topic`` as :class:`LaserScan` (header stamps)."""
        for msg in self.raw_messages(topic, SCAN_TYPES, progress):
            try:
                yield scan_from_msg(msg)
            except InputError as err:
                self.skipped.append(f"{topic}: invalid scan ({err})")

    def thermal(
        self,
        topic: str = "/thermal/image_raw",
        thermal: ThermalEncoding | None = None,
        progress: bool = False,
        camera: CameraModel | None = None,
    ) -> Iterator[ThermalFrame]:
        """Thermal frames of ``topic`` in °C (``mono16``/``16UC1`` via ``thermal``, default Optris;
        ``32FC1`` as is). With ``camera``, a frame of another size raises :class:`CameraModelError` before
        its pixels are decoded. Any other encoding raises :class:`EncodingError` — on the first frame; a later
        frame that cannot be decoded (a damaged message) is skipped and noted in :attr:`skipped`."""
        n_ok = 0
        for k, msg in enumerate(self.raw_messages(topic, IMAGE_TYPES, progress), start=1):
            if camera is not None:  # before any pixel array is built (a 10000x10000 frame: no 1.9 GB)
                camera.with_size_check(int(msg.width), int(msg.height), "the thermal frames")
            try:
                arr, enc = image_array(msg)
                temps = decode_thermal(arr, enc, thermal)
            except EncodingError as err:
                if n_ok == 0:
                    raise  # the stream itself is unusable (wrong topic or encoding)
                self.skipped.append(f"{topic}: frame {k} skipped ({err})")
                continue
            n_ok += 1
            yield ThermalFrame(header_stamp_ns(msg.header), temps, str(msg.header.frame_id))

    def images(self, topic: str, progress: bool = False) -> Iterator[Image]:
        """Images of ``topic`` as :class:`Image` (pixels as stored, no temperature conversion)."""
        n_ok = 0
        for k, msg in enumerate(self.raw_messages(topic, IMAGE_TYPES, progress), start=1):
            try:
                arr, enc = image_array(msg)
            except EncodingError as err:
                if n_ok == 0:
                    raise  # the stream itself is unusable
                self.skipped.append(f"{topic}: image {k} skipped ({err})")
                continue
            n_ok += 1
            yield Image(header_stamp_ns(msg.header), arr, enc, str(msg.header.frame_id))

    def image_encoding(self, topic: str) -> str | None:
        """Encoding of the first message of an image topic (None if it has no messages)."""
        for msg in self.raw_messages(topic, IMAGE_TYPES):
            return str(msg.encoding)
        return None

    def camera_info(self, topic: str) -> CameraModel | None:
        """The camera model of the first CameraInfo message of ``topic`` (None if it has no messages)."""
        for msg in self.raw_messages(topic, CAMERA_INFO_TYPES):
            return camera_from_camera_info(msg)
        return None


class _Salvage:
    """Index-free reading of a damaged ROS 1 bag (see :mod:`lasertherm.io.ros1_salvage`)."""

    def __init__(self, path: Path, state: ros1_salvage.SalvageScan, start_ns: int, end_ns: int) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.path = path
        self.connections = state.connections
        self.stop_reason = state.stop_reason
        self.fraction = state.bytes_read / max(state.file_size, 1)
        self.start_ns, self.end_ns = start_ns, end_ns
        self.typestore = get_typestore(Stores.ROS1_NOETIC)

    @classmethod
    def try_open(cls, path: Path) -> _Salvage | None:
        state: ros1_salvage.SalvageScan | None = None
        start, end, n = 0, 0, 0
        for st, _conn, stamp, _raw in ros1_salvage.walk(path):
            state = st
            start = stamp if n == 0 else min(start, stamp)
            end = max(end, stamp)
            n += 1
        if state is None or n == 0:
            return None
        return cls(path, state, start, end)

    is_ros1 = True

    def messages(self, topic: str, after_ns: int | None = None) -> Iterator[tuple[bytes, str]]:
        for _st, conn, stamp, raw in ros1_salvage.walk(self.path):
            if conn is not None and conn.topic == topic and (after_ns is None or stamp > after_ns):
                yield bytes(raw), conn.msgtype

    def deserialize(self, raw: bytes, msgtype: str) -> Any:
        return self.typestore.deserialize_ros1(raw, msgtype)


def _open_salvage(p: Path, given: Path) -> _Salvage | ros2_salvage.Ros2Salvage | None:
    """A record-by-record reader for a bag the indexed reader cannot open (None if nothing is readable):
    a ROS 1 ``.bag`` file, or a ROS 2 folder / the bare ``.db3``/``.mcap`` file ``given``."""
    if p.suffix == ".bag" and p.is_file():
        return _Salvage.try_open(p)
    return ros2_salvage.Ros2Salvage.try_open(given if given.is_file() else p)


def open_bag(path: str | os.PathLike[str]) -> BagReader:
    """Open a bag for reading (context manager). Raises :class:`BagError` if it cannot be read."""
    return BagReader(path)


def multi_echo_from_msg(msg: Any) -> MultiEchoScan:
    """A :class:`MultiEchoScan` from a ``sensor_msgs/MultiEchoLaserScan`` (``ranges``: one ``LaserEcho``
    with ``echoes`` per beam; missing echoes are NaN)."""
    echoes = [np.asarray(e.echoes, dtype=np.float64) for e in msg.ranges]
    inten = [np.asarray(e.echoes, dtype=np.float64) for e in msg.intensities]
    n_e = max([e.size for e in echoes] + [1])
    r = np.full((len(echoes), n_e), np.nan)
    for i, e in enumerate(echoes):
        r[i, : e.size] = e
    it = np.zeros((len(echoes), n_e if len(inten) == len(echoes) else 0))
    if it.shape[1]:
        for i, e in enumerate(inten):
            it[i, : min(e.size, n_e)] = e[:n_e]
    return MultiEchoScan(
        stamp_ns=header_stamp_ns(msg.header),
        angle_min=float(msg.angle_min),
        angle_increment=float(msg.angle_increment),
        ranges=r,
        intensities=it,
        range_min=float(msg.range_min),
        range_max=float(msg.range_max),
        frame_id=str(msg.header.frame_id),
    )


def scan_from_msg(msg: Any) -> LaserScan:
    """A :class:`LaserScan` from a ``sensor_msgs/LaserScan`` (rosbags, ROS 2 or rospy message), or from a
    ``sensor_msgs/MultiEchoLaserScan``: per beam the echo on a solid surface, the last one
    (:meth:`MultiEchoScan.solid_echo`; smoke, dust and glass give the earlier echoes)."""
    if len(msg.ranges) and hasattr(msg.ranges[0], "echoes"):
        solid = multi_echo_from_msg(msg).solid_echo()
        return dataclasses.replace(
            solid,
            time_increment=_finite_or_zero(getattr(msg, "time_increment", 0.0)),
            scan_time=_finite_or_zero(getattr(msg, "scan_time", 0.0)),
        )
    return LaserScan(
        stamp_ns=header_stamp_ns(msg.header),
        angle_min=float(msg.angle_min),
        angle_increment=float(msg.angle_increment),
        ranges=np.asarray(msg.ranges, dtype=np.float64),
        intensities=np.asarray(msg.intensities, dtype=np.float64),
        range_min=float(msg.range_min),
        range_max=float(msg.range_max),
        frame_id=str(msg.header.frame_id),
        time_increment=_finite_or_zero(getattr(msg, "time_increment", 0.0)),
        scan_time=_finite_or_zero(getattr(msg, "scan_time", 0.0)),
    )


def _finite_or_zero(value: Any) -> float:
    """A message's ``time_increment``/``scan_time`` as a float; NaN/Inf (broken drivers) read as 0."""
    v = float(value)
    return v if np.isfinite(v) else 0.0


# ---- writing ---------------------------------------------------------------------------------------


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

    Use as a context manager. The receive time of each message is its header stamp.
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

    def _write(self, topic: str, msgtype: str, stamp_ns: int, msg: Any) -> None:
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
        self._writer.write(conn, int(stamp_ns), data)

    def write_scan(self, topic: str, scan: LaserScan) -> None:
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
        self._write(topic, "sensor_msgs/msg/LaserScan", scan.stamp_ns, msg)

    def write_multi_echo(self, topic: str, scan: MultiEchoScan) -> None:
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
        self._write(topic, "sensor_msgs/msg/MultiEchoLaserScan", scan.stamp_ns, msg)

    def _write_pixels(
        self, topic: str, stamp_ns: int, frame_id: str, arr: npt.NDArray[Any], enc: str
    ) -> None:
        a = np.ascontiguousarray(arr)
        h, w = a.shape[:2]
        msg = self._msg(
            "sensor_msgs/msg/Image",
            header=self._header(stamp_ns, frame_id, topic),
            height=h,
            width=w,
            encoding=enc,
            is_bigendian=0,
            step=int(a.strides[0]),
            data=np.frombuffer(a.astype(a.dtype.newbyteorder("<"), copy=False).tobytes(), dtype=np.uint8),
        )
        self._write(topic, "sensor_msgs/msg/Image", stamp_ns, msg)

    def write_thermal(
        self,
        topic: str,
        frame: ThermalFrame,
        encoding: str = "mono16",
        thermal: ThermalEncoding | None = None,
    ) -> None:
        """Write a thermal frame as ``mono16`` (raw counts by ``thermal``, default Optris) or ``32FC1``."""
        if encoding == "mono16":
            arr: npt.NDArray[Any] = (thermal or ThermalEncoding()).encode(frame.temperature_c)
        elif encoding == "32FC1":
            arr = np.asarray(frame.temperature_c, dtype=np.float32)
        else:
            raise EncodingError(f"thermal frames are written as mono16 or 32FC1, not {encoding!r}")
        self._write_pixels(topic, frame.stamp_ns, frame.frame_id, arr, encoding)

    def write_image(self, topic: str, image: Image) -> None:
        self._write_pixels(topic, image.stamp_ns, image.frame_id, np.asarray(image.pixels), image.encoding)

    def write_camera_info(self, topic: str, camera: CameraModel, stamp_ns: int, frame_id: str) -> None:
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
        self._write(topic, "sensor_msgs/msg/CameraInfo", stamp_ns, msg)

    def write_string(self, topic: str, stamp_ns: int, text: str) -> None:
        self._write(topic, "std_msgs/msg/String", stamp_ns, self._msg("std_msgs/msg/String", data=text))
