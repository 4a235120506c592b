"""Safe file output and YAML input.

Output (:func:`atomic_write`, :class:`OutputSet`): every output is written to a temporary name in its own
folder (``.<name>.lasertherm-<pid>-<random>.tmp``), flushed, and renamed over the target only when the
whole run succeeded; a command that fails leaves the old file or nothing, never half a file. The rules for
the target (docs/bad-input.md, "Files"):

- an output that is one of the run's inputs (same inode; :func:`register_inputs`) is refused;
- a symbolic link is followed explicitly: the file it points to is replaced and the link stays (a dangling
  link is refused);
- a character device or FIFO (``/dev/null``, ``/dev/stdout``, a pipe) is written through, not replaced;
  a FIFO without a reader is refused instead of blocking; block devices and sockets are refused;
- an existing file keeps its mode (and owner, when we may set it); a read-only file or one with several
  hard links (which a rename would split) is refused unless the policy says ``force``;
- several outputs of one run (:class:`OutputSet`) are committed together, after all of them were written;
  a folder output carries a marker (:data:`OWNED_MARKER`) and is replaced whole; a non-empty folder without
  the marker is not ours and is refused;
- temporary files of a run that was killed (SIGKILL, power loss) carry its process id; the next run that
  writes the same output removes them.

YAML input (:func:`load_yaml`, :func:`safe_load_limited`): always safe-loaded (no object construction), with
limits on file size, nesting depth and the size of the document after alias expansion, so that a 1 KB alias
bomb or 100 000 nested brackets are refused in milliseconds instead of eating the machine.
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
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import yaml

from lasertherm.errors import InputError

#: Marker file in a folder that a lasertherm run owns (overlays, reports): a later run may replace it whole.
OWNED_MARKER = ".lasertherm-output"

#: Limits of :func:`safe_load_limited` (a camera, target or metadata.yaml file is a few kB, < 100 nodes deep).
YAML_MAX_BYTES = 16 * 1024 * 1024
YAML_MAX_DEPTH = 64
YAML_MAX_NODES = 1_000_000


@dataclass
class OutputPolicy:
    """What :func:`atomic_write` may replace. ``force``: read-only outputs and outputs with several hard
    links may be replaced. ``inputs``: (device, inode) of the run's input files, which are never replaced."""

    force: bool = False
    inputs: dict[tuple[int, int], str] = field(default_factory=dict)


POLICY = OutputPolicy()


def set_force(force: bool) -> None:
    """Allow (or forbid) replacing read-only outputs and outputs with several hard links."""
    POLICY.force = bool(force)


#: In an input folder (a ROS 2 bag, an image folder) these files are inputs too.
FOLDER_INPUT_SUFFIXES = frozenset(
    (".db3", ".mcap", ".bag", ".bmp", ".jpeg", ".jpg", ".pgm", ".png", ".pnm", ".ppm", ".tif", ".tiff")
)


def register_inputs(paths: Iterable[str | os.PathLike[str]]) -> None:
    """Remember the files of ``paths`` as inputs of this run: no output may replace them. For a folder: its
    ``metadata.yaml`` and the bag storage and image files directly inside (a ROS 2 bag, an image folder;
    other files there, e.g. an earlier run's camera YAML, may be outputs)."""
    for p in paths:
        try:
            st = os.stat(p)
        except (OSError, ValueError):
            continue
        if stat.S_ISDIR(st.st_mode):
            POLICY.inputs[(st.st_dev, st.st_ino)] = str(p)
            with contextlib.suppress(OSError), os.scandir(p) as it:
                for entry in it:
                    wanted = (
                        entry.name == "metadata.yaml"
                        or Path(entry.name).suffix.lower() in FOLDER_INPUT_SUFFIXES
                    )
                    with contextlib.suppress(OSError):
                        if wanted and entry.is_file():
                            est = entry.stat()
                            POLICY.inputs[(est.st_dev, est.st_ino)] = str(Path(p) / entry.name)
        elif stat.S_ISREG(st.st_mode):
            POLICY.inputs[(st.st_dev, st.st_ino)] = str(p)


def clear_inputs() -> None:
    POLICY.inputs.clear()


def _reason(err: OSError) -> str:
    return err.strerror or type(err).__name__


def describe_os_error(err: OSError, action: str = "") -> str:
    """One line for an :class:`OSError`: the path, the reason and what to do. ``action`` (default: "cannot
    write" for a full disk or read-only file system, else "cannot access") starts the line."""
    if not action:
        write = err.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS)
        action = "cannot write" if write else "cannot access"
    name = err.filename if err.filename is not None else None
    where = f" {str(name)!r}" if name is not None else ""
    if err.filename2 is not None:
        where += f" -> {str(err.filename2)!r}"
    hint = {
        errno.EACCES: "check its permissions",
        errno.EPERM: "check its permissions",
        errno.ENOSPC: "free space on that disk or write elsewhere",
        errno.EDQUOT: "free space (disk quota) or write elsewhere",
        errno.ENAMETOOLONG: "a name in the path is longer than the file system allows (255 bytes); "
        "shorten it",
        errno.EROFS: "the file system is read-only; write elsewhere",
        errno.ENOENT: "check the path",
        errno.ENOTDIR: "a part of the path is a file, not a folder; check the path",
        errno.EISDIR: "it is a folder; give a file name",
        errno.ELOOP: "too many symbolic links; check the path",
        errno.EIO: "the device reports an input/output error; check the disk",
    }.get(err.errno or 0, "check the path")
    return f"{action}{where}: {_reason(err)}; {hint}"


# ---- output targets --------------------------------------------------------------------------------------


@dataclass
class _Target:
    """Where an output goes: ``path`` (the real file, symlinks followed), ``kind`` 'new', 'file' or
    'stream' (a character device or FIFO, written through), and the old file's stat (None if new)."""

    path: Path
    kind: str
    old: os.stat_result | None


def _resolve_target(path: str | os.PathLike[str]) -> _Target:
    given = Path(path)
    target = given
    try:
        if given.is_symlink():
            real = Path(os.path.realpath(given))
            if not real.exists():
                raise InputError(
                    f"cannot write {str(given)!r}: it is a symbolic link to {str(real)!r}, which does not "
                    "exist; remove the link or give another name"
                )
            target = real  # follow the link explicitly: its target is replaced, the link stays
        st = os.stat(target)
    except FileNotFoundError:
        return _Target(target, "new", None)
    except OSError as err:
        raise InputError(describe_os_error(err, "cannot write")) from err
    mode = st.st_mode
    if stat.S_ISDIR(mode):
        raise InputError(f"cannot write {str(given)!r}: it is a folder; give a file name")
    if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
        return _Target(target, "stream", st)
    if not stat.S_ISREG(mode):
        what = "a block device" if stat.S_ISBLK(mode) else "a socket" if stat.S_ISSOCK(mode) else "special"
        raise InputError(f"cannot write {str(given)!r}: it is {what}, not a file; give a file name")
    _check_replaceable(given, target, st)
    return _Target(target, "file", st)


def _check_replaceable(given: Path, target: Path, st: os.stat_result) -> None:
    """An existing regular output: not an input, not read-only, not hard-linked (unless forced)."""
    key = (st.st_dev, st.st_ino)
    if key in POLICY.inputs:
        raise InputError(
            f"output {str(given)!r} is the input {POLICY.inputs[key]!r}; writing it would destroy the input: "
            "give another output name"
        )
    if POLICY.force:
        return
    if not (st.st_mode & 0o222) or not os.access(target, os.W_OK):
        raise InputError(
            f"output {str(given)!r} exists and is read-only (mode {stat.S_IMODE(st.st_mode):04o}); "
            "make it writable, choose another name, or pass --force to replace it"
        )
    if st.st_nlink > 1:
        raise InputError(
            f"output {str(given)!r} has {st.st_nlink} hard links; replacing it would split them (the "
            "other names keep the old content): remove it first, choose another name, or pass --force"
        )


def check_output(path: str | os.PathLike[str]) -> None:
    """Raise :class:`InputError` now if ``path`` may not be written (see the module docstring)."""
    _resolve_target(path)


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


def _check_folder(path: Path) -> Path:
    """A folder output may be new, empty, or carry :data:`OWNED_MARKER` (a previous run's); returns the real
    folder (a symlink to a folder is followed)."""
    real = Path(os.path.realpath(path)) if path.is_symlink() else path
    try:
        st = os.stat(real)
    except FileNotFoundError:
        return real
    except OSError as err:
        raise InputError(describe_os_error(err, "cannot write")) from err
    if not stat.S_ISDIR(st.st_mode):
        raise InputError(
            f"cannot write the folder {str(path)!r}: a file of that name exists; give another name"
        )
    if (st.st_dev, st.st_ino) in POLICY.inputs:
        raise InputError(
            f"output folder {str(path)!r} is the input {POLICY.inputs[(st.st_dev, st.st_ino)]!r}"
        )
    try:
        names = [n for n in os.listdir(real) if n != OWNED_MARKER]
    except OSError as err:
        raise InputError(describe_os_error(err, "cannot write")) from err
    if names and not (real / OWNED_MARKER).is_file():
        raise InputError(
            f"output folder {str(path)!r} is not empty and was not made by lasertherm (no {OWNED_MARKER}); "
            "a run replaces its folder whole: give a new or empty folder"
        )
    return real


def check_folder_is_not_input(path: str | os.PathLike[str]) -> None:
    """Raise :class:`InputError` if the folder output ``path`` is a file (or another non-folder) or one of
    the run's input folders."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        return
    except OSError as err:
        raise InputError(describe_os_error(err, "cannot write into")) from err
    if not stat.S_ISDIR(st.st_mode):
        raise InputError(f"{str(p)!r} exists and is not a folder; give a folder name (created if missing)")
    if (st.st_dev, st.st_ino) in POLICY.inputs:
        raise InputError(
            f"output folder {str(p)!r} is the input {POLICY.inputs[(st.st_dev, st.st_ino)]!r}; "
            "give another folder"
        )


def claim_folder(path: str | os.PathLike[str], marker: str, what: str) -> Path:
    """Make ``path`` a folder that ``what`` (e.g. ``simulate``) owns: it may be new, empty, or carry
    ``marker`` from an earlier run; a file, or a non-empty folder without the marker (the user's own files)
    is refused. Writes the marker; returns the folder."""
    p = Path(path)
    try:
        if p.exists() and not p.is_dir():
            raise InputError(f"{str(p)!r} exists and is not a folder; give another output folder")
        if p.is_dir() and any(n != marker for n in os.listdir(p)) and not (p / marker).is_file():
            raise InputError(
                f"{str(p)!r} is not empty and was not made by lasertherm {what}; give a new or empty folder "
                "(files in it could be overwritten)"
            )
        p.mkdir(parents=True, exist_ok=True)
        (p / marker).write_text(f"made by lasertherm {what}\n")
    except OSError as err:
        raise InputError(describe_os_error(err, "cannot write")) from err
    return p


def check_output_folder(path: str | os.PathLike[str]) -> None:
    """Raise :class:`InputError` now unless ``path`` may be replaced by a run's folder output."""
    _check_folder(Path(path))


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


# ---- inputs ----------------------------------------------------------------------------------------------


def check_input_file(path: str | os.PathLike[str], what: str = "file") -> Path:
    """``path`` as a :class:`Path` if it is a regular file (symlinks followed); else :class:`InputError`
    (missing, a folder, a FIFO or device that would block or never end, unreadable)."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError as err:
        raise InputError(f"{what} {str(p)!r} does not exist; check the path") from err
    except OSError as err:
        raise InputError(describe_os_error(err, f"cannot read {what}")) from err
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{what} {str(p)!r} is a folder; give a file")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(
            f"{what} {str(p)!r} is not a regular file (a FIFO, device or socket); give a file on disk"
        )
    if not os.access(p, os.R_OK):
        raise InputError(f"cannot read {what} {str(p)!r}: permission denied; check its permissions")
    return p


class _LimitedLoader(yaml.SafeLoader):
    """A SafeLoader that refuses deep nesting and documents that alias expansion would make huge."""

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > YAML_MAX_DEPTH:
                raise _YamlLimitError(f"nested deeper than {YAML_MAX_DEPTH} levels")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


class _YamlLimitError(Exception):
    pass


def _expanded_size(node: Any, memo: dict[int, int]) -> int:
    """Number of nodes of ``node`` with every alias expanded (memoised: linear in the composed graph)."""
    key = id(node)
    if key in memo:
        return memo[key]
    memo[key] = 1  # a cycle (recursive alias) counts once here; its size is caught by the limit below
    total = 1
    if isinstance(node, yaml.SequenceNode):
        for child in node.value:
            total += _expanded_size(child, memo)
            if total > YAML_MAX_NODES:
                break
    elif isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            total += _expanded_size(k, memo) + _expanded_size(v, memo)
            if total > YAML_MAX_NODES:
                break
    memo[key] = total
    return total


def safe_load_limited(text: str | bytes) -> Any:
    """``yaml.safe_load`` with limits: at most :data:`YAML_MAX_DEPTH` levels of nesting and
    :data:`YAML_MAX_NODES` nodes after alias expansion; raises ``yaml.YAMLError`` (or
    :class:`InputError` for the limits) instead of hanging or exhausting memory."""
    if len(text) > YAML_MAX_BYTES:
        raise InputError(f"YAML text of {len(text)} bytes is larger than {YAML_MAX_BYTES} bytes")
    loader = _LimitedLoader(text)
    try:
        try:
            node = loader.get_single_node()
        except _YamlLimitError as err:
            raise InputError(f"YAML is {err}; a camera, target or bag metadata file is much flatter") from err
        except RecursionError as err:
            raise InputError("YAML is nested too deeply") from err
        if node is None:
            return None
        size = _expanded_size(node, {})
        if size > YAML_MAX_NODES:
            raise InputError(
                f"YAML expands to more than {YAML_MAX_NODES} nodes (aliases repeating aliases: a 'billion "
                "laughs' bomb?); refusing to build it"
            )
        return loader.construct_document(node)
    finally:
        loader.dispose()


def load_yaml(path: str | os.PathLike[str], what: str = "YAML file") -> dict[str, Any]:
    """Safe-load a YAML mapping with limits (:func:`safe_load_limited`); raise :class:`InputError` with a
    one-line reason on any problem."""
    p = check_input_file(path, what)
    try:
        size = p.stat().st_size
        if size > YAML_MAX_BYTES:
            raise InputError(f"{what} {str(p)!r} is {size} bytes; a YAML {what} is a few kB: check the path")
        raw = p.read_bytes()
    except OSError as err:
        raise InputError(describe_os_error(err, f"cannot read {what}")) from err
    try:
        data = safe_load_limited(raw.decode("utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise InputError(f"{what} {str(p)!r} is not valid YAML: {str(err).splitlines()[0]}") from err
    except InputError as err:
        raise InputError(f"{what} {str(p)!r}: {err}") from err
    if not isinstance(data, dict):
        raise InputError(f"{what} {str(p)!r} must contain a YAML mapping at the top level")
    return data


def dump_yaml(data: Any) -> str:
    """YAML text with keys in insertion order and flow-style short lists."""
    return str(yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120))
