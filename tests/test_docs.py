"""The code in docs/api.md and README.md runs as written (simulated data: the snippets simulate their own
recordings with lasertherm.sim).

Every ```python block of a page runs, in order, in one namespace (the page is one script); every line of a
```sh block that starts with ``python -c`` runs with this interpreter and must exit 0.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lasertherm.sensors import ThermalFrame

ROOT = Path(__file__).resolve().parents[1]
PAGES = ["docs/api.md", "README.md"]


def blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", text, re.S | re.M)


def python_c_lines(text: str) -> list[str]:
    return [
        ln.strip() for b in blocks(text, "sh") for ln in b.splitlines() if ln.strip().startswith("python -c")
    ]


def _readme_files(folder: Path) -> None:
    """The files README's example opens: a small synthetic recording (tests/fusion/fusion_scenes.py: a person
    at 2.5 m), its camera YAML and extrinsics YAML."""
    sys.path.insert(0, str(ROOT / "tests" / "fusion"))
    from fusion_scenes import Scene, make_scan, make_thermal, rig_camera, rig_extrinsics

    from lasertherm.io.bags import BagWriter
    from lasertherm.io.camera_yaml import save_camera_yaml
    from lasertherm.io.files import dump_yaml, write_text_atomic

    cam, T, rng = rig_camera(), rig_extrinsics(), np.random.default_rng(3)
    scene = Scene(wall_x=5.0, persons=[(2.5, 0.3, 0.2)], radiator=(-1.3, -0.7, 0.1))
    base = make_thermal(scene, cam, T, rng).temperature_c
    t0 = 1_700_000_000_000_000_000
    with BagWriter(folder / "rescue_run.bag", "bag") as w:
        for k in range(8):
            w.write_scan("/scan", make_scan(scene, rng, stamp_ns=t0 + k * 20_000_000))
        for k in range(3):
            w.write_thermal("/thermal/image_raw", ThermalFrame(t0 + k * 40_000_000 + 2_000_000, base))
    save_camera_yaml(cam, folder / "thermal.yaml")
    write_text_atomic(folder / "extrinsics.yaml", dump_yaml({"T_camera_laser": T.matrix.tolist()}))


@pytest.mark.parametrize("page", PAGES)
def test_python_blocks_run(page: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    code = blocks((ROOT / page).read_text(encoding="utf-8"), "python")
    assert code, f"{page} has no python block"
    if page == "README.md":
        _readme_files(tmp_path)
        monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "__docs__"}
    for k, block in enumerate(code, start=1):
        exec(compile(block, f"{page} python block {k}", "exec"), namespace)


@pytest.mark.parametrize("page", PAGES)
def test_python_c_lines_run(page: str) -> None:
    lines = python_c_lines((ROOT / page).read_text(encoding="utf-8"))
    if page == "docs/api.md":
        assert lines, "docs/api.md shows no python -c line"
    for line in lines:
        argv = shlex.split(line)
        proc = subprocess.run(
            [sys.executable, *argv[1:]], capture_output=True, text=True, cwd=ROOT, check=False
        )
        assert proc.returncode == 0, f"{line}\n{proc.stderr}"


def test_the_block_finder_sees_blocks() -> None:
    text = "a\n```python\nx = 1\n```\n```sh\npython -c 'print(1)'\nls\n```\n"
    assert blocks(text, "python") == ["x = 1\n"]
    assert python_c_lines(text) == ["python -c 'print(1)'"]
