"""Peak memory and time of the command line on tiny hostile inputs (docs/bad-input.md, "Bounded memory").

Each case runs ``lasertherm`` in a fresh process under GNU ``/usr/bin/time`` (peak resident memory, ``%M``);
its time is the wall clock. A baseline (``info`` on a small bag, ``fuse`` on it) shows what
the imports alone cost. Cases: YAML alias bombs as camera file, target file and a ROS 2 bag's
metadata.yaml; 100 000 nested brackets; a bag with a real 10000x10000 mono16 frame (200 MB of pixels);
``simulate --thermal-rate 1e5`` and the largest allowed rate; a FIFO named x.bag; /dev/zero as a bag.

    .venv/bin/python benchmarks/bad_input_memory.py [--keep DIR]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

EXE = [sys.executable, "-m", "lasertherm.cli.main"]
QUIET_PERSONS = ["--scenario", "persons", "--no-noir", "--quiet"]


def alias_bomb(key: str, levels: int = 9, width: int = 9) -> str:
    lines = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels):
        lines.append(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]")
    lines.append(f"{key}: *l{levels - 1}")
    return "\n".join(lines) + "\n"


def run(argv: list[str], timeout: float = 120.0) -> tuple[float, float, int, str]:
    """(peak RSS MB, seconds, exit status, last stderr line) of one command in a fresh process, measured by
    GNU time (``%M``): its child is forked from a small process, so the peak is the command's own (a child
    forked from this script would count this script's memory)."""
    with tempfile.NamedTemporaryFile("r", suffix=".time") as tf, tempfile.TemporaryFile() as err:
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(
                ["/usr/bin/time", "-f", "%M", "-o", tf.name, *EXE, *argv],
                stdout=subprocess.DEVNULL,
                stderr=err,
                timeout=timeout,
                check=False,
            )
            rc = proc.returncode
        except subprocess.TimeoutExpired:
            rc = -9
        seconds = time.perf_counter() - t0
        tf.seek(0)
        fields = tf.read().split()
        kb = float(fields[-1]) if fields and fields[-1].isdigit() else float("nan")
        err.seek(0)
        lines = [ln for ln in err.read().decode(errors="replace").splitlines() if ln.strip()]
    return kb / 1024.0, seconds, rc, (lines[-1] if lines else "")


def huge_frame_bag(src: Path, dst: Path) -> Path:
    """The small fusion bag with its 3rd thermal frame replaced by a real 10000x10000 mono16 frame."""
    from lasertherm.io.bags import BagWriter, open_bag

    with open_bag(src) as r, BagWriter(dst) as w:
        for scan in r.scans("/scan"):
            w.write_scan("/scan", scan)
        for k, frame in enumerate(r.thermal("/thermal/image_raw")):
            if k != 2:
                w.write_thermal("/thermal/image_raw", frame)
                continue
            pixels = np.full((10000, 10000), 3000, dtype=np.uint16)
            w._write_pixels("/thermal/image_raw", frame.stamp_ns, frame.frame_id, pixels, "mono16")
    return dst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", help="build the inputs in this folder and keep them")
    a = ap.parse_args()
    root = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="lasertherm-bombs-"))
    root.mkdir(parents=True, exist_ok=True)
    try:
        sim = root / "sim"
        if not (sim / "fusion_persons.bag").exists():
            subprocess.run(
                [*EXE, "simulate", "fusion", str(sim), "--scenario", "persons", "--no-noir", "--quiet"],
                check=True,
                stdout=subprocess.DEVNULL,
            )
        ext = root / "ext.yaml"
        truth = yaml.safe_load((sim / "truth.yaml").read_text())
        ext.write_text(yaml.safe_dump({"T_camera_laser": truth["T_camera_laser"]}))
        sim_ext = root / "sim_ext"
        if not (sim_ext / "extrinsics.bag").exists():
            subprocess.run(
                [*EXE, "simulate", "extrinsics", str(sim_ext), "--poses", "4", "--no-noir", "--quiet"],
                check=True,
                stdout=subprocess.DEVNULL,
            )
        bag, cam = sim / "fusion_persons.bag", sim / "thermal.yaml"
        (root / "cam_bomb.yaml").write_text(alias_bomb("camera_matrix"))
        (root / "target_bomb.yaml").write_text(alias_bomb("triangles", levels=8))
        (root / "deep.yaml").write_text("camera_matrix: " + "[" * 100_000 + "]" * 100_000 + "\n")
        r2 = root / "r2"
        if not r2.exists():
            subprocess.run(
                [*EXE, "simulate", "fusion", str(root / "r2sim"), "--format", "db3", *QUIET_PERSONS],
                check=True,
                stdout=subprocess.DEVNULL,
            )
            shutil.copytree(root / "r2sim" / "fusion_persons", r2)
        (r2 / "metadata.yaml").write_text(alias_bomb("rosbag2_bagfile_information"))
        huge = root / "huge.bag"
        if not huge.exists():
            code = "import sys; sys.path.insert(0, sys.argv[3]); import bad_input_memory as b; "
            code += "from pathlib import Path; b.huge_frame_bag(Path(sys.argv[1]), Path(sys.argv[2]))"
            subprocess.run(
                [sys.executable, "-c", code, str(bag), str(huge), str(Path(__file__).parent)], check=True
            )
        fifo = root / "x.bag"
        if not fifo.exists():
            os.mkfifo(fifo)
        out = root / "out"
        out.mkdir(exist_ok=True)
        fuse = ["fuse", str(bag), "--extrinsics", str(ext), "-o", str(out / "d.jsonl")]
        cases = [
            ("baseline: info on a 50 MB bag", ["info", str(bag)]),
            ("baseline: fuse a 14 s recording", [*fuse, "--camera", str(cam)]),
            (
                f"camera file alias bomb ({(root / 'cam_bomb.yaml').stat().st_size} B)",
                [*fuse, "--camera", str(root / "cam_bomb.yaml")],
            ),
            (
                f"target file alias bomb ({(root / 'target_bomb.yaml').stat().st_size} B)",
                [
                    *("calibrate-extrinsics", str(sim_ext / "extrinsics.bag"), "--camera", str(cam)),
                    *("--target", str(root / "target_bomb.yaml"), "-o", str(out / "e.yaml")),
                ],
            ),
            ("metadata.yaml alias bomb", ["info", str(r2)]),
            ("100 000 nested brackets (camera file)", [*fuse, "--camera", str(root / "deep.yaml")]),
            (
                f"bag frame 10000x10000 mono16 ({huge.stat().st_size / 1e6:.0f} MB bag)",
                [*fuse[:1], str(huge), *fuse[2:], "--camera", str(cam)],
            ),
            (
                "simulate --thermal-rate 1e5",
                ["simulate", "extrinsics", str(out / "s1"), "--thermal-rate", "1e5", "--quiet"],
            ),
            (
                "simulate extrinsics --thermal-rate 60 (the cap)",
                ["simulate", "extrinsics", str(out / "s2"), "--thermal-rate", "60", "--no-noir", "--quiet"],
            ),
            ("FIFO named x.bag", ["info", str(fifo)]),
            ("/dev/zero as a bag", ["info", "/dev/zero"]),
        ]
        print("| case | peak RSS MB | s | exit | last stderr line |")
        print("|---|---:|---:|---:|---|")
        for name, argv in cases:
            mb, s, rc, line = run(argv)
            short = line.replace(str(root) + "/", "").replace("|", "\\|")
            if len(short) > 150:
                short = short[:147] + "..."
            print(f"| {name} | {mb:.0f} | {s:.2f} | {rc} | `{short}` |", flush=True)
    finally:
        if not a.keep:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
