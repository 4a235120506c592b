"""Atomic output: every output is written to a temporary name in its own folder
(``.<name>.lasertherm-<pid>-<random>.tmp``), flushed and fsynced, and renamed over the target only when the
whole run succeeded (:func:`atomic_write`, :class:`OutputSet` for several outputs committed together, rolled
back if a rename fails). A character device or FIFO is written through. Temporary files of a killed run carry
its process id; the next run that writes the same output removes them (:func:`clean_leftovers`).

The checks of what a target may be are in :mod:`.output_targets`; everything is re-exported by
:mod:`lasertherm.io.files`, whose docstring gives the rules.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import re
import secrets
import shutil
import stat
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from lasertherm.errors import InputError
from lasertherm.io.output_targets import (
    OWNED_MARKER,
    _check_folder,
    _reason,
    _resolve_target,
    _Target,
    describe_os_error,
)

_TMP_RE = r"^\.+{name}\.lasertherm-(\d+)-"


def _tmp_name(target: Path) -> Path:
    return target.parent / f".{target.name}.lasertherm-{os.getpid()}-{secrets.token_hex(4)}.tmp"


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_leftovers(target: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files and folders that runs which are no longer alive (killed) left for
    ``target``; returns what was removed (a note is printed on stderr)."""
    t = Path(target)
    removed: list[Path] = []
    pattern = re.compile(_TMP_RE.format(name=re.escape(t.name)))
    try:
        entries = list(os.scandir(t.parent if str(t.parent) else "."))
    except OSError:
        return removed
    for entry in entries:
        m = pattern.match(entry.name)
        if m is None or _alive(int(m.group(1))):
            continue
        p = Path(entry.path)
        with contextlib.suppress(OSError):
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(p)
            else:
                p.unlink()
            removed.append(p)
    if removed:
        print(
            f"note: removed {len(removed)} leftover(s) of an interrupted earlier run: "
            + ", ".join(p.name for p in removed),
            file=sys.stderr,
        )
    return removed


def _mkparent(target: Path) -> None:
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(
            f"cannot write {str(target)!r} ({_reason(err)}); check that its folder can be created and written"
        ) from err
    if not target.parent.is_dir():
        raise InputError(f"cannot write {str(target)!r}: {str(target.parent)!r} is not a folder")


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _apply_mode(fd: int, old: os.stat_result | None) -> None:
    if old is None:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp-like files are owner-only; give what open() would
        return
    os.fchmod(fd, stat.S_IMODE(old.st_mode))
    if os.geteuid() == 0 or old.st_uid == os.geteuid():
        with contextlib.suppress(OSError):
            os.fchown(fd, old.st_uid, old.st_gid)


class _NamedFileIO(io.FileIO):
    """A FileIO whose write errors (a full disk: ENOSPC has no file name) name the output."""

    target = ""

    def write(self, b: Any) -> int:
        try:
            return super().write(b)
        except OSError as err:
            if err.filename is None:
                err.filename = self.target
            raise


def _fdopen(fd: int, mode: str, target: str | os.PathLike[str]) -> IO[Any]:
    """A buffered writer on ``fd`` (UTF-8 for text modes) whose errors name ``target``."""
    raw = _NamedFileIO(fd, "w", closefd=True)
    raw.target = str(target)
    buffered = io.BufferedWriter(raw)
    if "b" in mode:
        return buffered
    return io.TextIOWrapper(buffered, encoding="utf-8", write_through=False)


def _open_stream(target: Path, given: Path, mode: str) -> IO[Any]:
    """Open a character device or FIFO for writing through (a FIFO without a reader is refused)."""
    flags = os.O_WRONLY | getattr(os, "O_CLOEXEC", 0)
    is_fifo = stat.S_ISFIFO(os.stat(target).st_mode)
    try:
        fd = os.open(target, flags | (os.O_NONBLOCK if is_fifo else 0))
    except OSError as err:
        if err.errno == errno.ENXIO:
            raise InputError(
                f"cannot write {str(given)!r}: it is a FIFO and no program is reading it; start the reader "
                "first or give a file name"
            ) from err
        raise InputError(describe_os_error(err, "cannot write")) from err
    if is_fifo:
        os.set_blocking(fd, True)
    return _fdopen(fd, mode, given)


#: errno values of a write that failed for lack of room or a failing device (no file name attached).
_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO}


def _flush_or_explain(fh: IO[Any], target: Path, sync: bool) -> None:
    """Flush (and fsync) and close ``fh``; an OSError without a file name gets ``target``."""
    try:
        fh.flush()
        if sync:
            os.fsync(fh.fileno())
        fh.close()
    except OSError as err:
        if err.filename is None:
            err.filename = str(target)
        raise


def _backup(target: Path, kind: str) -> Path | None:
    """Keep the old ``target`` aside before it is replaced (a folder renamed, a file hard-linked)."""
    if not os.path.lexists(target):
        return None
    backup = _tmp_name(target).with_suffix(".old")
    if kind == "folder":
        os.rename(target, backup)
        return backup
    try:
        os.link(target, backup)
    except OSError:
        return None  # no hard links here: the file is replaced without a backup
    return backup


def _roll_back(done: list[tuple[Path, Path | None]]) -> None:
    """Put back the old outputs of the renames that were done."""
    for target, backup in reversed(done):
        with contextlib.suppress(OSError):
            if backup is not None:
                if backup.is_dir():
                    shutil.rmtree(target, ignore_errors=True)
                os.replace(backup, target)


class OutputSet:
    """Outputs of one run, committed together (context manager: commit on success, discard on error).

    ``file(path)`` opens a staged file; ``path(path)`` gives a staged name for a writer that creates the file
    itself; ``folder(path)`` gives a staged folder (with :data:`OWNED_MARKER`) that replaces ``path``
    whole. Nothing appears under the final names before :meth:`commit`, which renames every staged output
    (files first-to-last, after all were closed); if a rename fails, the ones already done are rolled back.
    """

    def __init__(self) -> None:
        self._staged: list[tuple[Path, Path, str, os.stat_result | None]] = []  # tmp, target, kind, old
        self._open: list[tuple[IO[Any], Path]] = []
        self._streams: list[tuple[IO[Any], Path]] = []
        self._done = False

    def _stage(self, path: str | os.PathLike[str], kind: str) -> tuple[Path, _Target]:
        given = Path(path)
        if kind == "folder":
            target = _check_folder(given)
            tgt = _Target(target, "folder", None)
        else:
            tgt = _resolve_target(given)
        if tgt.kind == "stream":
            return tgt.path, tgt
        real = os.path.realpath(tgt.path)
        if any(os.path.realpath(t) == real for _tmp, t, _k, _o in self._staged):
            raise InputError(
                f"{str(given)!r} is given as two outputs of one run; give each output its own name"
            )
        _mkparent(tgt.path)
        clean_leftovers(tgt.path)
        tmp = _tmp_name(tgt.path)
        return tmp, tgt

    def file(self, path: str | os.PathLike[str], mode: str = "w") -> IO[Any]:
        tmp, tgt = self._stage(path, "file")
        if tgt.kind == "stream":
            fh = _open_stream(tgt.path, Path(path), mode)
            self._streams.append((fh, Path(path)))
            return fh
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o600)
        except OSError as err:
            err.filename = str(path)  # the name the user gave, not the staged one
            raise InputError(describe_os_error(err, "cannot write")) from err
        fh = _fdopen(fd, mode, tgt.path)
        self._open.append((fh, tgt.path))
        self._staged.append((tmp, tgt.path, "file", tgt.old))
        _apply_mode(fd, tgt.old)
        return fh

    def path(self, path: str | os.PathLike[str]) -> Path:
        """A staged name for ``path`` for a writer that creates the file itself (it must not exist yet)."""
        tmp, tgt = self._stage(path, "file")
        if tgt.kind == "stream":
            raise InputError(f"cannot write {str(path)!r}: it is a device or FIFO; give a file name")
        self._staged.append((tmp, tgt.path, "path", tgt.old))
        return tmp

    def folder(self, path: str | os.PathLike[str]) -> Path:
        """A staged, empty folder (with the ownership marker) that replaces ``path`` whole at commit."""
        tmp, tgt = self._stage(path, "folder")
        try:
            tmp.mkdir()
            (tmp / OWNED_MARKER).write_text(
                "made by lasertherm; a new run replaces this folder and everything in it\n"
            )
        except OSError as err:
            err.filename = str(path)
            raise InputError(describe_os_error(err, "cannot write")) from err
        self._staged.append((tmp, tgt.path, "folder", None))
        return tmp

    def commit(self) -> None:
        if self._done:
            return
        self._done = True
        try:
            for fh, target in self._open:
                _flush_or_explain(fh, target, sync=True)
            for fh, target in self._streams:
                _flush_or_explain(fh, target, sync=False)
            for tmp, _target, kind, old in self._staged:
                if kind == "path" and not tmp.exists():
                    raise InputError(f"the writer of {str(_target)!r} produced no file")
                if kind == "path":
                    with contextlib.suppress(OSError):
                        os.chmod(tmp, stat.S_IMODE(old.st_mode) if old else 0o666 & ~_umask())
        except OSError as err:
            self._discard()
            raise InputError(describe_os_error(err, "cannot write")) from err
        except BaseException:
            self._discard()
            raise
        self._rename_all()

    def _rename_all(self) -> None:
        done: list[tuple[Path, Path | None]] = []  # (target, backup of the old one or None)
        try:
            for tmp, target, kind, _old in self._staged:
                backup = _backup(target, kind)
                os.replace(tmp, target)
                done.append((target, backup))
        except BaseException as err:
            _roll_back(done)
            self._discard()
            if isinstance(err, OSError):
                raise InputError(describe_os_error(err, "cannot write")) from err
            raise
        for _target, backup in done:
            if backup is not None:
                with contextlib.suppress(OSError):
                    shutil.rmtree(backup) if backup.is_dir() else backup.unlink()

    def _discard(self) -> None:
        for fh, _target in self._open + self._streams:
            with contextlib.suppress(Exception):
                fh.close()
        for tmp, _target, _kind, _old in self._staged:
            with contextlib.suppress(OSError):
                if tmp.is_dir() and not tmp.is_symlink():
                    shutil.rmtree(tmp)
                elif os.path.lexists(tmp):
                    tmp.unlink()

    def abort(self) -> None:
        if self._done:
            return
        self._done = True
        self._discard()

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO[Any]]:
    """Open a staged file for ``path``; on success rename it to ``path``, on error delete it (see the module
    docstring for what ``path`` may be)."""
    outputs = OutputSet()
    try:
        fh = outputs.file(path, mode)
        try:
            yield fh
        except OSError as err:
            if err.errno in _WRITE_ERRNOS:
                if err.filename is None:
                    err.filename = str(path)
                raise InputError(describe_os_error(err, "cannot write")) from err
            raise
        outputs.commit()
    except BaseException:
        outputs.abort()
        raise


def write_staged(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to a new file inside a staged folder (:meth:`OutputSet.folder`); errors name it."""
    try:
        with open(path, "xb") as fh:
            fh.write(data)
    except OSError as err:
        if err.filename is None:
            err.filename = str(path)
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    with atomic_write(path, "w") as fh:
        fh.write(text)


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    with atomic_write(path, "wb") as fh:
        fh.write(data)
