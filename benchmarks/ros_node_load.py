"""The ROS 1 node under load: `rosbag play -r RATE` of a simulated fusion bag into the node, at default
parameters, against a real roscore (Debian ROS 1). Prints per rate: frames in the bag, lines the node
published, how many equal `fuse`'s lines byte for byte, and the wall time.

Simulated data: ``lasertherm.sim.simulate_fusion`` (default rig, scenario "persons", seed 0: one person
walking 0.5..10 m, 50 Hz scans with 3600 beams, 10 Hz thermal frames). Run:
``.venv/bin/python benchmarks/ros_node_load.py [--rates 1,5,20] [--duration 13.8]``.

Processes (roscore, roslaunch, the recorder of tests/ros/test_ros1_node.py) run in their own process groups
and are stopped by this script.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "ros"))
from test_ros1_node import (  # noqa: E402
    LAUNCH_FILE,
    LAUNCH_PACKAGE,
    NODE_NAME,
    Processes,
    _free_port,
    _wait_master,
)

from lasertherm.cli.main import main as cli  # noqa: E402
from lasertherm.io.extrinsics_yaml import extrinsics_to_dict, save_extrinsics  # noqa: E402
from lasertherm.io.sessions import write_session  # noqa: E402
from lasertherm.ros.node import make_launch_package  # noqa: E402
from lasertherm.sim import default_rig  # noqa: E402
from lasertherm.sim.sessions import simulate_fusion  # noqa: E402


def _recording(tmp: Path, duration: float | None) -> tuple[Any, Any, Path, list[str]]:
    """The simulated bag, its extrinsics file (frame names from the bag) and `fuse`'s lines for it."""
    rig = default_rig()
    session = simulate_fusion(rig, scenario="persons", seed=0, duration_s=duration)
    files = write_session(session, tmp, "bag", name="persons")
    ext = tmp / "extrinsics.yaml"
    names = {"camera_frame": session.thermal[0].frame_id, "laser_frame": session.scans[0].frame_id}
    save_extrinsics(ext, extrinsics_to_dict(rig.T_camera_laser, **names))
    jsonl = tmp / "fuse.jsonl"
    argv = ["fuse", str(files.bag), "--extrinsics", str(ext), "--camera", str(files.thermal_yaml)]
    assert cli([*argv, "-o", str(jsonl)]) == 0
    return session, files, ext, jsonl.read_text().splitlines()


def _one_rate(
    procs: Processes, env: dict[str, str], tmp: Path, files: Any, ext: Path, expected: list[str],
    point: tuple[float, int], args: argparse.Namespace,
) -> tuple[Any, ...]:  # fmt: skip
    """Start the node (default parameters), a recorder, play the bag at ``point = (rate, run)``; the
    table row."""
    rate, run = point
    argv = ["roslaunch", LAUNCH_PACKAGE, LAUNCH_FILE, f"extrinsics:={ext}", f"camera:={files.thermal_yaml}"]
    node = procs.start("roslaunch", argv, env, tmp / f"node_{rate:g}_{run}.log")
    cfg = tmp / f"rec_{rate:g}_{run}.json"
    rec_cfg = {
        "node": NODE_NAME,
        "expected": len(expected),
        "timeout": 60.0,
        "tf": [],
        "overlay": args.overlay,
    }
    cfg.write_text(json.dumps(rec_cfg))
    rec = subprocess.Popen(
        [sys.executable, str(ROOT / "tests" / "ros" / "test_ros1_node.py"), "--recorder", str(cfg)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    assert rec.stdout is not None and rec.stdout.readline().strip() == "ready"
    t0 = time.monotonic()
    play_argv = ["rosbag", "play", "-q", "--wait-for-subscribers", "--topics", "/scan", "/thermal/image_raw",
                 "-r", f"{rate:g}", "--queue", str(args.play_queue)]  # fmt: skip
    if args.keep_alive:  # the player stays after the bag's end, so what it still queues is sent
        play = subprocess.Popen(
            [*play_argv, "--keep-alive", str(files.bag)],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
        )  # fmt: skip
        play_s = float("nan")
        out, _err = rec.communicate(timeout=180)
        os.killpg(play.pid, 2)
        play.wait(timeout=20)
    else:
        subprocess.run(
            [*play_argv, str(files.bag)], env=env, check=True, capture_output=True, start_new_session=True
        )
        play_s = time.monotonic() - t0
        out, _err = rec.communicate(timeout=180)
    got = json.loads(out.strip().splitlines()[-1])["detections"]
    (tmp / f"node_{rate:g}_{run}.jsonl").write_text("".join(line + "\n" for line in got))
    procs.remember_children(node)
    os.killpg(node.pid, 2)
    node.wait(timeout=20)
    same = sum(line in set(expected) for line in got)
    return (rate, len(expected), len(got), same, got == expected, play_s)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", default="1,5,20", help="rosbag play rates (default 1,5,20)")
    ap.add_argument(
        "--duration", type=float, default=None, help="seconds simulated (default: the scenario's)"
    )
    ap.add_argument("--overlay", action="store_true", help="also watch ~overlay (the node renders it)")
    ap.add_argument("--play-queue", type=int, default=100, help="rosbag play --queue (its default 100)")
    ap.add_argument(
        "--keep-alive",
        action="store_true",
        help="rosbag play --keep-alive: the player stays after the bag's end (stopped when the node is done)",
    )
    ap.add_argument("--repeat", type=int, default=1, help="runs per rate")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="ros_node_load."))
    session, files, ext, expected = _recording(tmp, args.duration)
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if k not in ("ROS_HOSTNAME", "ROS_NAMESPACE", "PYTHONPATH")}
    env.update(ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1", PYTHONUNBUFFERED="1")
    env.update(ROS_HOME=str(tmp / "home"), ROS_LOG_DIR=str(tmp / "log"), ROS_PACKAGE_PATH=str(tmp / "pkgs"))
    make_launch_package(tmp / "pkgs")
    procs = Processes()
    rows = []
    load0 = f"{os.getloadavg()[0]:.1f}"
    try:
        core = procs.start("roscore", ["roscore", "-p", str(port)], env, tmp / "roscore.log")
        _wait_master(env["ROS_MASTER_URI"], core, time.monotonic() + 30)
        procs.remember_children(core)
        for rate in (float(r) for r in args.rates.split(",")):
            for run in range(args.repeat):
                rows.append(_one_rate(procs, env, tmp, files, ext, expected, (rate, run), args))
    finally:
        procs.stop_all()
    print(
        f"files in {tmp}; rosbag play --queue {args.play_queue}{' --keep-alive' if args.keep_alive else ''}; "
        f"overlay watched: {args.overlay}; load average before/after: {load0} / {os.getloadavg()[0]:.1f}"
    )
    print(
        f"bag: {len(session.scans)} scans (3600 beams, 50 Hz), {len(session.thermal)} thermal frames (10 Hz)"
    )
    head = (
        "rate",
        "scans/s",
        "frames/s",
        "fuse lines",
        "node lines",
        "= a fuse line",
        "all, in order",
        "play s",
    )
    print(" ".join(f"{h:>{w}}" for h, w in zip(head, (5, 8, 9, 11, 11, 14, 14, 7), strict=True)))
    for rate, n_exp, n_got, same, in_order, play_s in rows:
        print(
            f"{rate:5g} {50 * rate:8g} {10 * rate:9g} {n_exp:11d} {n_got:11d} {same:14d} "
            f"{'yes' if in_order else 'no':>14} {play_s:7.1f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
