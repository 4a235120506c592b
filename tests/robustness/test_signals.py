"""Signals: SIGTERM, SIGHUP and SIGINT in the middle of ``fuse`` (JSONL + overlays + MCAP) stop it with one
line, status 128 + signal, no staged file left and the previous run's outputs untouched; a SIGKILLed
run's leftovers are recognised and removed by the next run; Ctrl-C while the command is still importing
is one line, never a traceback. Real processes (subprocess) on the simulated sessions (robust_sessions)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from robust_sessions import files_in

#: The children's first line: SIGINT, SIGHUP and SIGTERM at Python's defaults, as a terminal hands them to
#: a command. A suite started as a background job of a non-interactive shell (``.ci/run &``) hands its
#: children SIGINT ignored, one started under ``nohup`` SIGHUP ignored, and lasertherm keeps an ignored signal
#: ignored by design (``cli.interrupts.install``): those cases would then test nothing (and fail: rc 0).
SIGINT_AS_IN_A_TERMINAL = (
    "import signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "signal.signal(signal.SIGHUP, signal.SIG_DFL); signal.signal(signal.SIGTERM, signal.SIG_DFL)\n"
)

#: ``fuse`` with every fused frame slowed to 0.15 s, so that a signal surely lands mid-run.
SLOW_FUSE = (
    SIGINT_AS_IN_A_TERMINAL + "import sys, time\n"
    "import lasertherm.fusion.pipeline as p\n"
    "orig = p.FusionPipeline.process\n"
    "def slow(self, *a, **k):\n"
    "    time.sleep(0.15)\n"
    "    return orig(self, *a, **k)\n"
    "p.FusionPipeline.process = slow\n"
    "from lasertherm.cli.main import main\n"
    "sys.exit(main(sys.argv[1:]))\n"
)


def _start(sim: Any, tmp_path: Path, *extra: str, own_group: bool = False) -> subprocess.Popen[str]:
    argv = [
        "fuse",
        str(sim.fusion_bags["bag"]),
        "--camera",
        str(sim.thermal_yaml),
        "--extrinsics",
        str(sim.truth_extrinsics),
        "-o",
        str(tmp_path / "d.jsonl"),
        "--overlay-dir",
        str(tmp_path / "ov"),
        "--mcap",
        str(tmp_path / "f.mcap"),
        *extra,
    ]
    return subprocess.Popen(
        [sys.executable, "-c", SLOW_FUSE, *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=own_group,
    )


def _wait_for_staged_overlays(tmp_path: Path, proc: subprocess.Popen[str], n: int = 2) -> None:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        staged = [p for p in tmp_path.glob(".ov.lasertherm-*") if p.is_dir()]
        if staged and len(list(staged[0].glob("*.png"))) >= n:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("fuse never wrote an overlay")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_signal_mid_run_is_clean(sim: Any, tmp_path: Path, sig: signal.Signals) -> None:
    (tmp_path / "d.jsonl").write_text('{"old": "run"}\n')
    (tmp_path / "f.mcap").write_bytes(b"old mcap")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    proc = _start(sim, tmp_path)
    _wait_for_staged_overlays(tmp_path, proc)
    proc.send_signal(sig)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    word = "interrupted" if sig == signal.SIGINT else f"terminated ({sig.name})"
    assert lines == [f"lasertherm fuse: {'' if sig == signal.SIGINT else 'error: '}{word}"], err
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # nothing staged left


def _group(pgid: int) -> list[int]:
    """The processes of a process group (Linux: /proc/PID/stat, the field after the state)."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid:
            pids.append(int(stat.parent.name))
    return pids


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the frame worker runs on Linux only")
@pytest.mark.parametrize("to_group", [True, False], ids=["ctrl-c-to-group", "sigterm-to-fuse"])
def test_signal_with_a_frame_worker_stops_both(sim: Any, tmp_path: Path, to_group: bool) -> None:
    """Ctrl-C in a terminal reaches the whole foreground group, ``fuse`` and its frame worker: one line,
    status 130, nothing staged left, and no process of the group left; SIGTERM to ``fuse`` alone the same
    (its clean-up stops the worker)."""
    proc = _start(sim, tmp_path, "--workers", "1", own_group=True)
    _wait_for_staged_overlays(tmp_path, proc)
    assert len(_group(proc.pid)) == 2, _group(proc.pid)  # fuse and its worker
    if to_group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGTERM)
    _out, err = proc.communicate(timeout=60)
    sig = signal.SIGINT if to_group else signal.SIGTERM
    assert proc.returncode == 128 + sig, err
    word = "interrupted" if to_group else "error: terminated (SIGTERM)"
    assert [ln for ln in err.splitlines() if ln.strip()] == [f"lasertherm fuse: {word}"], err
    assert not [p for p in tmp_path.iterdir() if ".lasertherm-" in p.name]
    deadline = time.monotonic() + 10
    while _group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _group(proc.pid) == []


def test_sigkill_leftovers_are_cleaned_by_the_next_run(sim: Any, tmp_path: Path) -> None:
    proc = _start(sim, tmp_path)
    _wait_for_staged_overlays(tmp_path, proc)
    proc.kill()
    proc.communicate(timeout=60)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left and all(".lasertherm-" in n for n in left), left  # staged names carry the dead pid
    argv = ["fuse", str(sim.empty_bag), "--camera", str(sim.thermal_yaml)]
    argv += ["--extrinsics", str(sim.truth_extrinsics), "-o", str(tmp_path / "d.jsonl")]
    argv += ["--overlay-dir", str(tmp_path / "ov"), "--mcap", str(tmp_path / "f.mcap")]
    r = subprocess.run(
        [sys.executable, "-m", "lasertherm.cli.main", *argv],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "leftover" in r.stderr
    assert files_in(tmp_path) - {str(Path("ov") / p.name) for p in (tmp_path / "ov").iterdir()} == {
        "d.jsonl",
        "f.mcap",
        "ov",
    }


#: The ``lasertherm`` command up to lasertherm's first line (``import lasertherm``), then the rest of its
#: start-up (the imports of main() and the command: numpy, OpenCV, rosbags) and the command itself.
STARTING = (
    SIGINT_AS_IN_A_TERMINAL + "import sys\n"
    "sys.argv[0] = 'lasertherm'\n"
    "import lasertherm\n"
    "sys.stdout.write('lasertherm imported\\n'); sys.stdout.flush()\n"
    "from lasertherm.cli.main import main\n"
    "sys.exit(main(sys.argv[1:]))\n"
)


@pytest.mark.parametrize("delay", [0.0, 0.05, 0.15])
def test_ctrl_c_while_starting_is_one_line(sim: Any, delay: float) -> None:
    """A signal from lasertherm's first line on (Python's own start-up before it, a few tens of ms, is
    Python's) is one line, never a traceback."""
    proc = subprocess.Popen(
        [sys.executable, "-c", STARTING, "info", str(sim.fusion_bags["bag"])],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    assert proc.stdout.readline() == "lasertherm imported\n"
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=60)
    assert "Traceback" not in err, err
    assert len([ln for ln in err.splitlines() if ln.strip()]) <= 1, err
    assert proc.returncode in (0, 130), (proc.returncode, err)
