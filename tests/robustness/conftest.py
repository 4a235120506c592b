"""Fixtures of the robustness tests (helpers live in robust_common.py and robust_sessions.py)."""

from __future__ import annotations

from typing import Any

import pytest


@pytest.fixture(scope="session")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """The small simulated sessions of :mod:`robust_sessions` (built once per test run)."""
    from robust_sessions import build

    return build(tmp_path_factory.mktemp("sim"))
