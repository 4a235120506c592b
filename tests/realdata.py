"""Where the tests find real data (one place for every test module).

Real data lives in two places:

- ``tests/data/`` — what the project may redistribute, vendored with its licence and provenance
  (``tests/data/README.md``): OpenCV's chessboard sample ``opencv-chessboard-left/``.
- ``../shared/data/`` beside the project root (or the folder named by ``$LASERTHERM_SHARED``) — everything,
  including data whose licence does not let us redistribute it (the CARMEN laser logs). CI and the
  developers have it; a fresh clone does not.

:func:`real_data` looks in ``tests/data`` first, then in the shared folder. When the data is in neither, the
test is skipped with a one-line reason naming what is missing — unless the shared folder exists (as in CI):
then the data must be there, and its absence fails the test instead of silently skipping it.

A module of its own name, not conftest.py, so that ``from realdata import real_data`` cannot pick another
folder's conftest.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[1]
VENDORED_DIR = PROJECT_ROOT / "tests" / "data"


def shared_dir() -> Path:
    """The shared folder: ``$LASERTHERM_SHARED`` if set, else ``../shared`` beside the project root."""
    env = os.environ.get("LASERTHERM_SHARED")
    return Path(env) if env else PROJECT_ROOT.parent / "shared"


def real_data(name: str) -> Path:
    """Path of the real data set or file ``name`` (relative to ``data/``, e.g.
    ``"carmen/aces-corrected.log.gz"`` or ``"opencv-chessboard-left"``): ``tests/data/<name>`` if vendored,
    else ``<shared>/data/<name>``.

    Skips the calling test (one-line reason) when neither exists and there is no shared folder; fails it when
    the shared folder exists but lacks ``name``.
    """
    vendored = VENDORED_DIR / name
    if vendored.exists():
        return vendored
    shared = shared_dir()
    candidate = shared / "data" / name
    if candidate.exists():
        return candidate
    if shared.is_dir():
        pytest.fail(f"real data {name!r} is missing from {shared / 'data'} (and not vendored in tests/data)")
    pytest.skip(
        f"real data {name!r} not redistributed with the project: needs {shared}/data/{name} "
        "(set $LASERTHERM_SHARED to its folder)"
    )
