"""Channel maps: the pinned YAML format, the unit table, and errors naming file and key."""

from __future__ import annotations

import math

import pytest

from frictionlab.channels import UNITS, ChannelSpec, load_channel_map
from frictionlab.config import ConfigError

PINNED = """\
channels:                     # canonical name -> source channel
  vx:    {source: VehSpd, unit: km/h}
  ay:    {source: AccLat, unit: g}
  r:     {source: YawRate, unit: deg/s}
  delta: {source: SteerWhlAng, unit: deg, scale: 0.0625}   # 16:1 steering ratio
  omega_rl: {source: WhlSpdRL, unit: rpm}
rate: 100                     # Hz, the common time base
"""


def _map(tmp_path, text):
    p = tmp_path / "map.yaml"
    p.write_text(text)
    return p


def test_the_pinned_example_loads_and_converts(tmp_path):
    m = load_channel_map(_map(tmp_path, PINNED))
    assert m.rate == 100.0
    assert list(m.channels) == ["vx", "ay", "r", "delta", "omega_rl"]  # canonical order
    assert m.sources()["vx"] == "VehSpd"
    assert m.channels["vx"].convert(36.0) == pytest.approx(10.0)
    assert m.channels["ay"].convert(1.0) == pytest.approx(9.80665)
    assert m.channels["r"].convert(180.0) == pytest.approx(math.pi)
    assert m.channels["delta"].convert(160.0) == pytest.approx(math.radians(10.0))
    assert m.channels["omega_rl"].convert(60.0) == pytest.approx(2 * math.pi)


def test_the_packaged_maps_load():
    ex = load_channel_map("example")
    assert ex.channels["delta_dot"].steering_ratio == 16.0
    assert ex.channels["delta"].gain == pytest.approx(math.radians(1.0) / 16.0)
    assert load_channel_map("stanford_20140222").channels["vy_ref"].source == "vy_ref"


@pytest.mark.parametrize("unit", ["m/s", "km/h", "m/s^2", "g", "rad", "deg", "rad/s", "deg/s",
                                  "rpm", "N*m", "Nm"])
def test_required_units_are_in_the_table(unit):
    assert unit in UNITS


def test_scale_offset_and_ratio():
    s = ChannelSpec("delta_dot", "SWR", "deg/s", scale=2.0, offset=0.1, steering_ratio=20.0)
    assert s.convert(10.0) == pytest.approx(math.radians(10.0) * 2.0 / 20.0 + 0.1)


@pytest.mark.parametrize(("text", "key", "match"), [
    ("channels:\n  vx: {source: V, unit: furlong/fortnight}\n", "channels.vx.unit",
     "unknown unit 'furlong/fortnight'"),
    ("channels:\n  vx: {source: V, unit: deg}\n", "channels.vx.unit",
     "measures angle, but 'vx' measures speed"),
    ("channels:\n  vx: {unit: km/h}\n", "channels.vx.source", "source"),
    ("channels:\n  velocity: {source: V}\n", "channels.velocity", "unknown canonical column"),
    ("channels:\n  vx: {source: V, scale: 0}\n", "channels.vx.scale", "0"),
    ("channels:\n  vx: {source: V, scale: .nan}\n", "channels.vx.scale", "finite"),
    ("channels:\n  ay: {source: A, steering_ratio: 16}\n", "channels.ay.steering_ratio",
     "only for delta"),
    ("channels:\n  vx: {source: V, gain: 2}\n", "channels.vx.gain", "unknown key"),
    ("channels:\n  vx: {source: V}\nrate: -1\n", "rate", ">= 10"),
    ("channels: {}\n", "channels", "non-empty"),
    ("channels:\n  vx: {source: V}\nsample_rate: 100\n", "sample_rate", "unknown key"),
])
def test_errors_name_the_file_and_key(tmp_path, text, key, match):
    p = _map(tmp_path, text)
    with pytest.raises(ConfigError, match=match) as info:
        load_channel_map(p)
    assert info.value.key == key
    assert str(p) in str(info.value)


def test_yaml_is_loaded_safely(tmp_path):
    p = _map(tmp_path, "channels: !!python/object/apply:os.system ['echo pwned']\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_channel_map(p)


def test_missing_map_file(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_channel_map(tmp_path / "nope.yaml")
