"""Property tests: bags of the three kinds with bytes overwritten anywhere (not only cut off). Opening and
streaming either works or raises BagError/LaserthermError — never another exception — and whatever is
returned passes the sensor types' validation. Synthetic bags written with BagWriter."""

from __future__ import annotations

import contextlib
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from robust_sessions import storage_file

from lasertherm.errors import LaserthermError
from lasertherm.geometry.camera import CameraModel
from lasertherm.io.bags import BagWriter, open_bag
from lasertherm.sensors import LaserScan, ThermalFrame

T0 = 1_700_000_000_000_000_000


@pytest.fixture(scope="module")
def small_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("small")
    cam = CameraModel(32, 24, np.array([[30.0, 0, 16], [0, 30.0, 12], [0, 0, 1]]))
    out = {}
    for fmt in ("bag", "db3", "mcap"):
        path = root / ("rec.bag" if fmt == "bag" else f"rec_{fmt}")
        with BagWriter(path, fmt) as w:
            w.write_camera_info("/thermal/camera_info", cam, T0, "thermal")
            for i in range(12):
                r = np.random.default_rng(i).uniform(0.5, 8.0, 720)
                w.write_scan("/scan", LaserScan(T0 + i * 20_000_000, -np.pi, np.pi / 360, r, range_max=30.0))
                if i % 3 == 0:
                    w.write_thermal(
                        "/thermal/image_raw", ThermalFrame(T0 + i * 20_000_000, np.full((24, 32), 30.0))
                    )
        out[fmt] = path
    return out


def _read_all(path: Path) -> None:
    with open_bag(path) as bag:
        topics = bag.topics()
        for s in bag.scans("/scan") if "/scan" in topics else []:
            assert isinstance(s, LaserScan)
        if "/thermal/image_raw" in topics:
            for f in bag.thermal("/thermal/image_raw"):
                assert f.temperature_c.dtype == np.float32
        if "/thermal/camera_info" in topics:
            cam = bag.camera_info("/thermal/camera_info")
            assert cam is None or cam.width > 0
        assert all(isinstance(r, str) and "\n" not in r for r in bag.skipped)


@settings(
    max_examples=30,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    fmt=st.sampled_from(["bag", "db3", "mcap"]),
    where=st.floats(0.0, 1.0),
    length=st.sampled_from([1, 4, 16, 300, 5000]),
    fill=st.sampled_from(["zeros", "ones", "pattern"]),
    metadata=st.booleans(),
)
def test_overwritten_bytes_never_escape_as_other_exceptions(
    small_bags: dict[str, Path],
    tmp_path_factory: pytest.TempPathFactory,
    fmt: str,
    where: float,
    length: int,
    fill: str,
    metadata: bool,
) -> None:
    src = small_bags[fmt]
    dst = tmp_path_factory.mktemp("dmg") / src.name
    if src.is_dir():
        shutil.copytree(src, dst)
        if not metadata:
            (dst / "metadata.yaml").unlink()
    else:
        shutil.copy(src, dst)
    f = storage_file(dst)
    data = bytearray(f.read_bytes())
    start = int(where * max(len(data) - 1, 0))
    n = min(length, len(data) - start)
    data[start : start + n] = {
        "zeros": bytes(n),
        "ones": b"\xff" * n,
        "pattern": bytes((i * 37 + 11) % 256 for i in range(n)),
    }[fill]
    f.write_bytes(bytes(data))
    with contextlib.suppress(LaserthermError):
        _read_all(dst)
