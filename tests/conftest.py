"""Shared test fixtures. `shared_dir` is ../shared from the project root (real data, see its README)."""

from __future__ import annotations

from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[1]
SHARED_DIR = PROJECT_ROOT.parent / "shared"


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if not SHARED_DIR.is_dir():
        pytest.fail(f"shared data folder {SHARED_DIR} is missing; it must sit next to the project root")
    return SHARED_DIR
