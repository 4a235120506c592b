"""Target geometry and target YAML (synthetic data)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lasertherm.calibration.target import Target, default_target, turned_right_triangles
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
    e = t.plate_edges(0)
    assert e.shape == (3, 2, 3)
    assert np.allclose(e[1, 0], t.plates[0][1])
    assert np.allclose(e[2, 1], t.plates[0][0])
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
        ("name: x\n", "lacks 'plates:'"),
        ("triangles: [[[0, 0, 0], [1, 0, 0]]]\n", "shape"),
        ("triangles: [[[0, 0, 0], [1, 0, 0], [2, 0, 0]]]\n", "degenerate"),
        ("triangles: [[[0, 0, 0], [100, 0, 0], [0, 100, 0]]]\n", "metres"),
        ("triangles: [[[0, 0, 0], [a, 0, 0], [0, 1, 0]]]\n", "lists of \\[x, y, z\\] vertices"),
    ],
)
def test_bad_target_files(tmp_path: Path, text: str, match: str) -> None:
    (tmp_path / "t.yaml").write_text(text)
    with pytest.raises(InputError, match=match):
        load_target(tmp_path / "t.yaml")


def test_any_geometry_is_accepted() -> None:
    tri = np.array([[[0, 0, 0], [0.3, 0, 0], [0, 0.3, 0.1]]])
    assert Target(tri).n_triangles == 1


def _shuffled(t: Target, rng: np.random.Generator) -> list[np.ndarray]:
    plates = [p[rng.permutation(p.shape[0])] for p in t.plates]
    return [plates[i] for i in rng.permutation(len(plates))]


@pytest.mark.parametrize(
    "target",
    [
        default_target(),
        default_target(135.0, gap=0.02),
        turned_right_triangles(),
        turned_right_triangles(160.0, gap=0.015, widths=(0.5, 0.35)),
    ],
    ids=["diamond", "diamond-slit", "turned", "turned-asym-gap"],
)
def test_any_vertex_and_plate_order_gives_the_identical_target(target: Target) -> None:
    """The geometry (opening angle, normals out of the concave side, hinge, plate order) never depends on
    how the file lists the plates: every shuffle gives the same Target, bit for bit."""
    rng = np.random.default_rng(0)
    for _ in range(12):
        again = Target(_shuffled(target, rng))
        assert all(np.array_equal(a, b) for a, b in zip(again.plates, target.plates, strict=True))
        assert np.array_equal(again.normals(), target.normals())
    # the winding that gave 30° instead of 150° before: reversing one plate changes nothing
    rev = Target([target.plates[0][::-1], target.plates[1]])
    assert rev.opening_angle() == pytest.approx(target.opening_angle(), abs=1e-12)
    # normals point into the V's opening (towards each other's plate)
    n = target.normals()
    c = [p.mean(axis=0) for p in target.plates]
    assert n[0] @ (c[1] - c[0]) > 0 and n[1] @ (c[0] - c[1]) > 0


def test_plates_as_convex_polygons_and_yaml_forms(tmp_path: Path) -> None:
    """A trapezoid and a triangle with a cut corner as `plates:`; written back as `plates:`."""
    a = np.deg2rad(75.0)
    d0, d1 = np.array([np.cos(a), np.sin(a), 0.0]), np.array([np.cos(a), -np.sin(a), 0.0])
    z = np.array([0.0, 0.0, 1.0])
    trapezoid = [0.01 * d0, 0.5 * d0 + 0.15 * z, 0.5 * d0 + 0.55 * z, 0.01 * d0 + 0.8 * z]
    cut = [0.01 * d1, 0.45 * d1 + 0.35 * z, 0.45 * d1 + 0.45 * z, 0.01 * d1 + 0.8 * z]
    t = Target([trapezoid, cut])
    assert [p.shape[0] for p in t.plates] == [4, 4]
    assert np.rad2deg(t.opening_angle()) == pytest.approx(150.0)
    assert t.n_triangles == 4 and set(t.triangle_plate.tolist()) == {0, 1}
    assert t.outer_edges(0).shape == (3, 2, 3)
    assert t.plate_gap(0) == pytest.approx(0.01)
    save_target(t, tmp_path / "p.yaml")
    assert "plates:" in (tmp_path / "p.yaml").read_text()
    back = load_target(tmp_path / "p.yaml")
    assert all(np.array_equal(x, y) for x, y in zip(back.plates, t.plates, strict=True))


def test_measured_vertices_off_plane_are_warned_and_impossible_plates_refused() -> None:
    tri = [np.array(p) for p in default_target().plates]
    square = np.array([[0, 0, 0], [0.4, 0, 0], [0.4, 0.4, 0], [0, 0.4, 0.0]])
    warped = square.copy()
    warped[2, 2] = 0.0015  # 1.5 mm: each vertex 0.375 mm off the best-fit plane
    t = Target([warped, tri[1]])
    assert t.warnings and "mm off the plate's plane" in t.warnings[0]
    too = square.copy()
    too[2, 2] = 0.02
    with pytest.raises(InputError, match="not flat"):
        Target([too, tri[1]])
    with pytest.raises(InputError, match="not convex"):
        Target([np.array([[0, 0, 0], [0.4, 0, 0], [0.1, 0.1, 0], [0, 0.4, 0.0]]), tri[1]])
    with pytest.raises(InputError, match=r"millimetres.*divide"):
        Target([p * 1000 for p in tri])
