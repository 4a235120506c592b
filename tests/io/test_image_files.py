"""Image files as real cameras write them (issue 14 part 2) and header-declared size bombs (issue 17).

Data:
- REAL: OpenCV's chessboard JPEGs (tests/data/opencv-chessboard-left, vendored), and byte-level variants of
  them as cameras write them: bytes after the end-of-image marker (FLIR, phones), EXIF/APP1 segments that
  hold a JPEG thumbnail with its own end marker, FLIR-style APP1 segments, progressive re-encodings,
  upper-case extensions, cut-off copies.
- SIMULATED (built here with OpenCV and Pillow): colour-mapped (palette) thermal JPEGs and PNGs of the real
  chessboard, 16-bit PNG/TIFF (little- and big-endian), 32-bit float TIFF, grey-as-colour JPEGs, folders with
  non-image files, and size bombs (a valid 0.87 MB PNG declaring 30000x30000, a JPEG and a TIFF declaring
  huge sizes).
"""

from __future__ import annotations

import io
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image as PILImage

from lasertherm.calibration.patterns import PatternSpec, detect_grid
from lasertherm.errors import InputError
from lasertherm.io.image_headers import _jpeg_data_end
from lasertherm.io.images import (
    DEFAULT_MAX_PIXELS,
    iter_images,
    read_header,
    read_image,
)
from realdata import real_data

CHESS = PatternSpec("chessboard", 6, 9, 0.025)


def _left(name: str = "left01.jpg") -> bytes:
    return (real_data("opencv-chessboard-left") / name).read_bytes()


def _decoded(data: bytes) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)


def _segment(marker: int, payload: bytes) -> bytes:
    return bytes([0xFF, marker]) + struct.pack(">H", len(payload) + 2) + payload


def _with_exif_thumbnail(jpeg: bytes) -> bytes:
    """APP1 Exif segment holding a small JPEG thumbnail (its own SOI..EOI) plus a FLIR-style APP1, inserted
    after SOI: a naive search for the end marker finds the thumbnail's."""
    thumb = cv2.imencode(".jpg", cv2.resize(_decoded(jpeg), (80, 60)))[1].tobytes()
    tiff = b"II*\x00" + struct.pack("<I", 8) + struct.pack("<H", 0) + struct.pack("<I", 0)
    exif = _segment(0xE1, b"Exif\x00\x00" + tiff + thumb)
    flir = _segment(0xE1, b"FLIR\x00\x01\x01\x0b" + bytes(range(256)) * 200 + b"\xff\xd9\xff\xd8")
    return jpeg[:2] + exif + flir + jpeg[2:]


def _progressive(jpeg: bytes) -> bytes:
    buf = io.BytesIO()
    PILImage.fromarray(_decoded(jpeg)).save(buf, "JPEG", progressive=True, quality=95)
    return buf.getvalue()


# ---- what cameras write: accepted --------------------------------------------------------------------


@pytest.mark.parametrize(
    "variant", ["as_is", "trailing_flir", "trailing_zeros", "exif_thumbnail", "exif_and_trailing", "restart"]
)
def test_real_jpeg_variants_decode_to_the_same_pixels(tmp_path: Path, variant: str) -> None:
    """REAL left01.jpg with bytes after EOI or extra APP1 segments: decoded exactly as the original."""
    base = _left()
    data = {
        "as_is": base,
        "trailing_flir": base + b"FLIR\x00" + bytes(range(256)) * 40 + b"\xff\xd8\xff\xe0",  # another SOI
        "trailing_zeros": base + bytes(4096),
        "exif_thumbnail": _with_exif_thumbnail(base),
        "exif_and_trailing": _with_exif_thumbnail(base) + b"\xff\xd9junk" * 100,
        "restart": base,
    }[variant]
    if variant == "restart":  # re-encoded with restart markers (RSTn inside the entropy-coded data)
        data = cv2.imencode(".jpg", _decoded(base), [cv2.IMWRITE_JPEG_RST_INTERVAL, 4])[1].tobytes()
    path = tmp_path / "IMG_0001.JPG"
    path.write_bytes(data)
    img = read_image(path)
    assert img.encoding == "mono8"
    np.testing.assert_array_equal(img.pixels, _decoded(data if variant == "restart" else base))
    hdr = read_header(path)
    assert (hdr.format, hdr.width, hdr.height, hdr.channels, hdr.bits) == ("JPEG", 640, 480, 1, 8)


def test_progressive_jpeg_of_the_real_image(tmp_path: Path) -> None:
    data = _progressive(_left())
    (tmp_path / "p.jpeg").write_bytes(data + b"\x00trailer")
    assert read_header(tmp_path / "p.jpeg").progressive
    img = read_image(tmp_path / "p.jpeg")
    assert img.encoding == "mono8"
    assert np.abs(img.pixels.astype(int) - _decoded(_left()).astype(int)).mean() < 2.0
    assert detect_grid(img.pixels, CHESS) is not None


@pytest.mark.parametrize("cmap", [cv2.COLORMAP_INFERNO, cv2.COLORMAP_HOT, cv2.COLORMAP_MAGMA])
def test_colour_mapped_thermal_jpeg_is_colour_and_says_palette(tmp_path: Path, cmap: int) -> None:
    """An 8-bit colour-mapped JPEG (as thermal cameras export): bgr8, noted as a palette (not temperatures),
    still usable for grid detection."""
    grey = _decoded(_left())
    cv2.imwrite(str(tmp_path / "ir_0001.jpg"), cv2.applyColorMap(grey, cmap), [cv2.IMWRITE_JPEG_QUALITY, 90])
    PILImage.fromarray(grey).convert("P", palette=PILImage.Palette.ADAPTIVE, colors=64).save(
        tmp_path / "x.png"
    )
    notes: list[str] = []
    got = dict(iter_images(tmp_path, on_note=notes.append))
    assert got["ir_0001.jpg"].encoding == "bgr8"
    assert got["x.png"].encoding == "bgr8"
    assert read_header(tmp_path / "x.png").palette
    assert any("palette" in n and "not temperatures" in n for n in notes), notes
    for img in got.values():
        assert detect_grid(img.pixels, CHESS) is not None


def test_grey_picture_saved_as_colour_jpeg_is_grey(tmp_path: Path) -> None:
    grey = _decoded(_left())
    PILImage.fromarray(grey).convert("RGB").save(tmp_path / "g.jpg", quality=92)
    assert read_header(tmp_path / "g.jpg").channels == 3
    img = read_image(tmp_path / "g.jpg")
    assert img.encoding == "mono8"
    assert np.abs(img.pixels.astype(int) - grey.astype(int)).mean() < 3.0


@pytest.mark.parametrize("kind", ["png16", "tiff16", "tiff16_big_endian", "TIF16_upper"])
def test_16_bit_exports_are_read_as_stored(tmp_path: Path, kind: str) -> None:
    """16-bit raw counts / scaled temperatures (e.g. Optris (T + 100) * 10): the stored values come back."""
    rng = np.random.default_rng(1)
    counts = (rng.normal(7400, 300, (48, 64))).astype(np.uint16)
    name = {"png16": "f.png", "tiff16": "f.tiff", "tiff16_big_endian": "f.tif", "TIF16_upper": "F.TIF"}[kind]
    if kind == "tiff16_big_endian":
        PILImage.frombytes("I;16B", (64, 48), counts.astype(">u2").tobytes()).save(tmp_path / name)
    else:
        assert cv2.imwrite(str(tmp_path / name), counts)
    notes: list[str] = []
    ((_n, img),) = list(iter_images(tmp_path, on_note=notes.append))
    assert img.encoding == "mono16"
    np.testing.assert_array_equal(img.pixels, counts)
    assert read_header(tmp_path / name).bits == 16
    assert any("16-bit" in n and "raw counts" in n for n in notes)


def test_float_tiff_temperatures(tmp_path: Path) -> None:
    temps = np.random.default_rng(2).normal(25.0, 3.0, (30, 40)).astype(np.float32)
    assert cv2.imwrite(str(tmp_path / "t.tiff"), temps)
    img = read_image(tmp_path / "t.tiff")
    assert img.encoding == "32FC1"
    np.testing.assert_array_equal(img.pixels, temps)


def test_folder_with_non_image_files_and_upper_case(tmp_path: Path) -> None:
    """A camera card: upper-case names, a FLIR-like trailer, and the files operating systems leave behind."""
    src = real_data("opencv-chessboard-left")
    for i, name in enumerate(["left01.jpg", "left02.jpg", "left03.jpg"]):
        (tmp_path / f"FLIR{i:04d}.JPG").write_bytes((src / name).read_bytes() + b"FFF\x00trailer" * 50)
    (tmp_path / "._FLIR0000.JPG").write_bytes(b"\x00\x05\x16\x07 Mac OS X resource fork")
    (tmp_path / ".DS_Store").write_bytes(b"\x00\x00\x00\x01Bud1")
    (tmp_path / "Thumbs.db").write_bytes(b"\xd0\xcf\x11\xe0")
    (tmp_path / "notes.txt").write_text("board 9x6, 25 mm")
    (tmp_path / "calib.yaml").write_text("image_width: 640\n")
    notes: list[str] = []
    got = list(iter_images(tmp_path, on_note=notes.append))
    assert [n for n, _ in got] == ["FLIR0000.JPG", "FLIR0001.JPG", "FLIR0002.JPG"]
    assert all(detect_grid(im.pixels, CHESS) is not None for _, im in got)
    assert len(notes) == 1 and "skipped 5 file(s)" in notes[0] and "notes.txt" in notes[0]


def test_cli_calibrates_from_a_folder_as_a_camera_writes_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """REAL: six chessboard JPEGs renamed upper-case with trailers and EXIF, one progressive, beside a
    README: calibrate-intrinsics accepts them (the issue's FLIR set was refused as 'cut off')."""
    from lasertherm.cli.main import main

    src = real_data("opencv-chessboard-left")
    folder = tmp_path / "DCIM"
    folder.mkdir()
    for i, name in enumerate(
        ["left01.jpg", "left02.jpg", "left03.jpg", "left04.jpg", "left05.jpg", "left06.jpg"]
    ):
        data = (src / name).read_bytes()
        data = _progressive(data) if i == 5 else _with_exif_thumbnail(data) + b"\x00FLIR" * 99
        (folder / f"IMG_{i:04d}.JPG").write_bytes(data)
    (folder / "README.txt").write_text("x")
    out = tmp_path / "cam.yaml"
    rc = main([
        "calibrate-intrinsics", str(folder), "--pattern", "chessboard", "--rows", "6", "--cols", "9",
        "--spacing", "0.025", "-o", str(out),
    ])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 0, err
    assert out.is_file()
    assert "skipped 1 file(s) that are not images: README.txt" in err


# ---- cut off or damaged: refused ----------------------------------------------------------------------


@pytest.mark.parametrize("keep", [0.3, 0.9, 0.999, -2])
@pytest.mark.parametrize("kind", ["baseline", "progressive", "exif"])
def test_cut_off_jpeg_is_refused(tmp_path: Path, keep: float, kind: str) -> None:
    """Cut anywhere, even just before the end marker: 'cut off', also with an EXIF thumbnail whose own end
    marker precedes the cut."""
    data = {"baseline": _left(), "progressive": _progressive(_left()), "exif": _with_exif_thumbnail(_left())}[
        kind
    ]
    cut = data[:-2] if keep == -2 else data[: int(len(data) * keep)]
    (tmp_path / "c.jpg").write_bytes(cut)
    assert _jpeg_data_end(cut) is None
    with pytest.raises(InputError, match="cut off"):
        read_image(tmp_path / "c.jpg")
    if keep == 0.3 and kind == "exif":  # the cut is inside the APP1 segments, before the frame header
        with pytest.raises(InputError, match="ends inside its header"):
            read_header(tmp_path / "c.jpg")


@pytest.mark.parametrize("keep", [0.5, 0.99])
def test_cut_off_png_and_tiff_are_refused(tmp_path: Path, keep: float) -> None:
    arr = _decoded(_left()).astype(np.uint16) * 250
    for ext in (".png", ".tiff"):
        data = cv2.imencode(ext, arr)[1].tobytes()
        (tmp_path / f"c{ext}").write_bytes(data[: int(len(data) * keep)])
        with pytest.raises(InputError, match=r"cut off|cannot decode"):
            read_image(tmp_path / f"c{ext}")


def test_not_an_image_and_special_files(tmp_path: Path) -> None:
    (tmp_path / "x.jpg").write_bytes(b"this is text, not a JPEG")
    with pytest.raises(InputError, match="cannot decode"):
        read_image(tmp_path / "x.jpg")
    (tmp_path / "d.png").mkdir()
    with pytest.raises(InputError, match="not a regular file"):
        read_image(tmp_path / "d.png")


# ---- size bombs: refused before decoding -------------------------------------------------------------


def _png_bomb(path: Path, width: int, height: int) -> None:
    """A valid grey 8-bit PNG of zeros (deflate compresses them about 1000:1), built without compressing
    gigabytes: one raw-deflate block of whole zero rows, ended by a full flush (so it refers to nothing
    before it), repeated; the zlib checksum of n zero bytes is ``(n mod 65521) << 16 | 1``."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    row = width + 1  # filter byte + pixels
    rows_per = max(1, (1 << 24) // row)
    while height % rows_per:
        rows_per -= 1
    comp = zlib.compressobj(9, zlib.DEFLATED, -15)
    block = comp.compress(bytes(row * rows_per)) + comp.flush(zlib.Z_FULL_FLUSH)
    end = zlib.compressobj(9, zlib.DEFLATED, -15).flush(zlib.Z_FINISH)
    adler = ((row * height) % 65521) << 16 | 1
    stream = b"\x78\xda" + block * (height // rows_per) + end + struct.pack(">I", adler)
    with path.open("wb") as fh:
        fh.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)))
        fh.write(chunk(b"IDAT", stream))
        fh.write(chunk(b"IEND", b""))


def test_the_bomb_generator_writes_a_valid_png(tmp_path: Path) -> None:
    _png_bomb(tmp_path / "small.png", 300, 200)
    np.testing.assert_array_equal(read_image(tmp_path / "small.png").pixels, np.zeros((200, 300), np.uint8))


def _jpeg_declaring(width: int, height: int) -> bytes:
    data = bytearray(_left())
    i = data.find(b"\xff\xc0")
    struct.pack_into(">HH", data, i + 5, height, width)
    return bytes(data)


def _tiff_declaring(width: int, height: int) -> bytes:
    """A little-endian TIFF header whose IFD declares width x height 8-bit grey (one tiny strip)."""
    entries = [(256, 4, 1, width), (257, 4, 1, height), (258, 3, 1, 8), (259, 3, 1, 8), (262, 3, 1, 1),
               (273, 4, 1, 200), (277, 3, 1, 1), (278, 4, 1, height), (279, 4, 1, 16)]  # fmt: skip
    ifd = struct.pack("<H", len(entries))
    for tag, typ, count, value in entries:
        ifd += struct.pack("<HHI", tag, typ, count) + (
            struct.pack("<HH", value, 0) if typ == 3 else struct.pack("<I", value)
        )
    ifd += struct.pack("<I", 0)
    head = b"II*\x00" + struct.pack("<I", 8) + ifd
    return head + bytes(200 - len(head)) + zlib.compress(bytes(16))


def test_bombs_are_refused_from_the_header(tmp_path: Path) -> None:
    """SIMULATED bombs: a JPEG declaring 60000x60000, a TIFF declaring 40000x30000, a small PNG declaring
    20000x20000; each refused with its declared size, and a camera file's size refuses any other size."""
    (tmp_path / "j.jpg").write_bytes(_jpeg_declaring(60000, 60000))
    (tmp_path / "t.tif").write_bytes(_tiff_declaring(40000, 30000))
    _png_bomb(tmp_path / "p.png", 20000, 20000)
    assert (tmp_path / "p.png").stat().st_size < 1_000_000
    for name, dims in [
        ("j.jpg", "60000x60000"),
        ("t.tif", "40000x30000"),
        ("p.png", "20000x20000"),
    ]:
        with pytest.raises(InputError, match=dims):
            read_image(tmp_path / name)
    assert read_header(tmp_path / "t.tif").size == (40000, 30000)
    with pytest.raises(InputError, match="camera file is for 640x480"):
        read_image(tmp_path / "p.png", expect_size=(640, 480))
    (tmp_path / "ok.jpg").write_bytes(_left())
    with pytest.raises(InputError, match="640x480 but the camera file is for 382x288"):
        list(iter_images(tmp_path / "ok.jpg", expect_size=(382, 288)))
    assert DEFAULT_MAX_PIXELS < 20000 * 20000


def test_folder_with_a_bomb_or_two_sizes_is_refused_before_anything_is_decoded(tmp_path: Path) -> None:
    """The headers of a whole folder are checked before its first image is decoded (``next`` raises)."""
    (tmp_path / "a.jpg").write_bytes(_left())
    (tmp_path / "z.jpg").write_bytes(_jpeg_declaring(65000, 65000))
    with pytest.raises(InputError, match=r"z\.jpg.*65000x65000"):
        next(iter_images(tmp_path))
    (tmp_path / "z.jpg").unlink()
    (tmp_path / "b.png").write_bytes(cv2.imencode(".png", np.zeros((240, 320), np.uint8))[1].tobytes())
    with pytest.raises(InputError, match=r"b\.png is 320x240 but a\.jpg is 640x480"):
        next(iter_images(tmp_path))


_PEAK_SCRIPT = """
import resource, sys
from lasertherm.errors import InputError
from lasertherm.io.images import read_image
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
try:
    read_image(sys.argv[1])
    print("decoded")
except InputError as err:
    print("refused", (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) // 1024, err)
"""


def test_png_bomb_30000_squared_costs_no_memory(tmp_path: Path) -> None:
    """The issue's case: a valid 0.87 MB PNG declaring 30000x30000 (900 MB of pixels; 5-12 GB before this
    check). Refused after reading its header; the peak memory it adds is measured in a fresh process."""
    _png_bomb(tmp_path / "bomb.png", 30000, 30000)
    size = (tmp_path / "bomb.png").stat().st_size
    assert 0.8e6 < size < 0.95e6
    out = subprocess.run(
        [sys.executable, "-c", _PEAK_SCRIPT, str(tmp_path / "bomb.png")],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split(maxsplit=2)
    assert out[0] == "refused", out
    assert int(out[1]) < 20, f"refusing the bomb raised the peak memory by {out[1]} MB"
    assert "30000x30000" in out[2]


def _encoded(kind: str, grey: np.ndarray) -> bytes:
    if kind == "jpeg":
        return _left()
    if kind == "progressive":
        return _progressive(_left())
    ext, arr = {"png16": (".png", 257), "tiff16": (".tiff", 257), "bmp": (".bmp", 1), "pgm": (".pgm", 1)}[
        kind
    ]
    return cv2.imencode(ext, grey.astype(np.uint16) * arr if arr > 1 else grey)[1].tobytes()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    kind=st.sampled_from(["jpeg", "progressive", "png16", "tiff16", "bmp", "pgm"]),
    cut=st.floats(0.0, 1.0),
    flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), max_size=4),
)
def test_damaged_files_give_an_image_or_one_input_error(
    tmp_path: Path, kind: str, cut: float, flips: list[tuple[float, int]]
) -> None:
    """REAL left01.jpg in six encodings, cut and bit-flipped anywhere: an Image of the declared size or an
    InputError, never another exception."""
    grey = _decoded(_left())
    data = bytearray(_encoded(kind, grey))
    for where, xor in flips:
        i = min(int(where * len(data)), len(data) - 1)
        data[i] ^= xor
    data = data[: max(1, int(cut * len(data)))] if cut < 0.999 else data
    path = tmp_path / f"f.{kind}"
    path.write_bytes(bytes(data))
    try:
        img = read_image(path)
    except InputError:
        return
    hdr = read_header(path)
    assert (img.width, img.height) == hdr.size
