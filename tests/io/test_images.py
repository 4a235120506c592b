"""Image folders / globs as frame sources.

Data: SIMULATED — small synthetic images written to a temporary folder with OpenCV (8-/16-bit PNG, JPEG,
TIFF); plus the REAL OpenCV sample folder (shared/data/opencv-chessboard-left) for ordering and decoding.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from lasertherm.errors import InputError
from lasertherm.io.images import is_image_source, iter_images, list_image_files, read_image
from realdata import real_data


def _write_set(folder: Path) -> dict[str, np.ndarray]:
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    data = {
        "img2.png": rng.integers(0, 256, (12, 16), dtype=np.uint8),
        "img10.png": rng.integers(0, 65536, (12, 16), dtype=np.uint16),
        "img1.tiff": rng.integers(0, 65536, (12, 16), dtype=np.uint16),
        "colour.png": rng.integers(0, 256, (12, 16, 3), dtype=np.uint8),
    }
    for name, arr in data.items():
        assert cv2.imwrite(str(folder / name), arr)
    cv2.imwrite(str(folder / "photo.jpg"), np.full((12, 16), 128, np.uint8))
    (folder / "notes.txt").write_text("not an image")
    return data


def test_folder_sorted_naturally_and_decoded_unchanged(tmp_path: Path) -> None:
    data = _write_set(tmp_path / "f")
    names = [p.name for p in list_image_files(tmp_path / "f")]
    assert names == ["colour.png", "img1.tiff", "img2.png", "img10.png", "photo.jpg"]
    images = dict(iter_images(tmp_path / "f"))
    assert images["img10.png"].encoding == "mono16"
    np.testing.assert_array_equal(images["img10.png"].pixels, data["img10.png"])
    np.testing.assert_array_equal(images["img1.tiff"].pixels, data["img1.tiff"])
    assert images["img2.png"].encoding == "mono8"
    assert images["colour.png"].encoding == "bgr8"
    np.testing.assert_array_equal(images["colour.png"].pixels, data["colour.png"])
    assert images["photo.jpg"].pixels.dtype == np.uint8
    assert [im.stamp_ns for im in images.values()] == [0, 1, 2, 3, 4]


def test_glob_and_single_file(tmp_path: Path) -> None:
    _write_set(tmp_path / "f")
    assert [p.name for p in list_image_files(str(tmp_path / "f" / "img*.png"))] == ["img2.png", "img10.png"]
    assert len(list_image_files(tmp_path / "f" / "img1.tiff")) == 1
    assert is_image_source(str(tmp_path / "f" / "*.png"))
    assert is_image_source(tmp_path / "f")


def test_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        list_image_files(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no image files"):
        list_image_files(tmp_path / "empty")
    with pytest.raises(InputError, match="no image files"):
        list_image_files(str(tmp_path / "empty" / "*.png"))
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG garbage")
    with pytest.raises(InputError, match="cannot decode"):
        read_image(bad)
    (tmp_path / "x.txt").write_text("x")
    with pytest.raises(InputError, match="not an image file"):
        list_image_files(tmp_path / "x.txt")


def test_real_opencv_folder() -> None:
    files = list_image_files(real_data("opencv-chessboard-left"))
    assert [p.name for p in files][:2] == ["left01.jpg", "left02.jpg"]
    assert len(files) == 13
    img = read_image(files[0])
    assert (img.width, img.height) == (640, 480)
