"""Target geometry and target YAML (synthetic data)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lasertherm.calibration.target import Target, default_target
from lasertherm.errors import InputError
from lasertherm.io.target_yaml import load_target, save_target


@pytest.mark.parametrize("angle", [150.0, 120.0, 165.0, 60.0])
def test_default_target_opening_angle_and_normals(angle: float) -> None:
    t = default_target(hinge_angle_deg=angle)
    assert t.n_triangles == 2
    assert np.rad2deg(t.opening_angle()) == pytest.approx(angle)
    # normals point towards +x (out of the concave side, towards the sensors)
    assert (t.normals()[:, 0] > 0).all()
    # all vertices lie on their planes
    d = t.plane_offsets()
    for k in range(2):
        assert np.allclose(t.triangles[k] @ t.normals()[k], d[k])


def test_edges_and_vertices() -> None:
    t = default_target(height=0.8, width=0.5, gap=0.02)
    e = t.edges()
    assert e.shape == (2, 3, 2, 3)
    assert np.allclose(e[0, 1, 0], t.triangles[0, 1])
    assert np.allclose(e[0, 2, 1], t.triangles[0, 0])
    assert t.vertices().shape == (6, 3)
    assert t.size() > 0.8


def test_yaml_round_trip(tmp_path: Path) -> None:
    t = default_target(hinge_angle_deg=140.0, height=0.6)
    save_target(t, tmp_path / "t.yaml")
    back = load_target(tmp_path / "t.yaml")
    assert np.array_equal(back.triangles, t.triangles)
    assert back.name == t.name


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("name: x\n", "lacks 'triangles:'"),
        ("triangles: [[[0, 0, 0], [1, 0, 0]]]\n", "shape"),
        ("triangles: [[[0, 0, 0], [1, 0, 0], [2, 0, 0]]]\n", "degenerate"),
        ("triangles: [[[0, 0, 0], [100, 0, 0], [0, 100, 0]]]\n", "metres"),
        ("triangles: [[[0, 0, 0], [a, 0, 0], [0, 1, 0]]]\n", "lists of three"),
    ],
)
def test_bad_target_files(tmp_path: Path, text: str, match: str) -> None:
    (tmp_path / "t.yaml").write_text(text)
    with pytest.raises(InputError, match=match):
        load_target(tmp_path / "t.yaml")


def test_any_geometry_is_accepted() -> None:
    tri = np.array([[[0, 0, 0], [0.3, 0, 0], [0, 0.3, 0.1]]])
    assert Target(tri).n_triangles == 1
