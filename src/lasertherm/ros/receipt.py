"""The live node's receive queue: messages as the subscriber callbacks got them, numbered in order of receipt.

The callbacks of ``rospy`` run in the threads that read the sockets; whatever they do delays reading, and at
``rosbag play -r 20`` what the player cannot send in time stays in its outgoing queues and is dropped when it
leaves at the bag's end. So the callbacks only :meth:`ReceiptQueue.put` each message (one number over all
topics, the same order as the queue's), and one reader thread (:func:`start_reader`) takes them in that order,
converts and pairs them (:class:`lasertherm.ros.node.FusionNode`). Pure (no ROS); tested without ROS.
"""

from __future__ import annotations

import itertools
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["Receipt", "ReceiptQueue", "start_reader"]


@dataclass(frozen=True)
class Receipt:
    """One received message: ``number`` (0, 1, ... over all topics, in order of receipt), ``kind`` (the
    topic's role, e.g. ``"scan"`` or ``"image"``) and the message as the callback got it."""

    number: int
    kind: str
    message: Any


class ReceiptQueue:
    """Thread-safe FIFO of :class:`Receipt`; :meth:`put` numbers and queues under one lock, so the numbers
    increase in the queue's order whichever callback thread puts."""

    def __init__(self) -> None:
        self._queue: queue.SimpleQueue[Receipt] = queue.SimpleQueue()
        self._numbers = itertools.count()
        self._lock = threading.Lock()

    def put(self, kind: str, message: Any) -> int:
        """Queue ``message``; returns its number."""
        with self._lock:
            n = next(self._numbers)
            self._queue.put(Receipt(n, kind, message))
        return n

    def get(self, timeout: float) -> Receipt | None:
        """The oldest receipt, or None after ``timeout`` s without one."""
        try:
            return self._queue.get(timeout=timeout)
        except queue.Empty:
            return None

    def empty(self) -> bool:
        return self._queue.empty()

    def qsize(self) -> int:
        return self._queue.qsize()


def start_reader(
    received: ReceiptQueue,
    handle: Callable[[Receipt], None],
    running: Callable[[], bool],
    name: str = "lasertherm-read",
    poll_s: float = 0.1,
) -> threading.Thread:
    """A daemon thread that calls ``handle`` on every receipt in order of receipt while ``running()``
    (checked at least every ``poll_s`` s). Raises in the thread (and stops) if a number comes out of
    order, which :meth:`ReceiptQueue.put` rules out."""

    def loop() -> None:
        last = -1
        while running():
            r = received.get(poll_s)
            if r is None:
                continue
            if r.number <= last:
                raise RuntimeError(f"receipt {r.number} after {last}: messages out of order")
            last = r.number
            handle(r)

    th = threading.Thread(target=loop, name=name, daemon=True)
    th.start()
    return th
