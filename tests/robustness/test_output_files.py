"""Output files (lasertherm.io.files): nothing lost, nothing replaced that is not ours. An output that is an
input (same inode), symlinks, devices and FIFOs, modes, read-only files, hard links, several outputs
committed together, folders owned by a marker, leftovers of a killed run, a full disk (a real 64 kB tmpfs
when we may mount one, /dev/full, and a simulated ENOSPC). Files made here (no shared data)."""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from lasertherm.errors import InputError
from lasertherm.io import files
from lasertherm.io.files import OWNED_MARKER, OutputSet, write_text_atomic


@pytest.fixture(autouse=True)
def _fresh_policy() -> Iterator[None]:
    files.clear_inputs()
    files.set_force(False)
    yield
    files.clear_inputs()
    files.set_force(False)


def _one_line(err: pytest.ExceptionInfo[BaseException]) -> str:
    msg = str(err.value)
    assert "\n" not in msg
    return msg


def test_output_that_is_an_input_is_refused(tmp_path: Path) -> None:
    bag = tmp_path / "rec.bag"
    bag.write_bytes(b"precious recording")
    files.register_inputs([bag])
    link = tmp_path / "link.bag"
    link.symlink_to(bag)
    hard = tmp_path / "hard.bag"
    os.link(bag, hard)
    for out in (bag, link, hard, tmp_path / "." / "rec.bag"):
        with pytest.raises(InputError) as err:
            write_text_atomic(out, "x")
        assert "is the input" in _one_line(err)
    assert bag.read_bytes() == b"precious recording"
    # a ROS 2 bag folder: the files directly inside are inputs too
    folder = tmp_path / "r2"
    folder.mkdir()
    (folder / "metadata.yaml").write_text("x: 1\n")
    files.register_inputs([folder])
    with pytest.raises(InputError, match="is the input"):
        write_text_atomic(folder / "metadata.yaml", "y")


def test_symlink_is_followed_and_kept(tmp_path: Path) -> None:
    real = tmp_path / "real.yaml"
    real.write_text("old\n")
    link = tmp_path / "out.yaml"
    link.symlink_to(real)
    write_text_atomic(link, "new\n")
    assert link.is_symlink() and real.read_text() == "new\n"
    dangling = tmp_path / "dangling.yaml"
    dangling.symlink_to(tmp_path / "missing" / "x.yaml")
    with pytest.raises(InputError) as err:
        write_text_atomic(dangling, "x")
    assert "symbolic link" in _one_line(err)
    assert not (tmp_path / "missing").exists()


def test_devices_are_written_through_not_replaced(tmp_path: Path) -> None:
    before = os.stat("/dev/null")
    write_text_atomic("/dev/null", "discarded\n")
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and (before.st_ino, before.st_rdev) == (after.st_ino, after.st_rdev)
    with pytest.raises(InputError) as err:  # a full device: ENOSPC, one line with the path
        write_text_atomic("/dev/full", "x" * 100_000)
    assert "'/dev/full'" in _one_line(err) and "No space left" in str(err.value)


def test_fifo_with_and_without_reader(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.jsonl"
    os.mkfifo(fifo)
    with pytest.raises(InputError) as err:  # nobody reads: refused at once instead of blocking
        write_text_atomic(fifo, "x")
    assert "no program is reading" in _one_line(err)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    for _ in range(200):  # wait until the reader has opened the FIFO
        try:
            write_text_atomic(fifo, "through the pipe\n")
            break
        except InputError:
            threading.Event().wait(0.01)
    reader.join(5)
    assert got == [b"through the pipe\n"] and stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_socket_is_refused(tmp_path: Path) -> None:
    import socket

    path = tmp_path / "s.sock"
    with socket.socket(socket.AF_UNIX) as s:
        s.bind(str(path))
        with pytest.raises(InputError, match="socket"):
            write_text_atomic(path, "x")


def test_mode_is_kept_read_only_refused_unless_forced(tmp_path: Path) -> None:
    out = tmp_path / "secret.yaml"
    out.write_text("old\n")
    out.chmod(0o600)
    write_text_atomic(out, "new\n")
    assert stat.S_IMODE(out.stat().st_mode) == 0o600 and out.read_text() == "new\n"
    out.chmod(0o444)
    with pytest.raises(InputError) as err:
        write_text_atomic(out, "newer\n")
    assert "read-only" in _one_line(err) and "--force" in str(err.value)
    assert out.read_text() == "new\n"
    files.set_force(True)
    write_text_atomic(out, "forced\n")
    assert out.read_text() == "forced\n" and stat.S_IMODE(out.stat().st_mode) == 0o444


def test_hard_link_is_not_split_silently(tmp_path: Path) -> None:
    out = tmp_path / "a.yaml"
    out.write_text("old\n")
    other = tmp_path / "b.yaml"
    os.link(out, other)
    with pytest.raises(InputError) as err:
        write_text_atomic(out, "new\n")
    assert "hard links" in _one_line(err)
    assert other.read_text() == "old\n" and out.read_text() == "old\n"


def test_outputs_commit_together_or_not_at_all(tmp_path: Path) -> None:
    a, b = tmp_path / "a.jsonl", tmp_path / "b.mcap"
    a.write_text("old a\n")
    b.write_text("old b\n")

    def failing_run() -> None:
        with OutputSet() as outs:
            outs.file(a).write("new a\n")
            outs.path(b).write_text("new b\n")
            raise RuntimeError("the run failed after writing both")

    with pytest.raises(RuntimeError):
        failing_run()
    assert (a.read_text(), b.read_text()) == ("old a\n", "old b\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.jsonl", "b.mcap"]
    # the second rename fails (its target became a folder meanwhile): the first is rolled back
    outs = OutputSet()
    outs.file(a).write("new a\n")
    outs.path(b).write_text("new b\n")
    b.unlink()
    b.mkdir()
    (b / "x").write_text("")
    with pytest.raises(InputError):
        outs.commit()
    assert a.read_text() == "old a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.jsonl", "b.mcap"]


def test_owned_folder_is_replaced_whole_foreign_one_refused(tmp_path: Path) -> None:
    ov = tmp_path / "overlays"
    with OutputSet() as outs:
        d = outs.folder(ov)
        for i in range(3):
            (d / f"overlay_{i}.png").write_bytes(b"png")
    assert (ov / OWNED_MARKER).is_file() and len(list(ov.glob("*.png"))) == 3
    with OutputSet() as outs:  # a second run with fewer frames: no stale overlays of the first
        (outs.folder(ov) / "overlay_0.png").write_bytes(b"png2")
    assert sorted(p.name for p in ov.glob("*.png")) == ["overlay_0.png"]

    def failing_run() -> None:
        with OutputSet() as outs:
            (outs.folder(ov) / "overlay_0.png").write_bytes(b"png3")
            raise RuntimeError

    with pytest.raises(RuntimeError):  # a failed run keeps the previous overlays
        failing_run()
    assert (ov / "overlay_0.png").read_bytes() == b"png2"
    mine = tmp_path / "holiday"
    mine.mkdir()
    (mine / "photo.png").write_bytes(b"user's")
    with pytest.raises(InputError) as err:
        OutputSet().folder(mine)
    assert "not made by lasertherm" in _one_line(err)
    assert (mine / "photo.png").read_bytes() == b"user's"


def test_leftovers_of_a_killed_run_are_cleaned(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "d.jsonl"
    code = (
        "import os, sys\n"
        "from lasertherm.io.files import OutputSet\n"
        "o = OutputSet(); o.file(sys.argv[1]).write('half'); o.folder(sys.argv[2]); os._exit(9)\n"
    )
    subprocess.run([sys.executable, "-c", code, str(out), str(tmp_path / "ov")], check=False)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert len(left) == 2 and all(".lasertherm-" in n for n in left), left
    write_text_atomic(out, "whole\n")
    with OutputSet() as outs:
        outs.folder(tmp_path / "ov")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.jsonl", "ov"]
    assert "leftover" in capsys.readouterr().err
    # a live run's staged files are not touched
    live = tmp_path / f".d.jsonl.lasertherm-{os.getpid()}-0000aaaa.tmp"
    live.write_text("")
    write_text_atomic(out, "again\n")
    assert live.exists()


def test_full_disk_simulated(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "d.yaml"
    out.write_text("old\n")

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(InputError) as err:
        write_text_atomic(out, "new\n")
    assert "No space left" in _one_line(err) and "d.yaml" in str(err.value)
    assert out.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["d.yaml"]


@contextlib.contextmanager
def _tmpfs(path: Path, size: str) -> Iterator[Path]:
    path.mkdir()
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], check=False, capture_output=True
    )
    if r.returncode != 0:
        pytest.skip("cannot mount a tmpfs here (not root / no CAP_SYS_ADMIN); the simulated ENOSPC covers it")
    try:
        yield path
    finally:
        subprocess.run(["umount", str(path)], check=False)


def test_full_disk_real_tmpfs(tmp_path: Path) -> None:
    with _tmpfs(tmp_path / "small", "64k") as small:
        out = small / "big.bin"
        with pytest.raises(InputError) as err:
            files.write_bytes_atomic(out, b"\0" * 1_000_000)
        assert "No space left" in _one_line(err) and "big.bin" in str(err.value)
        assert list(small.iterdir()) == []


def test_one_name_for_two_outputs_is_refused(tmp_path: Path) -> None:
    outs = OutputSet()
    outs.file(tmp_path / "x.jsonl")
    with pytest.raises(InputError) as err:
        outs.path(tmp_path / "." / "x.jsonl")
    assert "two outputs" in _one_line(err)
    outs.abort()
    assert list(tmp_path.iterdir()) == []


def test_input_folder_protects_its_bag_and_image_files_only(tmp_path: Path) -> None:
    folder = tmp_path / "in"
    folder.mkdir()
    for name in ("metadata.yaml", "rec_0.db3", "left01.PNG", "camera.yaml"):
        (folder / name).write_text("x\n")
    files.register_inputs([folder])
    for name in ("metadata.yaml", "rec_0.db3", "left01.PNG"):
        with pytest.raises(InputError, match="is the input"):
            write_text_atomic(folder / name, "y\n")
    write_text_atomic(folder / "camera.yaml", "an earlier run's output, replaced\n")
    assert (folder / "metadata.yaml").read_text() == "x\n"


def test_bag_writer_removes_what_a_killed_writer_left(tmp_path: Path) -> None:
    from lasertherm.io.bags import BagWriter

    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], check=True, capture_output=True, text=True
    )
    left = tmp_path / f".x.bag.lasertherm-{int(dead.stdout)}-k3_j9x"
    left.mkdir()
    (left / "x.bag").write_bytes(b"half a bag")
    with BagWriter(tmp_path / "x.bag"):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.bag"]
