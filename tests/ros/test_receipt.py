"""lasertherm.ros.receipt (no ROS) and the live node's use of it (ROS mocked): the subscriber callbacks only
queue, numbered in order of receipt over both topics; the reader thread converts and pairs in that order."""

from __future__ import annotations

import threading
import time
from typing import Any
from unittest.mock import MagicMock

import pytest

from lasertherm.ros.params import NodeParams
from lasertherm.ros.receipt import Receipt, ReceiptQueue, start_reader


def _wait(cond: Any, timeout: float = 10.0) -> None:
    t_end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < t_end, "timed out"
        time.sleep(0.005)


def test_numbers_follow_the_queue_order_whichever_thread_puts() -> None:
    """Two callback threads put at once: the numbers are 0..n-1, increasing in the order the reader gets
    them, and each thread's own messages keep their order."""
    q = ReceiptQueue()
    n_each = 2000

    def put(kind: str) -> None:
        for i in range(n_each):
            q.put(kind, i)

    threads = [threading.Thread(target=put, args=(k,)) for k in ("scan", "image")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert q.qsize() == 2 * n_each and not q.empty()
    got = [q.get(0.1) for _ in range(2 * n_each)]
    assert q.get(0.01) is None and q.empty()
    assert [r.number for r in got if r is not None] == list(range(2 * n_each))
    for kind in ("scan", "image"):
        assert [r.message for r in got if r is not None and r.kind == kind] == list(range(n_each))


def test_reader_handles_in_order_of_receipt_and_stops() -> None:
    q = ReceiptQueue()
    seen: list[Receipt] = []
    running = threading.Event()
    running.set()
    th = start_reader(q, seen.append, running.is_set, poll_s=0.01)
    for i in range(50):
        q.put("scan" if i % 3 else "image", i)
    _wait(lambda: len(seen) == 50)
    assert [r.message for r in seen] == list(range(50))
    assert [r.number for r in seen] == list(range(50))
    running.clear()
    th.join(timeout=5)
    assert not th.is_alive()


def _mock_node() -> Any:
    from lasertherm.ros.node import FusionNode
    from lasertherm.sim import default_rig

    ros = MagicMock()
    ros.rospy.get_param.side_effect = lambda name, default=None: default
    ros.rospy.is_shutdown.return_value = False
    params = NodeParams.from_getter(lambda k, d: d, {"extrinsics_file": "e", "pair_timeout": 0.2})
    rig = default_rig()
    return FusionNode(ros, params.with_frames(None, None), rig.thermal, rig.T_camera_laser)


def test_node_callbacks_only_queue_and_the_reader_converts_in_order_of_receipt(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """With the reader running, a callback converts nothing (the conversion runs in the reader thread) and
    the reader converts scans and frames in the order the callbacks got them, across both topics."""
    node = _mock_node()
    done: list[tuple[str, Any, str]] = []
    monkeypatch.setattr(
        node, "convert_scan_raw", lambda m: done.append(("scan", m, threading.current_thread().name))
    )
    monkeypatch.setattr(
        node, "convert_image", lambda m: done.append(("image", m, threading.current_thread().name))
    )
    # without the reader (the unit tests' way) the callback converts at once
    node.on_image("f-1")
    assert done == [("image", "f-1", threading.current_thread().name)]
    done.clear()
    gate = threading.Lock()
    gate.acquire()

    def first(m: Any) -> None:  # the reader is held on the first message while the callbacks go on
        with gate:
            done.append(("scan", m, threading.current_thread().name))

    monkeypatch.setattr(node, "convert_scan_raw", first)
    node.start_reader()
    sent = [("scan", "s0"), ("image", "f0"), ("scan", "s1"), ("scan", "s2"), ("image", "f1")]
    node.on_scan_raw("s0")
    _wait(lambda: node.backlog == 0)  # taken by the reader, which waits at the gate
    monkeypatch.setattr(
        node, "convert_scan_raw", lambda m: done.append(("scan", m, threading.current_thread().name))
    )
    for kind, m in sent[1:]:
        (node.on_scan_raw if kind == "scan" else node.on_image)(m)
    assert done == [] and node.backlog == 4  # the callbacks returned without converting
    gate.release()
    _wait(lambda: len(done) == len(sent))
    assert [(k, m) for k, m, _ in done] == sent
    assert {t for _, _, t in done} == {"lasertherm-read"}
    node.ros.rospy.is_shutdown.return_value = True


def test_pair_timeout_waits_for_the_scans_still_to_be_read() -> None:
    """``~pair_timeout`` flushes a waiting frame only when no received scan is left to read: a scan that
    arrived but is still queued may be the one the frame waits for."""
    from types import SimpleNamespace

    node = _mock_node()
    fused: list[Any] = []
    node.on_pair = lambda scan, frame, context=(): fused.append(frame.stamp_ns)
    node.pairer.add_scan(SimpleNamespace(stamp_ns=5_000_000_000))
    node.pairer.add_frame(SimpleNamespace(stamp_ns=5_010_000_000))  # waits for a scan after its window
    node._last_scan_wall = time.monotonic() - 1.0
    node._received.put("scan", "not yet read")
    node.tick()
    assert fused == [] and node.pairer.pending == 1
    assert node._received.get(0.1) is not None
    node.tick()
    assert fused == [5_010_000_000] and node.pairer.pending == 0
