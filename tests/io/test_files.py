"""Atomic writes: complete file or none, ordinary permissions (no data)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from lasertherm.errors import InputError
from lasertherm.io.files import atomic_write, write_text_atomic


def test_file_gets_the_mode_open_would_give(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "a.yaml", "x: 1\n")
    finally:
        os.umask(old)
    assert (tmp_path / "a.yaml").stat().st_mode & 0o777 == 0o644


def test_failed_write_leaves_nothing_and_keeps_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_write(target) as fh:  # noqa: PT012
        fh.write("half")
        raise RuntimeError("boom")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_folder_as_target_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="folder"):
        write_text_atomic(tmp_path, "x")
