"""A recording of the rig as typed streams, whatever kind of bag holds it (:func:`open_recording`).

``open_recording(path)`` accepts a ROS 1 ``.bag``, a ROS 2 bag folder, its ``.db3`` / ``.mcap`` file or
``metadata.yaml`` (:func:`lasertherm.io.bags.open_bag`; a damaged bag is read as far as it goes). The
:class:`Recording` it returns gives each topic as an iterator of lasertherm's sensor types:

    rec = open_recording("calibration.bag")
    rec.topics()                                  # {"/scan": "sensor_msgs/msg/LaserScan", ...}
    for scan in rec.scans("/scan"): ...           # lasertherm.sensors.LaserScan
    for frame in rec.thermal("/thermal/image_raw"): ...   # ThermalFrame, °C
    for image in rec.images("/noir/image_raw"): ...       # Image, pixels as stored
    rec.camera_info("/thermal/camera_info")       # CameraModel of the first CameraInfo, or None

Every stream has its own reader, so two streams can be read side by side (``fuse`` reads frames and scans
at once) and a stream can be read again (the first stream takes the reader that read the topics, the others
open their own). Nothing is held in memory beyond the message being decoded. What
a damaged bag's readers had to skip is collected in :attr:`Recording.skipped` once a stream has been read
to its end.
"""

from __future__ import annotations

import os
import weakref
from collections.abc import Iterator, Sequence
from pathlib import Path

from lasertherm.errors import InputError
from lasertherm.geometry.camera import CameraModel
from lasertherm.io.bags import (
    CAMERA_INFO_TYPES,
    IMAGE_TYPES,
    SCAN_TYPES,
    BagReader,
    open_bag,
    require_topic,
)
from lasertherm.sensors import Image, LaserScan, ThermalEncoding, ThermalFrame

__all__ = ["Recording", "open_recording"]


class Recording:
    """A bag as typed streams (module docstring). Create with :func:`open_recording`.

    Attributes:
        path: the bag as given (a ROS 2 bag's file or folder).
        skipped: what the readers could not read (damaged bags), without repeats, in the order found.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.skipped: list[str] = []
        bag = open_bag(self.path)  # fails here, with the reason, if the bag cannot be opened at all
        try:
            self._topics = bag.topics()
            self._bag_path = bag.path  # as the readers name it (a ROS 2 bag: its folder)
            self._counts = {t: bag.message_count(t) for t in self._topics}
            self._note(bag)
        except BaseException:
            bag.close()
            raise
        # the reader that read the topics serves the first stream (an opening of a 10 s bag costs ≈ 10 ms:
        # reading its index); closed with the Recording if no stream takes it
        self._spare: list[BagReader] = [bag]
        weakref.finalize(self, _close_all, self._spare)

    def _reader(self) -> BagReader:
        """The spare reader if no stream has taken it yet, else a newly opened one."""
        try:
            return self._spare.pop()
        except IndexError:
            return open_bag(self.path)

    def __repr__(self) -> str:
        return f"Recording({str(self.path)!r}, {len(self._topics)} topics)"

    def _note(self, bag: BagReader) -> None:
        for reason in bag.skipped:
            if reason not in self.skipped:
                self.skipped.append(reason)

    def open(self) -> BagReader:
        """A low-level reader of the bag (a context manager; :class:`lasertherm.io.bags.BagReader`)."""
        return open_bag(self.path)

    def topics(self) -> dict[str, str]:
        """Topic -> message type (ROS 2 spelling, e.g. ``sensor_msgs/msg/Image``)."""
        return dict(self._topics)

    def message_count(self, topic: str) -> int:
        """Messages of ``topic`` in the bag's index (0 for a topic it does not have)."""
        return self._counts.get(topic, 0)

    def require(self, topic: str, msgtypes: Sequence[str]) -> None:
        """Raise :class:`lasertherm.errors.BagError` (naming the topics there are) unless ``topic`` exists
        with one of ``msgtypes``."""
        require_topic(self._topics, topic, msgtypes, self._bag_path)  # the topics read on opening

    def scans(self, topic: str = "/scan", progress: bool = False) -> Iterator[LaserScan]:
        """The laser scans of ``topic`` (header stamps; ranges as the driver gives them, REP-117)."""
        with self._reader() as bag:
            bag.require(topic, SCAN_TYPES)
            yield from bag.scans(topic, progress=progress)
            self._note(bag)

    def thermal(
        self,
        topic: str = "/thermal/image_raw",
        encoding: ThermalEncoding | None = None,
        progress: bool = False,
        camera: CameraModel | None = None,
        deferred: bool = False,
    ) -> Iterator[ThermalFrame]:
        """The thermal frames of ``topic`` in °C (``mono16`` / ``16UC1`` scaled by ``encoding``, default
        Optris; ``32FC1`` as is); see :meth:`lasertherm.io.bags.BagReader.thermal` (with ``camera``, a frame
        of another size is refused before its pixels are decoded; ``deferred``: decoded when first read)."""
        with self._reader() as bag:
            bag.require(topic, IMAGE_TYPES)
            yield from bag.thermal(topic, encoding, progress=progress, camera=camera, deferred=deferred)
            self._note(bag)

    def images(self, topic: str, progress: bool = False) -> Iterator[Image]:
        """The images of ``topic`` with their pixels as stored (8/16 bit, no temperature conversion)."""
        with self._reader() as bag:
            bag.require(topic, IMAGE_TYPES)
            yield from bag.images(topic, progress=progress)
            self._note(bag)

    def image_encoding(self, topic: str) -> str | None:
        """The encoding of the first message of an image topic (None if it has none)."""
        with self._reader() as bag:
            return bag.image_encoding(topic)

    def camera_info(self, topic: str) -> CameraModel | None:
        """The camera model of the first CameraInfo message of ``topic`` (None if it has no messages)."""
        with self._reader() as bag:
            bag.require(topic, CAMERA_INFO_TYPES)
            return bag.camera_info(topic)


def _close_all(readers: list[BagReader]) -> None:
    while readers:
        readers.pop().close()


def open_recording(path: str | os.PathLike[str] | Recording) -> Recording:
    """Open a bag of any kind as a :class:`Recording` (module docstring); a Recording is returned as is.

    Raises :class:`lasertherm.errors.BagError` if the path does not exist or is not a bag that can be read
    at all (a damaged one is read as far as it goes; see :attr:`Recording.skipped`).
    """
    if isinstance(path, Recording):
        return path
    if isinstance(path, str) and not path:
        raise InputError("no recording given; pass the path of a ROS 1 .bag or a ROS 2 bag")
    return Recording(path)
