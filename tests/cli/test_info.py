"""`lasertherm info` on a small written bag (synthetic data)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lasertherm.cli.main import main
from lasertherm.io.bags import BagWriter
from lasertherm.sensors import LaserScan


def test_info_lists_topics(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "r.bag"
    with BagWriter(path, "bag") as w:
        for i in range(4):
            w.write_scan("/scan", LaserScan(10**18 + i * 10**8, 0.0, 0.01, np.ones(100)))
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "ROS 1 bag, 1 topics, 0.30 s" in out
    assert "/scan" in out
    assert "sensor_msgs/msg/LaserScan" in out


def test_info_missing_bag_is_one_line_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", str(tmp_path / "missing.bag")]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err
    assert len(err.strip().splitlines()) == 1
