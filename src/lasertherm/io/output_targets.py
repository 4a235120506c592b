"""What an output may be, checked before anything is written (docs/bad-input.md, "Files").

The run's policy (:data:`POLICY`: ``--force``, and the run's input files registered by
:func:`register_inputs`, which no output may replace), the resolution of an output name to its real target
(a symbolic link followed, a character device or FIFO written through, a folder, block device, socket,
read-only or hard-linked file refused: :func:`check_output`), the rules for folder outputs
(:data:`OWNED_MARKER`, :func:`check_output_folder`, :func:`claim_folder`) and the one-line message of an
:class:`OSError` (:func:`describe_os_error`). Writing itself is in :mod:`.atomic_output`; everything is
re-exported by :mod:`lasertherm.io.files`.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from lasertherm.errors import InputError

#: Marker file in a folder that a lasertherm run owns (overlays, reports): a later run may replace it whole.
OWNED_MARKER = ".lasertherm-output"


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
