"""``lasertherm solve-pnp``: PAIRS.csv + camera YAML -> extrinsics YAML. Data: simulated (synthetic pairs of a
known transform with pixel noise, written to temporary files)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from lasertherm.calibration.pnp import project_pixels
from lasertherm.cli.main import main
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform
from lasertherm.io.camera_yaml import save_camera_yaml
from lasertherm.io.extrinsics_yaml import load_extrinsics

R_NOMINAL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
T_TRUE = RigidTransform(
    Rotation.from_euler("xyz", np.deg2rad([1.3, -0.9, 1.6])).as_matrix() @ R_NOMINAL,
    -(Rotation.from_euler("xyz", np.deg2rad([1.3, -0.9, 1.6])).as_matrix() @ R_NOMINAL)
    @ np.array([0.012, -0.007, 0.160]),
)

CAMERAS = {
    "plumb_bob": CameraModel(
        382,
        288,
        np.array([[300.0, 0, 190.7], [0, 300.0, 144.2], [0, 0, 1]]),
        "plumb_bob",
        np.array([-0.25, 0.1, 0.0008, -0.0006, 0.0]),
        "thermal",
    ),
    "equidistant": CameraModel(
        382,
        288,
        np.array([[200.0, 0, 190.0], [0, 200.0, 144.0], [0, 0, 1]]),
        "equidistant",
        np.array([0.05, -0.01, 0.002, 0.0]),
        "fisheye",
    ),
}


def write_pairs(
    path: Path, camera: CameraModel, with_z: bool, undistorted: bool = False, n: int = 30, seed: int = 0
) -> None:
    rng = np.random.default_rng(seed)
    x = rng.uniform(1.5, 4.0, n)
    y = rng.uniform(-0.5, 0.5, n) * x
    z = rng.uniform(-0.3, 0.3, n) if with_z else np.zeros(n)
    p = np.stack([x, y, z], axis=1)
    uv = project_pixels(camera, T_TRUE, p, undistorted) + rng.normal(0, 0.3, (n, 2))
    uv[0] += 40.0  # one wrong pair
    cols = "x,y,z,u,v" if with_z else "x,y,u,v"
    rows = [
        f"{a[0]:.6f},{a[1]:.6f},{a[2]:.6f},{b[0]:.4f},{b[1]:.4f}"
        if with_z
        else f"{a[0]:.6f},{a[1]:.6f},{b[0]:.4f},{b[1]:.4f}"
        for a, b in zip(p, uv, strict=True)
    ]
    path.write_text("# laser metres, pixels\n" + cols + "\n" + "\n".join(rows) + "\n")


@pytest.mark.parametrize("model", ["plumb_bob", "equidistant"])
@pytest.mark.parametrize("with_z", [False, True])
def test_solve_pnp_writes_extrinsics(
    tmp_path: Path, model: str, with_z: bool, capsys: pytest.CaptureFixture[str]
) -> None:
    cam = CAMERAS[model]
    save_camera_yaml(cam, tmp_path / "camera.yaml")
    write_pairs(tmp_path / "pairs.csv", cam, with_z)
    out = tmp_path / "extrinsics.yaml"
    rc = main(
        ["solve-pnp", str(tmp_path / "pairs.csv"), "--camera", str(tmp_path / "camera.yaml"), "-o", str(out)]
    )
    assert rc == 0
    T = load_extrinsics(out)
    assert np.degrees(T.rotation_angle_to(T_TRUE)) < 0.3
    assert T.translation_distance_to(T_TRUE) < 0.012
    data = yaml.safe_load(out.read_text())
    assert data["method"] == "pnp"
    assert data["residuals"]["n_inliers"] == 29
    assert data["residuals"]["inlier"][0] is False
    assert len(data["residuals"]["per_pair_px"]) == 30
    assert set(data["sigma"]) == {"rotation_deg_about_camera_xyz", "translation_mm_camera_xyz"}
    text = capsys.readouterr().out
    assert "outlier rows" in text and "static_transform_publisher" in text


def test_undistorted_flag(tmp_path: Path) -> None:
    cam = CAMERAS["plumb_bob"]
    save_camera_yaml(cam, tmp_path / "camera.yaml")
    write_pairs(tmp_path / "pairs.csv", cam, with_z=False, undistorted=True)
    out = tmp_path / "e.yaml"
    args = [
        "solve-pnp",
        str(tmp_path / "pairs.csv"),
        "--camera",
        str(tmp_path / "camera.yaml"),
        "-o",
        str(out),
    ]
    assert main([*args, "--undistorted"]) == 0
    T = load_extrinsics(out)
    assert np.degrees(T.rotation_angle_to(T_TRUE)) < 0.3
    assert yaml.safe_load(out.read_text())["pixels"] == "undistorted"


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("a,b,c\n1,2,3\n", "lacks column"),
        ("x,y,u,v\n1,2,3,oops\n", "not a number"),
        ("x,y,u,v\n", "no point pairs"),
        ("x,y,u,v\n2,0,190,150\n3,0,191,150\n", "at least"),
    ],
)
def test_bad_pairs_fail_in_one_line_without_output(
    tmp_path: Path, content: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    save_camera_yaml(CAMERAS["plumb_bob"], tmp_path / "camera.yaml")
    (tmp_path / "pairs.csv").write_text(content)
    out = tmp_path / "e.yaml"
    rc = main(
        ["solve-pnp", str(tmp_path / "pairs.csv"), "--camera", str(tmp_path / "camera.yaml"), "-o", str(out)]
    )
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not out.exists()
