"""Safe file output and YAML input.

Every output file is written atomically: to a temporary file in the same directory, flushed, then renamed
over the target. A command that fails leaves either the old file or nothing, never half a file.
YAML is always safe-loaded (no object construction, nothing evaluated).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import yaml

from lasertherm.errors import InputError


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path``; on success rename it to ``path``, on error delete it."""
    target = Path(path)
    if target.is_dir():
        raise InputError(f"cannot write {str(target)!r}: it is a folder; give a file name")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as err:
        raise InputError(
            f"cannot write {str(target)!r} ({err.strerror or type(err).__name__}); "
            "check that its folder can be created and written"
        ) from err
    try:
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
            # mkstemp creates the file owner-only (0600); give it the mode a plain open() would
            os.fchmod(fh.fileno(), 0o666 & ~_umask())
            os.fsync(fh.fileno())
        try:
            os.replace(tmp, target)
        except OSError as err:
            raise InputError(f"cannot write {str(target)!r} ({err.strerror or type(err).__name__})") from err
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    with atomic_write(path, "w") as fh:
        fh.write(text)


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    with atomic_write(path, "wb") as fh:
        fh.write(data)


def load_yaml(path: str | os.PathLike[str], what: str = "YAML file") -> dict[str, Any]:
    """Safe-load a YAML mapping; raise :class:`InputError` with a one-line reason on any problem."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{what} {str(p)!r} does not exist; check the path")
    try:
        with p.open("r", encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise InputError(f"{what} {str(p)!r} is not valid YAML: {str(err).splitlines()[0]}") from err
    if not isinstance(data, dict):
        raise InputError(f"{what} {str(p)!r} must contain a YAML mapping at the top level")
    return data


def dump_yaml(data: Any) -> str:
    """YAML text with keys in insertion order and flow-style short lists."""
    return str(yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120))
