"""Shared test fixtures. Real data is found by :func:`realdata.real_data` (tests/data, else ../shared/data;
see tests/data/README.md); ``shared_dir`` is the shared folder itself, for tests that need it whole."""

from __future__ import annotations

from pathlib import Path

import pytest

from realdata import shared_dir as _shared_dir


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The shared folder (../shared beside the project root, or $LASERTHERM_SHARED); skips when absent."""
    path = _shared_dir()
    if not path.is_dir():
        pytest.skip(f"needs the shared data folder {path} (not in a fresh clone; set $LASERTHERM_SHARED)")
    return path
