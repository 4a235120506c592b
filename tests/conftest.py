"""Shared test fixtures. Real data is found by :func:`realdata.real_data` (tests/data, else ../shared/data;
see tests/data/README.md); ``shared_dir`` is the shared folder itself, for tests that need it whole.

Parallel runs (pytest-xdist, ``scripts/test``; docs/development.md): each worker process builds its own
module- and session-scoped fixtures and process-wide caches. Tests that would share one are sent to one
worker (``--dist loadgroup``), so that none is built twice: :func:`pytest_collection_modifyitems` gives
every test one ``xdist_group`` — the tests that use a module-scoped fixture of their module, the tests that
use an expensive session-scoped fixture (:data:`SHARED_SESSION_FIXTURES`), and the tests marked
``shares("NAME")`` with the same NAME (a cache such as ``functools.cache`` in a helper module), joined
where they overlap. Everything else is spread test by test. Test modules use ``shares``, never
``xdist_group`` itself (two group marks on one test would make a third group).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from realdata import shared_dir as _shared_dir

#: Session-scoped fixtures worth building once per run, not once per worker (seconds of simulation each).
#: The cheap ones (``camera``, ``T_camera_laser``, ``shared_dir``) are built by every worker that needs them.
SHARED_SESSION_FIXTURES = frozenset({"sim"})


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The shared folder (../shared beside the project root, or $LASERTHERM_SHARED); skips when absent."""
    path = _shared_dir()
    if not path.is_dir():
        pytest.skip(f"needs the shared data folder {path} (not in a fresh clone; set $LASERTHERM_SHARED)")
    return path


def _shared_keys(item: pytest.Item) -> list[str]:
    """What ``item`` shares with other tests of a run: its module's module-scoped fixtures, the expensive
    session fixtures and its ``shares`` marks."""
    keys = [f"shares:{mark.args[0]}" for mark in item.iter_markers("shares")]
    info = getattr(item, "_fixtureinfo", None)  # pytest's FuncFixtureInfo (every Function has one)
    if info is None:
        return keys
    for name in info.names_closure:
        defs = info.name2fixturedefs.get(name)
        if not defs:
            continue  # a direct parametrisation or a pseudo-fixture (request)
        scope = defs[-1].scope  # the definition in effect for this test
        if scope == "module":
            keys.append(f"module:{item.nodeid.split('::', 1)[0]}:{name}")
        elif scope == "class":
            keys.append(f"class:{item.nodeid.rsplit('::', 1)[0]}:{name}")
        elif scope == "package":
            keys.append(f"package:{defs[-1].baseid}:{name}")
        elif scope == "session" and name in SHARED_SESSION_FIXTURES:
            keys.append(f"session:{name}")
    return keys


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist (in each worker, which collects the tests), one ``xdist_group`` per set of tests
    that share a fixture or cache (module docstring); nothing in a plain run."""
    if not hasattr(config, "workerinput"):
        return
    parent: dict[str, str] = {}

    def find(key: str) -> str:
        while parent.setdefault(key, key) != key:
            parent[key] = parent[parent[key]]
            key = parent[key]
        return key

    item_keys = []
    for item in items:
        if item.get_closest_marker("xdist_group") is not None:
            raise pytest.UsageError(f"{item.nodeid}: mark it shares(NAME), not xdist_group (conftest.py)")
        keys = _shared_keys(item)
        item_keys.append(keys)
        for key in keys[1:]:
            a, b = find(keys[0]), find(key)
            if a != b:
                parent[max(a, b)] = min(a, b)  # the smallest key names the group: the same in every worker
    for item, keys in zip(items, item_keys, strict=True):
        if keys:
            item.add_marker(pytest.mark.xdist_group(find(keys[0])))
