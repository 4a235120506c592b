"""Property tests: camera, target and extrinsics YAML files with missing keys, wrong types, integers where
floats are expected, broken YAML and unsafe tags. Loading either works (and integers mean the same as the
floats) or raises the documented LaserthermError (InputError / CameraModelError) — never another exception.
Simulated files (written here)."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st
from robust_common import PROPERTY, all_finite, assert_one_line, camera

from lasertherm.calibration.target import default_target, target_from_dict
from lasertherm.errors import LaserthermError
from lasertherm.io.camera_yaml import camera_from_dict, camera_to_dict, load_camera_yaml
from lasertherm.io.target_yaml import load_target

BAD_VALUES: list[Any] = [
    None,
    "",
    "abc",
    "1.5",
    True,
    [],
    {},
    [[1, 2], [3]],
    math.nan,
    math.inf,
    -math.inf,
    -1,
    0,
    10**400,
    1e308,
    {"rows": 3, "cols": 3, "data": "x"},
    {"data": [1, 2, 3]},
    [1.0] * 9,
    [[1.0, 0.0, 0.0]] * 3,
]


def _paths(d: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path of a nested mapping/list structure."""
    out: list[tuple[Any, ...]] = []
    if isinstance(d, dict):
        for k, v in d.items():
            out.append((*prefix, k))
            out.extend(_paths(v, (*prefix, k)))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out.append((*prefix, i))
            out.extend(_paths(v, (*prefix, i)))
    return out


def _mutate(d: Any, path: tuple[Any, ...], op: str, value: Any) -> Any:
    d = copy.deepcopy(d)
    parent = d
    for k in path[:-1]:
        parent = parent[k]
    key = path[-1]
    if op == "delete":
        del parent[key]
    else:
        parent[key] = value
    return d


def _write(tmp: Path, data: Any) -> Path:
    p = tmp / "file.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return p


def _intify(d: Any) -> Any:
    """Floats with an integral value become ints (as a user typing ``fx: 420`` gets)."""
    if isinstance(d, dict):
        return {k: _intify(v) for k, v in d.items()}
    if isinstance(d, list):
        return [_intify(v) for v in d]
    if isinstance(d, float) and d.is_integer():
        return int(d)
    return d


CAMERA_DICT = camera_to_dict(camera())
CAMERA_PATHS = _paths(CAMERA_DICT)


@PROPERTY
@given(
    st.lists(
        st.tuples(
            st.sampled_from(CAMERA_PATHS), st.sampled_from(["delete", "set"]), st.sampled_from(BAD_VALUES)
        ),
        min_size=1,
        max_size=3,
    )
)
def test_camera_yaml_mutations(tmp_path_factory: pytest.TempPathFactory, muts: list[Any]) -> None:
    d: Any = CAMERA_DICT
    for path, op, value in muts:
        try:
            d = _mutate(d, path, op, value)
        except (KeyError, IndexError, TypeError):
            continue  # the path no longer exists after an earlier mutation
    p = _write(tmp_path_factory.mktemp("cam"), d)
    try:
        cam = load_camera_yaml(p)
    except LaserthermError as err:
        assert_one_line(err)
        return
    assert all_finite(cam.K, cam.D, cam.R_rect, cam.P)
    assert cam.width > 0 and cam.height > 0


def test_camera_yaml_integers_mean_the_same_as_floats(tmp_path: Path) -> None:
    d = copy.deepcopy(CAMERA_DICT)
    d["camera_matrix"]["data"] = [420, 0, 190, 0, 419, 143, 0, 0, 1]
    d["distortion_coefficients"]["data"] = [0, 0, 0, 0, 0]
    as_int = load_camera_yaml(_write(tmp_path, _intify(d)))
    d["camera_matrix"]["data"] = [float(v) for v in d["camera_matrix"]["data"]]
    d["distortion_coefficients"]["data"] = [0.0] * 5
    (tmp_path / "f").mkdir()
    as_float = load_camera_yaml(_write(tmp_path / "f", d))
    assert np.array_equal(as_int.K, as_float.K)
    assert as_int.K.dtype == np.float64
    assert np.array_equal(as_int.D, as_float.D)
    d["image_width"] = 382.0  # a float that is an integer is accepted as the integer
    assert load_camera_yaml(_write(tmp_path, d)).width == 382


@pytest.mark.parametrize(
    "text",
    [
        "",
        "[1, 2, 3]\n",
        "just a string\n",
        "image_width: [\n",
        "a: 1\n\tb: 2\n",
        "!!python/object/apply:os.system ['echo pwned']\n",
        "camera_matrix: !!python/object/apply:builtins.eval ['1+1']\n",
        "image_width: 1\nimage_width: 2\n",
    ],
)
def test_broken_and_unsafe_yaml_text(tmp_path: Path, text: str) -> None:
    p = tmp_path / "x.yaml"
    p.write_text(text, encoding="utf-8")
    for load in (load_camera_yaml, load_target):
        with pytest.raises(LaserthermError):
            load(p)


def test_non_utf8_and_missing_files(tmp_path: Path) -> None:
    p = tmp_path / "latin1.yaml"
    p.write_bytes("camera_name: K\xe4mera\n".encode("latin-1"))
    with pytest.raises(LaserthermError):
        load_camera_yaml(p)
    with pytest.raises(LaserthermError, match="does not exist"):
        load_camera_yaml(tmp_path / "none.yaml")
    with pytest.raises(LaserthermError, match="is a folder; give a file"):
        load_camera_yaml(tmp_path)  # a folder


TARGET_DICT = default_target().to_dict()
TARGET_PATHS = _paths(TARGET_DICT)


@PROPERTY
@given(
    st.lists(
        st.tuples(
            st.sampled_from(TARGET_PATHS), st.sampled_from(["delete", "set"]), st.sampled_from(BAD_VALUES)
        ),
        min_size=1,
        max_size=3,
    )
)
def test_target_yaml_mutations(tmp_path_factory: pytest.TempPathFactory, muts: list[Any]) -> None:
    d: Any = TARGET_DICT
    for path, op, value in muts:
        try:
            d = _mutate(d, path, op, value)
        except (KeyError, IndexError, TypeError):
            continue
    p = _write(tmp_path_factory.mktemp("tgt"), d)
    try:
        t = load_target(p)
    except LaserthermError as err:
        assert_one_line(err)
        return
    assert all_finite(t.triangles, t.normals(), t.temperature_c)


def test_target_yaml_integers(tmp_path: Path) -> None:
    d = {"name": "square", "temperature_c": 45, "triangles": [[[0, 0, 0], [1, 0, 0], [0, 1, 0]]]}
    t = load_target(_write(tmp_path, d))
    assert t.triangles.dtype == np.float64
    assert t.temperature_c == 45.0


def _extrinsics_module() -> Any:
    import lasertherm.io.extrinsics_yaml

    return lasertherm.io.extrinsics_yaml


def _extrinsics_dict() -> dict[str, Any]:
    from robust_common import T_camera_laser

    return {"T_camera_laser": T_camera_laser().matrix.tolist(), "method": "target"}


def test_extrinsics_yaml_mutations(tmp_path: Path) -> None:
    mod = _extrinsics_module()
    good = _extrinsics_dict()
    T = mod.load_extrinsics(_write(tmp_path, good))
    assert np.allclose(T.matrix, np.asarray(good["T_camera_laser"]), atol=1e-12)
    ints = {"T_camera_laser": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}
    assert np.array_equal(mod.load_extrinsics(_write(tmp_path, ints)).matrix, np.eye(4))
    bad: list[Any] = [
        {},
        {"T_camera_laser": None},
        {"T_camera_laser": "identity"},
        {"T_camera_laser": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]},
        {"T_camera_laser": [1.0] * 16},
        {"T_camera_laser": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]},  # not a rotation
        {"T_camera_laser": [[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]},  # a reflection
        {"T_camera_laser": [[1, 0, 0, math.nan], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]},
        {"T_camera_laser": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]},  # last row
        {"T_camera_laser": [["a", 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]},
    ]
    for i, d in enumerate(bad):
        sub = tmp_path / f"b{i}"
        sub.mkdir()
        with pytest.raises(LaserthermError):
            mod.load_extrinsics(_write(sub, d))


def test_extrinsics_every_single_mutation() -> None:
    mod = _extrinsics_module()
    base = _extrinsics_dict()
    failures = []
    for path in _paths(base):
        for op, value in [("delete", None), *(("set", v) for v in BAD_VALUES)]:
            try:
                mod.extrinsics_from_dict(_mutate(base, path, op, value), "m.yaml")
            except LaserthermError as err:
                assert_one_line(err)
            except Exception as err:  # collect every undocumented exception
                failures.append(f"{path} {op} {str(value)[:20]}: {type(err).__name__}: {err}")
    assert not failures, "\n".join(failures[:20])


@pytest.mark.parametrize(("what", "base"), [("camera", CAMERA_DICT), ("target", TARGET_DICT)])
def test_every_single_mutation(what: str, base: dict[str, Any]) -> None:
    """Exhaustive: every key deleted, every value replaced by every bad value (the parsed mapping, as
    yaml.safe_load returns it, goes to the same function the file loaders call)."""
    load = camera_from_dict if what == "camera" else target_from_dict
    failures = []
    for path in _paths(base):
        for op, value in [("delete", None), *(("set", v) for v in BAD_VALUES)]:
            d = _mutate(base, path, op, value)
            try:
                load(d, "m.yaml")
            except LaserthermError as err:
                assert_one_line(err)
            except Exception as err:  # collect every undocumented exception
                failures.append(f"{path} {op} {str(value)[:20]}: {type(err).__name__}: {err}")
    assert not failures, "\n".join(failures[:20])
