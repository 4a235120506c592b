"""Sensor types and thermal decoding (synthetic data)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lasertherm.errors import EncodingError, InputError
from lasertherm.sensors import LaserScan, ThermalEncoding, ThermalFrame, decode_thermal


def test_scan_geometry_follows_rep103() -> None:
    scan = LaserScan(0, -np.pi / 2, np.pi / 2, np.array([1.0, 2.0, 3.0]), range_min=0.1, range_max=10)
    p = scan.points()
    # beam 0 at -90 deg: to the right (-y); beam 1 straight ahead; beam 2 to the left (+y)
    assert np.allclose(p, [[0, -1, 0], [2, 0, 0], [0, 3, 0]], atol=1e-12)


def test_rep117_validity() -> None:
    r = np.array([np.nan, np.inf, -np.inf, 0.05, 0.2, 29.99, 30.0, 31.0])
    scan = LaserScan(5, 0.0, 0.01, r, range_min=0.1, range_max=30.0)
    # range_max itself: no return (how many drivers and simulators write it)
    assert scan.valid.tolist() == [False, False, False, False, True, True, False, False]
    assert np.isnan(scan.points()[0]).all()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"ranges": np.zeros(0)}, "no beams"),
        ({"angle_increment": 0.0}, "zero"),
        ({"intensities": np.zeros(3)}, "intensities"),
        ({"stamp_ns": 1.5}, "integer nanoseconds"),
        ({"range_min": 5.0, "range_max": 1.0}, "range limits"),
        ({"angle_increment": 0.1, "ranges": np.ones(100)}, "360"),
    ],
)
def test_invalid_scans(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {
        "stamp_ns": 0,
        "angle_min": 0.0,
        "angle_increment": 0.01,
        "ranges": np.ones(10),
    }
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        LaserScan(**args)  # type: ignore[arg-type]


@settings(max_examples=50, deadline=None)
@given(st.floats(-50.0, 500.0, allow_nan=False))
def test_optris_mono16_round_trip(t: float) -> None:
    enc = ThermalEncoding()
    raw = enc.encode(np.array([t]))
    assert abs(float(enc.decode(raw)[0]) - t) <= 0.05 + 1e-4


def test_decoding_presets_and_encodings() -> None:
    assert decode_thermal(np.array([[1250]], np.uint16), "mono16")[0, 0] == pytest.approx(25.0)
    lep = ThermalEncoding.parse("lepton-centikelvin")
    assert decode_thermal(np.array([[29815]], np.uint16), "16UC1", lep)[0, 0] == pytest.approx(25.0, abs=1e-4)
    assert ThermalEncoding.parse("0.04,-273.15").scale == 0.04
    assert decode_thermal(np.array([[21.5]], np.float32), "32FC1")[0, 0] == np.float32(21.5)
    assert decode_thermal(np.array([[1]], np.uint16), "mono16").dtype == np.float32
    with pytest.raises(EncodingError, match="no temperature"):
        decode_thermal(np.zeros((2, 2), np.uint8), "bgr8")
    with pytest.raises(EncodingError, match="unknown thermal encoding"):
        ThermalEncoding.parse("kelvin-ish")


def test_thermal_frame_validation() -> None:
    f = ThermalFrame(3, np.zeros((288, 382)))
    assert f.temperature_c.dtype == np.float32
    assert (f.width, f.height) == (382, 288)
    with pytest.raises(InputError, match="2-D"):
        ThermalFrame(0, np.zeros(5))


def test_solid_echo_is_the_farthest_whatever_the_order() -> None:
    """A beam's echoes listed by range or by strength (drivers do both), padded with NaN, 0 or range_max:
    the solid surface is the farthest valid echo."""
    from lasertherm.sensors import MultiEchoScan

    by_range = np.array([[0.8, 2.5, np.nan], [1.1, 1.9, 3.0], [4.0, np.nan, np.nan], [0.0, 30.0, np.nan]])
    by_strength = np.array([[2.5, 0.8, 0.0], [3.0, 1.1, 1.9], [np.nan, 4.0, 30.0], [30.0, np.nan, 0.0]])
    for r in (by_range, by_strength):
        scan = MultiEchoScan(0, -0.1, 0.05, r, np.zeros((4, 0)), range_min=0.05, range_max=30.0)
        solid = scan.solid_echo()
        assert solid.ranges.tolist() == [2.5, 3.0, 4.0, np.inf]


def test_adopted_frame_takes_the_array_over_and_copies_anything_else() -> None:
    t = np.arange(12, dtype=np.float32).reshape(3, 4).copy()  # (a reshape is a view of the arange)
    f = ThermalFrame.adopt(5, t, "cam")
    assert f.temperature_c is t and not t.flags.writeable  # no copy, and now read-only
    assert (f.stamp_ns, f.frame_id, f.width, f.height) == (5, "cam", 4, 3)
    assert np.array_equal(f.temperature_c, ThermalFrame(5, np.arange(12).reshape(3, 4)).temperature_c)
    base = np.zeros((4, 6), dtype=np.float32)
    for other in (base[:, ::2], base[1:3], np.zeros((3, 4)), base.T):  # a view, float64, Fortran order
        g = ThermalFrame.adopt(1, other)
        assert g.temperature_c is not other and g.temperature_c.flags.c_contiguous
        assert g.temperature_c.dtype == np.float32 and not g.temperature_c.flags.writeable
    with pytest.raises(InputError, match="2-D"):
        ThermalFrame.adopt(0, np.zeros(5, dtype=np.float32))


def test_deferred_frame_decodes_when_read_or_takes_what_was_decoded_elsewhere() -> None:
    from lasertherm.sensors import set_decoded, undecoded

    rng = np.random.default_rng(3)
    raw = rng.integers(0, 65535, size=(6, 5), dtype=np.uint16)
    enc = ThermalEncoding.parse("lepton-centikelvin")
    f = ThermalFrame.deferred(7, raw, enc, "cam")
    assert "temperature_c" not in f.__dict__ and undecoded(f) is not None  # nothing decoded yet
    assert (f.stamp_ns, f.frame_id) == (7, "cam")
    assert f.temperature_c.tobytes() == enc.decode(raw).tobytes()  # read: decoded here
    assert undecoded(f) is None and not f.temperature_c.flags.writeable
    assert (f.width, f.height) == (5, 6)
    g = ThermalFrame.deferred(8, raw, enc)
    elsewhere = enc.decode(raw)
    set_decoded(g, elsewhere)
    assert g.temperature_c is elsewhere and undecoded(g) is None  # taken over, not decoded again
    set_decoded(g, np.zeros((6, 5), np.float32))  # decoded already: keeps its own
    assert g.temperature_c is elsewhere
    h = ThermalFrame.deferred(9, raw, enc)
    with pytest.raises(ValueError, match="do not fit"):
        set_decoded(h, np.zeros((5, 6), np.float32))
    assert undecoded(ThermalFrame(1, np.zeros((2, 2)))) is None  # an ordinary frame
    with pytest.raises(InputError, match="uint16"):
        ThermalFrame.deferred(0, raw.astype(np.int32), enc)
