"""ROS 1 and ROS 2 bags without ROS, through `rosbags`.

Reading: :func:`open_bag` opens a ROS 1 ``.bag``, a ROS 2 bag folder (sqlite3 ``.db3`` or ``.mcap``
storage) or a bare ``.db3`` / ``.mcap`` file of one. Messages stream one by one in bag order (a 2 GB bag is
never loaded into memory) and are converted to lasertherm's types (:mod:`lasertherm.sensors`), stamped with
their *header* stamp in integer nanoseconds. A bag the indexed reader cannot open, or that breaks off, is read
record by record as far as it goes (:mod:`.ros1_salvage`, :mod:`.ros2_salvage`).

This module holds the path checks and the reader. The message conversions are in :mod:`.bag_messages`,
writing (:class:`BagWriter`, atomic: the bag appears under its name only when it was closed without error)
in :mod:`.bag_writer`; both are re-exported here, so ``from lasertherm.io.bags import ...`` keeps working.
"""

from __future__ import annotations

import contextlib
import os
import stat
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from tqdm import tqdm

from lasertherm.errors import BagError, EncodingError, InputError
from lasertherm.geometry.camera import CameraModel, camera_from_camera_info
from lasertherm.io import ros1_salvage, ros2_salvage
from lasertherm.io.bag_messages import (
    CAMERA_INFO_TYPES,
    IMAGE_TYPES,
    MAX_IMAGE_PIXELS,
    SCAN_TYPES,
    header_stamp_ns,
    image_array,
    multi_echo_from_msg,
    scan_from_msg,
)
from lasertherm.io.bag_writer import BAG_FORMATS, BagFormat, BagWriter, ros1_message_definition
from lasertherm.io.multi_echo_wire import (
    MULTI_ECHO_ROS1_MD5,
    MULTI_ECHO_ROS2_RIHS01,
    MultiEchoWire,
    read_multi_echo_cdr,
    read_multi_echo_ros1,
)
from lasertherm.io.ros1_reader import Ros1Reader
from lasertherm.io.wire_readers import (
    IMAGE_ROS1_MD5,
    IMAGE_ROS2_RIHS01,
    LASER_SCAN_ROS1_MD5,
    LASER_SCAN_ROS2_RIHS01,
    read_image_cdr,
    read_image_ros1,
    read_laser_scan_cdr,
    read_laser_scan_ros1,
)
from lasertherm.sensors import Image, LaserScan, ThermalEncoding, ThermalFrame, decode_thermal

__all__ = [
    "BAG_FORMATS",
    "CAMERA_INFO_TYPES",
    "IMAGE_TYPES",
    "MAX_IMAGE_PIXELS",
    "SCAN_TYPES",
    "BagFormat",
    "BagReader",
    "BagWriter",
    "check_bag_path",
    "header_stamp_ns",
    "image_array",
    "multi_echo_from_msg",
    "open_bag",
    "ros1_message_definition",
    "scan_from_msg",
]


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


def _is_bag_path(path: Path) -> bool:
    return path.suffix == ".bag" and path.is_file()


def require_topic(topics: dict[str, str], topic: str, msgtypes: Sequence[str], bag_path: Path) -> None:
    """:meth:`BagReader.require` on a bag's ``topics`` (``{topic: msgtype}``) read before: raise
    :class:`BagError` (listing the topics present) unless ``topic`` exists with one of ``msgtypes``."""
    if topic not in topics:
        present = ", ".join(f"{t} ({m.rsplit('/', 1)[-1]})" for t, m in sorted(topics.items())) or "none"
        raise BagError(f"topic {topic!r} is not in bag {str(bag_path)!r}; topics present: {present}")
    if topics[topic] not in msgtypes:
        raise BagError(
            f"topic {topic!r} carries {topics[topic]}, expected {' or '.join(msgtypes)}; pick another topic"
        )


def _open_reader(p: Path, any_reader: Any) -> Any:
    """A ROS 1 ``.bag`` file with its definitions: :class:`.ros1_reader.Ros1Reader` (its message types kept
    for the process); anything else: rosbags' ``AnyReader``, open."""
    if p.suffix == ".bag" and p.is_file():
        r1 = Ros1Reader(p)
        if r1.usable:
            return r1
        r1.close()
    reader = any_reader([p])
    reader.open()
    return reader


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
            self._reader = _open_reader(p, AnyReader)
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
        require_topic(self.topics(), topic, msgtypes, self.path)

    # ---- streaming ---------------------------------------------------------------------------------
    def raw_messages(
        self,
        topic: str,
        msgtypes: Sequence[str],
        progress: bool = False,
        wire: Callable[[bytes], Any] | None = None,
    ) -> Iterator[Any]:
        """Deserialised messages of ``topic`` in bag order. Unreadable messages are skipped and counted in
        :attr:`skipped`; a bag that breaks off ends the stream with a note in :attr:`skipped`.
        ``wire``: reads a message's serialised bytes in place of the deserialiser (:meth:`scans`)."""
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
                        yield wire(raw) if wire else self._salvage.deserialize(raw, msgtype)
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
                            yield from self._decode(topic, n, *held, wire)
                            held = None
                        yield from self._continue_salvaged(topic, n, total, last_ns, None, wire)
                    break
                except Exception as err:
                    if held is not None:
                        self.skipped.append(
                            f"{topic}: message {n} dropped: it was read just before the damage"
                        )
                        held = None
                        n -= 1
                    yield from self._continue_salvaged(topic, n, total, last_ns, err, wire)
                    break
                if held is not None:
                    yield from self._decode(topic, n, *held, wire)
                n += 1
                last_ns = int(t_ns)
                held = (conn, raw)
                bar.update(1)
            if held is not None:
                yield from self._decode(topic, n, *held, wire)
        finally:
            bar.close()

    def _decode(
        self, topic: str, n: int, conn: Any, raw: bytes, wire: Callable[[bytes], Any] | None
    ) -> Iterator[Any]:
        try:
            msg = wire(raw) if wire else self._reader.deserialize(raw, conn.msgtype)
        except Exception as err:
            self.skipped.append(f"{topic}: message {n} undecodable ({type(err).__name__})")
            return
        yield msg

    def _continue_salvaged(
        self,
        topic: str,
        n: int,
        total: int,
        last_ns: int | None,
        err: Exception | None,
        wire: Callable[[bytes], Any] | None,
    ) -> Iterator[Any]:
        """The indexed reader broke off after ``n`` messages: walk the file record by record for the
        messages received after ``last_ns`` (those the indexed reader did not reach)."""
        salvage = _open_salvage(self.path, self.path)
        got = 0
        if salvage is not None:
            for raw, msgtype in salvage.messages(topic, after_ns=last_ns):
                try:
                    msg = wire(raw) if wire else salvage.deserialize(raw, msgtype)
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
        """Laser scans of ``topic`` as :class:`LaserScan` (header stamps). A ``MultiEchoLaserScan`` topic of
        the standard definition is read from the serialised bytes (:mod:`.multi_echo_wire`: the same scans,
        without a ``LaserEcho`` object per beam)."""
        for msg in self.raw_messages(topic, SCAN_TYPES, progress, self._multi_echo_wire(topic)):
            try:
                yield msg.scan() if isinstance(msg, MultiEchoWire) else scan_from_msg(msg)
            except InputError as err:
                self.skipped.append(f"{topic}: invalid scan ({err})")

    def _multi_echo_wire(self, topic: str) -> Callable[[bytes], Any] | None:
        """The wire reader of a scan ``topic``: :mod:`.multi_echo_wire`'s when all its connections are
        ``MultiEchoLaserScan`` of the layout it reads, :mod:`.wire_readers`' for the standard ``LaserScan``
        (the same scans without a ``LaserEcho`` object per beam, or without building rosbags' deserialiser
        on every opening); None otherwise (the deserialiser reads it)."""
        return self._wire(topic, "sensor_msgs/msg/MultiEchoLaserScan", MULTI_ECHO_ROS1_MD5,
                          MULTI_ECHO_ROS2_RIHS01, read_multi_echo_ros1, read_multi_echo_cdr) or self._wire(
            topic, "sensor_msgs/msg/LaserScan", LASER_SCAN_ROS1_MD5, LASER_SCAN_ROS2_RIHS01,
            read_laser_scan_ros1, read_laser_scan_cdr,
        )  # fmt: skip

    def _image_wire(self, topic: str) -> Callable[[bytes], Any] | None:
        """The wire reader of an image ``topic`` of the standard ``sensor_msgs/Image`` (None otherwise)."""
        return self._wire(
            topic, "sensor_msgs/msg/Image", IMAGE_ROS1_MD5, IMAGE_ROS2_RIHS01, read_image_ros1, read_image_cdr
        )

    def _wire(
        self,
        topic: str,
        msgtype: str,
        ros1_md5: str,
        ros2_rihs01: str,
        ros1: Callable[[bytes], Any],
        cdr: Callable[[bytes], Any],
    ) -> Callable[[bytes], Any] | None:
        """``ros1`` / ``cdr`` when every connection of ``topic`` is ``msgtype`` of the definition with that
        digest (ROS 1: its md5sum; ROS 2: CDR, and that type hash where the bag stores one), else None."""
        every = self._salvage.connections.values() if self._salvage is not None else self._reader.connections
        conns = [c for c in every if c.topic == topic]
        if not conns or any(c.msgtype != msgtype for c in conns):
            return None
        if self.is_ros1:
            md5s = {getattr(c, "digest", None) or getattr(c, "md5sum", "") for c in conns}
            return ros1 if md5s == {ros1_md5} else None
        for c in conns:
            digest = str(getattr(c, "digest", "") or "")
            if getattr(getattr(c, "ext", None), "serialization_format", "cdr") != "cdr" or (
                digest.startswith("RIHS01_") and digest != ros2_rihs01
            ):
                return None
        return cdr

    def thermal(
        self,
        topic: str = "/thermal/image_raw",
        thermal: ThermalEncoding | None = None,
        progress: bool = False,
        camera: CameraModel | None = None,
        deferred: bool = False,
    ) -> Iterator[ThermalFrame]:
        """Thermal frames of ``topic`` in °C (``mono16``/``16UC1`` via ``thermal``, default Optris;
        ``32FC1`` as is). With ``camera``, a frame of another size raises :class:`CameraModelError` before
        its pixels are decoded. Any other encoding raises :class:`EncodingError` — on the first frame; a later
        frame that cannot be decoded (a damaged message) is skipped and noted in :attr:`skipped`.
        ``deferred``: ``mono16`` / ``16UC1`` frames are :meth:`ThermalFrame.deferred` (decoded when their
        °C are first read, or by a frame worker); the same values."""
        n_ok = 0
        wire = self._image_wire(topic)
        for k, msg in enumerate(self.raw_messages(topic, IMAGE_TYPES, progress, wire), start=1):
            if camera is not None:  # before any pixel array is built (a 10000x10000 frame: no 1.9 GB)
                camera.with_size_check(int(msg.width), int(msg.height), "the thermal frames")
            stamp_ns, frame_id = header_stamp_ns(msg.header), str(msg.header.frame_id)
            try:
                arr, enc = image_array(msg)
                if deferred and enc.lower() in ("mono16", "16uc1") and arr.dtype.name == "uint16":
                    frame = ThermalFrame.deferred(stamp_ns, arr, thermal or ThermalEncoding(), frame_id)
                else:
                    # decode's pixels are this frame's alone (32FC1: a view of the message, copied by adopt)
                    frame = ThermalFrame.adopt(stamp_ns, decode_thermal(arr, enc, thermal), frame_id)
            except EncodingError as err:
                if n_ok == 0:
                    raise  # the stream itself is unusable (wrong topic or encoding)
                self.skipped.append(f"{topic}: frame {k} skipped ({err})")
                continue
            n_ok += 1
            yield frame

    def images(self, topic: str, progress: bool = False) -> Iterator[Image]:
        """Images of ``topic`` as :class:`Image` (pixels as stored, no temperature conversion)."""
        n_ok = 0
        wire = self._image_wire(topic)
        for k, msg in enumerate(self.raw_messages(topic, IMAGE_TYPES, progress, wire), start=1):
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
        for msg in self.raw_messages(topic, IMAGE_TYPES, wire=self._image_wire(topic)):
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
