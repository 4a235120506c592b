"""A stream read ahead in a thread: a bag pass's thermal frames read and decoded while one is fused.

Reading a thermal frame from a bag (its chunk read, the message's bytes copied out) and decoding its
counts to °C (numpy over the whole frame) run mostly outside the GIL, ≈ 0.35 ms a frame; a thread that
reads the next frames while this one fuses takes them off the pass's path on a machine with a second core.
The frames come out in the same order, with the same pixels; an exception of the stream (an unusable
encoding, a frame of another size) is raised where the stream raised it, after the items before it.
Closing the generator (a run ended early, an error in the consumer) stops the thread and closes the
stream in it.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Generator, Iterator
from typing import Any, TypeVar

__all__ = ["read_ahead"]

T = TypeVar("T")

_END = object()


class _Raised:
    def __init__(self, err: BaseException) -> None:
        self.err = err


def _produce(make: Callable[[], Iterator[T]], q: queue.Queue[Any], stop: threading.Event) -> None:
    """The thread: ``make()``'s items into ``q``, then ``_END`` or the exception raised; the stream closed."""

    def put(item: Any) -> bool:
        while not stop.is_set():
            try:
                q.put(item, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    it: Iterator[T] | None = None
    try:
        it = make()
        for item in it:
            if not put(item):
                return
        put(_END)
    except BaseException as err:  # handed to the consumer, raised there
        put(_Raised(err))
    finally:
        close = getattr(it, "close", None)
        if close is not None:
            close()


def read_ahead(make: Callable[[], Iterator[T]], depth: int = 2) -> Generator[T, None, None]:
    """The items of ``make()``, read by a daemon thread up to ``depth`` items ahead of the consumer.

    ``make`` is called in the thread (the stream is opened, read and closed there)."""
    q: queue.Queue[Any] = queue.Queue(maxsize=max(int(depth), 1))
    stop = threading.Event()
    th = threading.Thread(target=_produce, args=(make, q, stop), name="lasertherm-read-ahead", daemon=True)
    th.start()
    try:
        while True:
            item = q.get()
            if item is _END:
                break
            if isinstance(item, _Raised):
                raise item.err
            yield item
    finally:
        stop.set()
        th.join()
