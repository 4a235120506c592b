"""The one scan/frame pairing rule (lasertherm.fusion.pairing), synthetic stamps.

The streaming pairer must give what the whole-recording rule gives for every interleaving of the two
streams (that is what makes the live node equal to ``fuse``), and time going backwards must start afresh.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lasertherm.errors import InputError
from lasertherm.fusion.pairing import (
    Paired,
    StreamPairer,
    TimeJump,
    nearest_scan_index,
    pair_nearest,
)

MS = 1_000_000


@dataclass(frozen=True)
class Item:
    stamp_ns: int
    name: str = ""


def test_nearest_rule_tolerance_is_inclusive_and_ties_go_to_the_earlier_scan() -> None:
    stamps = [0, 20 * MS, 40 * MS, 60 * MS]
    assert nearest_scan_index(stamps, 29 * MS, 15 * MS) == 1
    assert nearest_scan_index(stamps, 31 * MS, 15 * MS) == 2
    assert nearest_scan_index(stamps, 30 * MS, 15 * MS) == 1  # tie: earlier scan
    assert nearest_scan_index(stamps[::-1], 30 * MS, 15 * MS) == 2  # the earlier stamp, whatever the order
    assert nearest_scan_index(stamps, 75 * MS, 15 * MS) == 3  # exactly at the tolerance
    assert nearest_scan_index(stamps, 75 * MS + 1, 15 * MS) is None
    assert nearest_scan_index([], 0, 15 * MS) is None
    assert nearest_scan_index([5, 5, 5], 5, 0) == 0  # equal stamps: the first
    for t in range(-20 * MS, 90 * MS, MS // 3):
        assert nearest_scan_index(stamps, t, 15 * MS, presorted=True) == nearest_scan_index(
            stamps, t, 15 * MS
        )
    with pytest.raises(InputError, match="tolerance"):
        nearest_scan_index(stamps, 0, -1)


def test_pair_nearest_and_frame_delay() -> None:
    scans = [Item(i * 20 * MS, f"s{i}") for i in range(5)]
    frames = [Item(41 * MS), Item(500 * MS), Item(59 * MS)]
    pairs = pair_nearest(scans, frames, 5 * MS)
    assert [(s.name, f.stamp_ns) for s, f in pairs] == [("s2", 41 * MS), ("s3", 59 * MS)]
    # A frame showing the world 38 ms before its stamp: 59 ms -> 21 ms -> the scan at 20 ms.
    delayed = pair_nearest(scans, frames, 5 * MS, frame_delay_ns=38 * MS)
    assert [s.name for s, _ in delayed] == ["s0", "s1"]


def _stream(
    pairer: StreamPairer[Item, Item], events: list[tuple[str, Item]]
) -> list[Paired[Item, Item] | TimeJump]:
    out: list[Paired[Item, Item] | TimeJump] = []
    for kind, item in events:
        out += pairer.add_scan(item) if kind == "scan" else pairer.add_frame(item)
    return out + pairer.flush()


@settings(max_examples=150, deadline=None)
@given(
    scan_gaps=st.lists(st.integers(1, 40), min_size=0, max_size=40),
    frame_gaps=st.lists(st.integers(1, 120), min_size=1, max_size=15),
    frame_offset=st.integers(-60, 60),
    tolerance=st.integers(0, 25),
    context=st.sampled_from([0, 10, 25]),
    seed=st.integers(0, 2**31),
)
def test_streaming_equals_the_whole_recording_rule_for_any_interleaving(
    scan_gaps: list[int], frame_gaps: list[int], frame_offset: int, tolerance: int, context: int, seed: int
) -> None:
    scans, t = [], 0
    for k, g in enumerate(scan_gaps):
        t += g * MS
        scans.append(Item(t, f"s{k}"))
    frames, t = [], frame_offset * MS
    for k, g in enumerate(frame_gaps):
        t += g * MS
        frames.append(Item(t, f"f{k}"))
    expected = {f.name: s.name for s, f in pair_nearest(scans, frames, tolerance * MS)}
    # A random interleaving that keeps each stream's order (what two subscriptions deliver).
    rng = random.Random(seed)
    events = [("scan", s) for s in scans] + [("frame", f) for f in frames]
    rng.shuffle(events)
    order = {"scan": iter(scans), "frame": iter(frames)}
    events = [(kind, next(order[kind])) for kind, _ in events]
    got = _stream(StreamPairer(tolerance * MS, keep_ns=10**12, context_ns=context * MS), events)
    assert all(isinstance(e, Paired) for e in got)
    paired = [e for e in got if isinstance(e, Paired)]
    assert [e.frame.name for e in paired] == [f.name for f in frames]  # frame order, every frame once
    assert {e.frame.name: e.scan.name for e in paired if e.scan is not None} == expected
    # The frame's other scans: every scan within the context of the paired one, whatever the arrival order.
    for e in paired:
        if e.scan is not None:
            within = [
                (abs(s.stamp_ns - e.scan.stamp_ns), k, s.name)
                for k, s in enumerate(scans)
                if s is not e.scan and abs(s.stamp_ns - e.scan.stamp_ns) <= context * MS
            ]
            kept = sorted(within)[:16]  # at most max_context (16), the nearest in stamp
            want = [name for _, _, name in sorted(kept, key=lambda t: t[1])]
            assert [c.name for c in e.context] == want


def test_context_is_capped_at_the_nearest_scans() -> None:
    # A driver that stamps every scan alike: without the cap every frame would carry the whole buffer.
    pairer: StreamPairer[Item, Item] = StreamPairer(5 * MS, context_ns=50 * MS, max_context=4)
    events = [("scan", Item(0, f"z{i}")) for i in range(40)]
    events += [("scan", Item(d * MS, f"d{d}")) for d in (-3, 2, 7, 30)]
    events = [events[-4], *events[:-4], *events[-3:]]  # one early arrival, the rest in order
    got = [e for e in _stream(pairer, [*events, ("frame", Item(0, "f"))]) if isinstance(e, Paired)]
    assert len(got) == 1 and got[0].scan is not None
    assert got[0].scan.name == "z0"  # nearest, ties to the earlier arrival
    assert [c.name for c in got[0].context] == ["z1", "z2", "z3", "z4"]  # the 4 nearest, arrival order
    uncapped: StreamPairer[Item, Item] = StreamPairer(5 * MS, context_ns=50 * MS)
    few = [("scan", Item(d * MS, f"d{d}")) for d in (-40, -20, 0, 20, 40, 60)]
    got = [e for e in _stream(uncapped, [*few, ("frame", Item(1 * MS, "f"))]) if isinstance(e, Paired)]
    assert [c.name for c in got[0].context] == ["d-40", "d-20", "d20", "d40"]


def test_a_frame_is_decided_by_the_first_scan_beyond_its_window() -> None:
    p: StreamPairer[Item, Item] = StreamPairer(15 * MS)
    assert p.add_scan(Item(0, "a")) == []
    assert p.add_frame(Item(10 * MS, "f")) == []
    assert p.add_scan(Item(20 * MS, "b")) == []  # 20 <= 10 + 15: a nearer scan may still come
    (ev,) = p.add_scan(Item(40 * MS, "c"))
    assert isinstance(ev, Paired) and ev.scan is not None and ev.scan.name == "a"
    assert p.pending == 0


def test_jump_back_in_time_flushes_resets_and_pairs_the_second_pass_like_the_first() -> None:
    scans = [Item(i * 20 * MS, f"s{i}") for i in range(50)]
    frames = [Item(7 * MS + i * 100 * MS, f"f{i}") for i in range(10)]
    events = sorted(
        [("scan", s) for s in scans] + [("frame", f) for f in frames], key=lambda e: e[1].stamp_ns
    )
    once = _stream(StreamPairer(15 * MS), events)
    p: StreamPairer[Item, Item] = StreamPairer(15 * MS)
    twice = _stream(p, events + events)
    assert [type(e) for e in twice].count(TimeJump) == 1
    k = next(i for i, e in enumerate(twice) if isinstance(e, TimeJump))
    assert twice[:k] == once and twice[k + 1 :] == once
    jump = twice[k]
    assert isinstance(jump, TimeJump) and jump.to_ns < jump.from_ns
    assert "Detected jump back in time" in jump.message()
    assert p.time_jumps == 1
    # A step back within the tolerance is jitter, not a jump.
    q: StreamPairer[Item, Item] = StreamPairer(15 * MS)
    q.add_scan(Item(100 * MS))
    assert q.add_scan(Item(90 * MS)) == [] and q.time_jumps == 0


@settings(max_examples=50, deadline=None)
@given(
    scan_lag_ms=st.integers(0, 150),
    frame_lag_ms=st.integers(0, 150),
    context_ms=st.sampled_from([0, 25]),
)
def test_a_loop_restart_seen_first_on_either_stream_pairs_both_passes_alike(
    scan_lag_ms: int, frame_lag_ms: int, context_ms: int
) -> None:
    """`rosbag play -l`: each topic comes over its own connection, so the first messages of the new pass on
    one stream can arrive before the last ones of the old pass on the other. Both passes still pair as one
    pass alone, and the jump is reported once (before: the late old scan decided the new pass's first frame
    with no scan, and a second jump was reported)."""
    scans = [Item(i * 20 * MS, f"s{i}") for i in range(76)]
    frames = [Item(13 * MS + i * 100 * MS, f"f{i}") for i in range(15)]
    pass_ns = 1_500 * MS  # the loop starts again right after the last scan (1.48 s)

    def arrivals(n_passes: int) -> list[tuple[str, Item]]:
        timed = [
            (k * pass_ns + it.stamp_ns + lag * MS, kind, it)
            for k in range(n_passes)
            for kind, items, lag in (("scan", scans, scan_lag_ms), ("frame", frames, frame_lag_ms))
            for it in items
        ]
        return [(kind, it) for _, kind, it in sorted(timed, key=lambda e: e[0])]

    def pairer() -> StreamPairer[Item, Item]:
        return StreamPairer(15 * MS, context_ns=context_ms * MS)

    once = _stream(pairer(), arrivals(1))
    twice = _stream(pairer(), arrivals(2))
    jumps = [e for e in twice if isinstance(e, TimeJump)]
    assert len(jumps) == 1
    k = twice.index(jumps[0])
    assert twice[:k] == once and twice[k + 1 :] == once


def test_a_jump_on_one_stream_while_the_other_is_silent_completes() -> None:
    p: StreamPairer[Item, Item] = StreamPairer(15 * MS)
    for i in range(50):
        p.add_scan(Item(i * 20 * MS))
    p.add_frame(Item(990 * MS, "last"))  # waits for a scan after 1.005 s
    events = [e for i in range(60) for e in p.add_scan(Item(i * 20 * MS))]  # the scans restart; no frames
    assert [type(e) for e in events] == [Paired, TimeJump]  # once the new pass spans keep_ns (1 s)
    assert p.pending == 0
    q: StreamPairer[Item, Item] = StreamPairer(15 * MS)
    q.add_scan(Item(500 * MS))
    q.add_frame(Item(505 * MS, "f"))
    q.add_frame(Item(5 * MS, "new"))  # held back: the scans have not jumped yet
    assert q.pending == 2
    flushed = q.flush()  # the end of the streams finishes the jump
    assert [type(e) for e in flushed] == [Paired, TimeJump, Paired] and q.pending == 0


def test_clock_jump_clears_only_an_old_timeline() -> None:
    p: StreamPairer[Item, Item] = StreamPairer(15 * MS)
    p.add_scan(Item(5_000 * MS))
    p.add_frame(Item(5_010 * MS, "f"))
    ev = p.clock_jumped(5_020 * MS, 0)
    assert isinstance(ev[0], Paired) and isinstance(ev[-1], TimeJump) and p.pending == 0
    p.add_scan(Item(10 * MS))
    assert p.clock_jumped(20 * MS, 0) == []  # the buffers already hold the new timeline


def test_bounded_memory() -> None:
    p: StreamPairer[Item, Item] = StreamPairer(15 * MS, max_pending=3)
    decided = [e for k in range(10) for e in p.add_frame(Item(k * 100 * MS))]  # no scans at all
    assert len(decided) == 7 and p.pending == 3
    assert all(isinstance(e, Paired) and e.scan is None for e in decided)
    q: StreamPairer[Item, Item] = StreamPairer(15 * MS, max_scans=300)
    for k in range(1000):
        q.add_scan(Item(k * 20 * MS))
    assert len(q._scans) == 300  # no frame yet: at most max_scans
    q.add_frame(Item(1000 * 20 * MS))
    for k in range(1000, 1200):
        q.add_scan(Item(k * 20 * MS))
        q.add_frame(Item(k * 20 * MS + 7 * MS))
    assert len(q._scans) <= 52  # frames in step: 1 s of 50 Hz scans


def test_frames_lagging_the_scans_still_find_them() -> None:
    """A burst (rosbag play -r 20): the thermal stream arrives seconds (of stamps) after the scans."""
    scans = [Item(k * 20 * MS, f"s{k}") for k in range(500)]  # 10 s
    frames = [Item(k * 100 * MS + 7 * MS, f"f{k}") for k in range(90)]
    p: StreamPairer[Item, Item] = StreamPairer(15 * MS)
    events = [e for s in scans for e in p.add_scan(s)]  # every scan first, then the frames
    events += [e for f in frames for e in p.add_frame(f)] + p.flush()
    got = {e.frame.name: e.scan.name for e in events if isinstance(e, Paired) and e.scan is not None}
    assert got == {f.name: s.name for s, f in pair_nearest(scans, frames, 15 * MS)} and len(got) == 90
