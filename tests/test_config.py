"""Tests of the configuration layer (frictionlab.config) and the shipped YAML files."""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import re
import types
from pathlib import Path
from typing import Any

import pytest
import yaml

from frictionlab.config import (
    ConfigError,
    available_configs,
    default_gains_path,
    default_vehicle_path,
    dump_dataclass,
    load_dataclass,
    load_gains,
    load_vehicle,
    resolve_config,
    save_yaml,
)
from frictionlab.models.parameters import (
    GRAVITY,
    LongitudinalParameters,
    ObserverGains,
    StiffnessPoint,
    VehicleParameters,
)

# ----------------------------------------------------------------------------- helpers


def _vehicle_dict() -> dict[str, Any]:
    """The shipped Jaguar file as plain data (independent of dump_dataclass)."""
    return yaml.safe_load(default_vehicle_path().read_text(encoding="utf-8"))


def _gains_dict() -> dict[str, Any]:
    return yaml.safe_load(default_gains_path().read_text(encoding="utf-8"))


def _write(tmp_path: Path, name: str, data: Any) -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False),
                    encoding="utf-8")
    return path


def _prefix(path: Path, key: str | None) -> str:
    """Regex for the start of a ConfigError message naming ``path`` and ``key``."""
    where = f"{path}: key '{key}': " if key else f"{path}: "
    return "^" + re.escape(where)


def _set(data: dict[str, Any], dotted: str, value: Any) -> None:
    *parents, last = dotted.split(".")
    for p in parents:
        data = data[p]
    data[last] = value


def _delete(data: dict[str, Any], dotted: str) -> None:
    *parents, last = dotted.split(".")
    for p in parents:
        data = data[p]
    del data[last]


# ------------------------------------------------------------------- shipped files


def test_jaguar_has_table1_values() -> None:
    v = load_vehicle(default_vehicle_path())
    assert isinstance(v, VehicleParameters)
    assert (v.mass, v.yaw_inertia, v.a, v.b, v.track) == (2050.0, 3344.0, 1.432, 1.472, 1.52)
    assert (v.tire.cp, v.tire.l) == (1.65e6, 0.1)
    assert (v.steering.J_eff, v.steering.b_eff, v.steering.k) == (4.0, 88.0, 362.0)
    assert v.drive == "rear"
    assert all(isinstance(x, float) for x in (v.mass, v.tire.cp, v.steering.J_eff))


def test_jaguar_assumed_values() -> None:
    v = load_vehicle()
    assert v.wheel_radius == pytest.approx(0.335)
    assert v.wheel_radius < 17 * 0.0254 / 2 + 0.255 * 0.5  # below the unloaded radius
    assert v.cg_height == pytest.approx(0.55)
    assert v.longitudinal.drag_area == pytest.approx(0.31 * 2.2, abs=0.01)
    assert v.longitudinal.rolling_resistance == pytest.approx(0.012)
    assert v.longitudinal.air_density == pytest.approx(1.2)
    assert v.steering.coulomb_friction == pytest.approx(2.0)


def test_jaguar_has_table2_stiffness_map() -> None:
    smap = load_vehicle().longitudinal.stiffness_map
    assert isinstance(smap, tuple)
    assert smap == (StiffnessPoint(mu=0.175, K=1.8e4), StiffnessPoint(mu=0.375, K=6.6e4),
                    StiffnessPoint(mu=0.925, K=16.0e4))


def test_derived_loads_and_saturation_angles() -> None:
    v = load_vehicle()
    assert v.Fz_front == pytest.approx(2050 * GRAVITY * 1.472 / (2 * 2.904), rel=1e-12)
    assert v.Fz_rear == pytest.approx(2050 * GRAVITY * 1.432 / (2 * 2.904), rel=1e-12)
    assert 2 * (v.Fz_front + v.Fz_rear) == pytest.approx(2050 * GRAVITY)
    # Paper fact (Sec. 2 / Eq. 23): 24.9 deg front, 24.3 deg rear at mu = 1.
    assert math.degrees(v.slip_angle_at_saturation(1.0)) == pytest.approx(24.9, abs=0.05)
    assert math.degrees(v.slip_angle_at_saturation(1.0, "rear")) == pytest.approx(24.3,
                                                                                  abs=0.05)


def test_paper_gains() -> None:
    g = load_gains(default_gains_path())
    assert isinstance(g, ObserverGains)
    assert (g.p1, g.k1, g.k2, g.k3, g.k4) == (52.4, 2.5e-9, 2.8e-6, 1.8e-8, 1.9e-4)
    assert g.l1_form == "plain"
    assert g.metrics is None and g.design is None


def test_test_truth_differs_from_table1() -> None:
    jag = load_vehicle("jaguar_s_type")
    truth = load_vehicle("test_truth")
    assert (truth.tire.cp, truth.tire.l) == (1.25e6, 0.085)
    assert (truth.steering.J_eff, truth.steering.b_eff, truth.steering.k,
            truth.steering.coulomb_friction) == (3.2, 70.0, 300.0, 1.5)
    assert [p.mu for p in truth.longitudinal.stiffness_map] == \
        [p.mu for p in jag.longitudinal.stiffness_map]
    for pt, pj in zip(truth.longitudinal.stiffness_map, jag.longitudinal.stiffness_map,
                      strict=True):
        assert pt.K == pytest.approx(0.9 * pj.K, rel=1e-12)
    same = ("mass", "yaw_inertia", "a", "b", "track", "wheel_radius", "drive", "cg_height")
    assert all(getattr(truth, k) == getattr(jag, k) for k in same)
    assert dataclasses.replace(truth.longitudinal, stiffness_map=()) == \
        dataclasses.replace(jag.longitudinal, stiffness_map=())


def test_packaged_names_and_paths() -> None:
    assert {"jaguar_s_type", "test_truth"} <= set(available_configs("vehicles"))
    assert "paper_eq22" in available_configs("gains")
    assert default_vehicle_path().name == "jaguar_s_type.yaml"
    assert default_vehicle_path().is_file() and default_gains_path().is_file()
    assert resolve_config("jaguar_s_type", "vehicles") == default_vehicle_path()
    assert resolve_config("jaguar_s_type.yaml", "vehicles") == default_vehicle_path()
    assert resolve_config("paper_eq22", "gains") == default_gains_path()
    assert load_gains("paper_eq22") == load_gains()


def test_resolve_prefers_existing_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    data = _vehicle_dict()
    data["mass"] = 1500.0
    local = _write(tmp_path, "jaguar_s_type", data)  # same name as the packaged file
    monkeypatch.chdir(tmp_path)
    assert resolve_config("jaguar_s_type", "vehicles") == Path("jaguar_s_type")
    assert load_vehicle("jaguar_s_type").mass == 1500.0
    assert load_vehicle(local).mass == 1500.0
    assert load_vehicle(str(local)).mass == 1500.0


def test_resolve_unknown_name_and_kind() -> None:
    with pytest.raises(ConfigError, match=r"^no_such_car: no such file.*jaguar_s_type"):
        resolve_config("no_such_car", "vehicles")
    with pytest.raises(ValueError, match="kind"):
        resolve_config("jaguar_s_type", "cars")


# -------------------------------------------------------------------- round trips


def test_round_trip_vehicle(tmp_path: Path) -> None:
    original = load_vehicle()
    data = dump_dataclass(original)
    assert isinstance(data["longitudinal"]["stiffness_map"], list)
    assert isinstance(data["tire"], dict)
    path = save_yaml(data, tmp_path / "v.yaml")
    assert load_vehicle(path) == original
    path2 = save_yaml(original, tmp_path / "v2.yaml")
    assert load_vehicle(path2) == original
    assert path.read_text() == path2.read_text()


def test_round_trip_gains_with_metrics(tmp_path: Path) -> None:
    original = dataclasses.replace(
        load_gains(),
        metrics=types.MappingProxyType({"rs_fraction": 0.42, "q_pd_fraction": 0.95}),
        design={"d": 0.01, "grid": [11, 11]})
    data = dump_dataclass(original)
    assert type(data["metrics"]) is dict
    path = save_yaml(original, tmp_path / "g.yaml", header="written by a test\nline two")
    text = path.read_text()
    assert text.startswith("# written by a test\n# line two\n")
    loaded = load_gains(path)
    assert loaded == dataclasses.replace(original, design={"d": 0.01, "grid": [11, 11]})
    assert isinstance(loaded.metrics, types.MappingProxyType)
    assert dict(loaded.metrics) == {"rs_fraction": 0.42, "q_pd_fraction": 0.95}


def test_dump_omits_none_optionals_and_is_safe_dumpable() -> None:
    g = dataclasses.replace(load_gains(), metrics=types.MappingProxyType({"a": (1.0, 2.0)}))
    data = dump_dataclass(g)
    assert "design" not in data
    assert data["metrics"] == {"a": [1.0, 2.0]}
    assert yaml.safe_load(yaml.safe_dump(data)) == data
    assert "metrics" not in dump_dataclass(load_gains())
    with pytest.raises(TypeError):
        dump_dataclass({"not": "a dataclass"})


def test_save_yaml_is_atomic_and_overwrites(tmp_path: Path) -> None:
    target = tmp_path / "g.yaml"
    target.write_text("old content\n")
    save_yaml(load_gains(), target)
    assert load_gains(target) == load_gains()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.yaml"]  # no temp file left


def test_save_yaml_failure_keeps_old_file(tmp_path: Path) -> None:
    target = tmp_path / "g.yaml"
    target.write_text("old content\n")
    with pytest.raises(TypeError):
        save_yaml({"bad": object()}, target)
    assert target.read_text() == "old content\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.yaml"]


def test_save_yaml_writes_through_a_temp_file(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "g.yaml"
    target.write_text("old content\n")
    seen: list[tuple[Path, Path]] = []

    def failing_replace(src: Any, dst: Any) -> None:
        seen.append((Path(src), Path(dst)))
        assert load_gains(Path(src)) == load_gains()  # complete file, same directory
        raise OSError("simulated crash before the rename")

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError, match="simulated"):
        save_yaml(load_gains(), target)
    assert len(seen) == 1 and seen[0][1] == target and seen[0][0].parent == tmp_path
    assert target.read_text() == "old content\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.yaml"]


@pytest.mark.skipif(os.name != "posix", reason="POSIX permissions")
def test_save_yaml_respects_umask(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        path = save_yaml(load_gains(), tmp_path / "g.yaml")
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o644


# ------------------------------------------------------------------- bad vehicles


BAD_VEHICLES = [
    # (id, mutation, key, message regex)
    ("missing", lambda d: _delete(d, "mass"), "mass", r"missing key"),
    ("missing nested", lambda d: _delete(d, "tire.cp"), "tire.cp", r"missing key"),
    ("unknown top", lambda d: _set(d, "foo", 1.0), "foo",
     r"unknown key 'foo' \(expected one of: name, mass, .*\)"),
    ("unknown nested", lambda d: _set(d, "tire.cpp", 1.0), "tire.cpp",
     r"unknown key 'cpp' \(expected one of: cp, l\); did you mean 'cp'\?"),
    ("string mass", lambda d: _set(d, "mass", "heavy"), "mass",
     r"expected a number \(kg\), got string 'heavy'"),
    ("bool mass", lambda d: _set(d, "mass", True), "mass",
     r"expected a number \(kg\), got boolean true"),
    ("null mass", lambda d: _set(d, "mass", None), "mass", r"expected a number.*got null"),
    ("list tire", lambda d: _set(d, "tire", [1.65e6, 0.1]), "tire",
     r"expected a mapping of keys, got a list"),
    ("mapping mass", lambda d: _set(d, "mass", {"value": 1}), "mass",
     r"expected a number.*got a mapping"),
    ("number name", lambda d: _set(d, "name", 7), "name", r"expected a string, got integer 7"),
    ("negative mass", lambda d: _set(d, "mass", -2050.0), "mass",
     r"must be >= 50, got -2050\.0 \(kg\)"),
    ("zero mass", lambda d: _set(d, "mass", 0), "mass", r"must be >= 50, got 0\.0 \(kg\)"),
    ("negative cp", lambda d: _set(d, "tire.cp", -3.0), "tire.cp",
     r"must be >= 1000, got -3\.0 \(N/m\^2\)"),
    ("l too long", lambda d: _set(d, "tire.l", 1.0), "tire.l", r"must be < 1, got 1\.0 \(m\)"),
    ("negative a", lambda d: _set(d, "a", -1.5), "a", r"must be >= 0\.05, got -1\.5 \(m\)"),
    ("drive middle", lambda d: _set(d, "drive", "middle"), "drive",
     r"must be one of: rear, front, all; got 'middle'"),
    ("NaN", lambda d: _set(d, "yaw_inertia", float("nan")), "yaw_inertia",
     r"must be a finite number.*got nan"),
    ("inf", lambda d: _set(d, "steering.k", float("inf")), "steering.k",
     r"must be a finite number.*got inf"),
    ("negative damping", lambda d: _set(d, "steering.b_eff", -1.0), "steering.b_eff",
     r"must be >= 0, got -1\.0"),
    ("empty map", lambda d: _set(d, "longitudinal.stiffness_map", []),
     "longitudinal.stiffness_map", r"must have at least 1 item\(s\), got 0"),
    ("map not a list", lambda d: _set(d, "longitudinal.stiffness_map", {"mu": 0.5, "K": 1e4}),
     "longitudinal.stiffness_map", r"expected a list, got a mapping"),
    ("map entry bad K", lambda d: d["longitudinal"]["stiffness_map"][1].update(K=-1.0),
     "longitudinal.stiffness_map[1].K", r"must be >= 100, got -1\.0 \(N\)"),
    ("map entry unknown", lambda d: d["longitudinal"]["stiffness_map"][2].update(k=1.0),
     "longitudinal.stiffness_map[2].k", r"unknown key 'k'"),
    ("map entry missing", lambda d: d["longitudinal"]["stiffness_map"][0].pop("mu"),
     "longitudinal.stiffness_map[0].mu", r"missing key"),
    ("map entry scalar", lambda d: d["longitudinal"]["stiffness_map"].append(0.5),
     "longitudinal.stiffness_map[3]", r"expected a mapping of keys, got number 0\.5"),
    ("non-increasing map", lambda d: d["longitudinal"]["stiffness_map"][2].update(mu=0.3),
     "longitudinal.stiffness_map", r"mu values \[0\.175, 0\.375, 0\.3\] must be strictly"),
    ("duplicate mu", lambda d: d["longitudinal"]["stiffness_map"][1].update(mu=0.175),
     "longitudinal.stiffness_map", r"mu values \[0\.175, 0\.175, 0\.925\] must be strictly"),
]


@pytest.mark.parametrize(("mutate", "key", "message"),
                         [b[1:] for b in BAD_VEHICLES], ids=[b[0] for b in BAD_VEHICLES])
def test_bad_vehicle(tmp_path: Path, mutate: Any, key: str, message: str) -> None:
    data = _vehicle_dict()
    mutate(data)
    path = _write(tmp_path, "bad_vehicle.yaml", data)
    with pytest.raises(ConfigError, match=_prefix(path, key) + message) as info:
        load_vehicle(path)
    assert info.value.path == str(path)
    assert info.value.key == key


def test_shipped_vehicle_passes_the_same_checks(tmp_path: Path) -> None:
    """Guard for BAD_VEHICLES: the unmodified data loads, so only the mutation fails."""
    path = _write(tmp_path, "good.yaml", copy.deepcopy(_vehicle_dict()))
    assert load_vehicle(path) == load_vehicle()


def test_nonpositive_wheelbase_cross_field(tmp_path: Path) -> None:
    # a and b are each bounded > 0, so a + b <= 0 cannot reach the cross-field check
    # through a file; exercise that check through load_dataclass on a relaxed record.
    @dataclasses.dataclass(frozen=True)
    class Axles:
        a: float = dataclasses.field(metadata={"unit": "m"})
        b: float = dataclasses.field(metadata={"unit": "m"})

        def cross_field_problems(self) -> list[tuple[str, str]]:
            v = dataclasses.replace(load_vehicle(), a=self.a, b=self.b)
            return v.cross_field_problems()

    ok = _write(tmp_path, "ok.yaml", {"a": 1.0, "b": 1.0})
    assert load_dataclass(ok, Axles) == Axles(1.0, 1.0)
    path = _write(tmp_path, "axles.yaml", {"a": 1.0, "b": -1.5})
    with pytest.raises(ConfigError, match=_prefix(path, "a") + r"a \+ b = -0\.5 must be > 0"):
        load_dataclass(path, Axles)


def test_yaml11_exponent_hint(tmp_path: Path) -> None:
    data = _vehicle_dict()
    path = _write(tmp_path, "v.yaml", yaml.safe_dump(data).replace("1650000.0", "1.65e6"))
    with pytest.raises(ConfigError, match=_prefix(path, "tire.cp")
                       + r"expected a number .*string '1\.65e6'.*1\.65e\+6"):
        load_vehicle(path)


# --------------------------------------------------------------- file-level errors


def test_invalid_yaml(tmp_path: Path) -> None:
    path = _write(tmp_path, "broken.yaml", "name: x\nmass: [2050\na: 1.4\n")
    with pytest.raises(ConfigError, match=_prefix(path, None)
                       + r"not valid YAML at line \d+, column \d+: ") as info:
        load_vehicle(path)
    assert info.value.key is None


def test_invalid_yaml_names_the_line(tmp_path: Path) -> None:
    path = _write(tmp_path, "broken.yaml", "name: x\nmass: 2050: 3\n")
    with pytest.raises(ConfigError, match=_prefix(path, None)
                       + r"not valid YAML at line 2, column \d+: .*'mass: 2050: 3'"):
        load_vehicle(path)


def test_python_tags_are_rejected(tmp_path: Path) -> None:
    path = _write(tmp_path, "evil.yaml", "mass: !!python/object/apply:os.getcwd []\n")
    with pytest.raises(ConfigError, match=_prefix(path, None) + r"not valid YAML"):
        load_vehicle(path)


@pytest.mark.parametrize("text", ["", "\n", "# only a comment\n", "---\n"])
def test_empty_file(tmp_path: Path, text: str) -> None:
    path = _write(tmp_path, "empty.yaml", text)
    with pytest.raises(ConfigError, match=_prefix(path, None) + r"file is empty"):
        load_vehicle(path)


@pytest.mark.parametrize(("text", "kind"), [("- 1\n- 2\n", "a list"), ("3.5\n", "number 3.5"),
                                            ("hello\n", "string 'hello'")])
def test_top_level_not_a_mapping(tmp_path: Path, text: str, kind: str) -> None:
    path = _write(tmp_path, "list.yaml", text)
    with pytest.raises(ConfigError,
                       match=_prefix(path, None) + "top level must be a mapping.*" + kind):
        load_vehicle(path)


def test_file_not_found(tmp_path: Path) -> None:
    path = tmp_path / "does_not_exist.yaml"
    with pytest.raises(ConfigError, match=_prefix(path, None) + "file not found$") as info:
        load_vehicle(path)
    assert info.value.path == str(path)
    with pytest.raises(ConfigError, match="file not found"):
        load_gains(str(path))


def test_directory_is_not_a_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=_prefix(tmp_path, None) + "is a directory"):
        load_dataclass(tmp_path, ObserverGains)


def test_duplicate_key(tmp_path: Path) -> None:
    text = default_gains_path().read_text() + "k4: 1.0\n"
    path = _write(tmp_path, "dup.yaml", text)
    with pytest.raises(ConfigError, match=_prefix(path, "k4") + r"duplicate key \(lines"):
        load_gains(path)


def test_duplicate_nested_key(tmp_path: Path) -> None:
    text = "tire:\n  cp: 1.0e+6\n  l: 0.1\n  cp: 2.0e+6\n"
    path = _write(tmp_path, "dup.yaml", text)
    with pytest.raises(ConfigError, match=_prefix(path, "tire.cp") + r"duplicate key"):
        load_dataclass(path, VehicleParameters, section=None)


# ----------------------------------------------------------------------- gains


def test_gains_invalid_l1_form(tmp_path: Path) -> None:
    data = _gains_dict()
    data["l1_form"] = "quadratic"
    path = _write(tmp_path, "gains.yaml", data)
    with pytest.raises(ConfigError, match=_prefix(path, "l1_form")
                       + r"must be one of: plain, ratio, split, product; got 'quadratic'"):
        load_gains(path)


@pytest.mark.parametrize(("key", "value", "message"), [
    ("k4", 0.0, r"must be >= 1e-15, got 0\.0"),
    ("p1", "52.4", r"expected a number, got string '52\.4'"),
    ("k1", False, r"expected a number, got boolean false"),
])
def test_gains_bad_values(tmp_path: Path, key: str, value: Any, message: str) -> None:
    data = _gains_dict()
    data[key] = value
    path = _write(tmp_path, "gains.yaml", data)
    with pytest.raises(ConfigError, match=_prefix(path, key) + message):
        load_gains(path)


def test_gains_with_metrics_mapping_loads(tmp_path: Path) -> None:
    data = _gains_dict()
    data["metrics"] = {"rs_fraction": 0.37, "q_pd_fraction": 0.95}
    data["design"] = {"eps1": 0.15, "uncertainty": {"cp": 0.2}}
    path = _write(tmp_path, "gains.yaml", data)
    g = load_gains(path)
    assert isinstance(g.metrics, types.MappingProxyType)
    assert g.metrics["rs_fraction"] == 0.37
    assert g.design["uncertainty"] == {"cp": 0.2}
    with pytest.raises(TypeError):
        g.metrics["rs_fraction"] = 1.0  # type: ignore[index]
    data["metrics"] = None
    assert load_gains(_write(tmp_path, "gains2.yaml", data)).metrics is None


def test_gains_metrics_must_be_a_mapping(tmp_path: Path) -> None:
    data = _gains_dict()
    data["metrics"] = [0.37]
    path = _write(tmp_path, "gains.yaml", data)
    with pytest.raises(ConfigError, match=_prefix(path, "metrics")
                       + r"expected a mapping or null, got a list"):
        load_gains(path)


# -------------------------------------------------------------- generic loader


def test_load_dataclass_section(tmp_path: Path) -> None:
    longitudinal = _vehicle_dict()["longitudinal"]
    path = _write(tmp_path, "sim.yaml", {"other": {"x": 1}, "road": longitudinal})
    lp = load_dataclass(path, LongitudinalParameters, section="road")
    assert lp == load_vehicle().longitudinal
    longitudinal["drag_area"] = -1.0
    path = _write(tmp_path, "sim.yaml", {"road": longitudinal})
    with pytest.raises(ConfigError, match=_prefix(path, "road.drag_area") + "must be >= 0"):
        load_dataclass(path, LongitudinalParameters, section="road")
    with pytest.raises(ConfigError, match=_prefix(path, "missing") + "missing key"):
        load_dataclass(path, LongitudinalParameters, section="missing")


def test_load_dataclass_defaults_optional_and_ints(tmp_path: Path) -> None:
    @dataclasses.dataclass(frozen=True)
    class Rec:
        n: int = dataclasses.field(metadata={"ge": 1})
        scale: float = dataclasses.field(default=2.0, metadata={"gt": 0.0})
        tag: str | None = None
        values: tuple[float, ...] = dataclasses.field(default=(), metadata={"ge": 0.0})
        flag: bool = False

    assert load_dataclass(_write(tmp_path, "a.yaml", {"n": 3}), Rec) == Rec(3)
    r = load_dataclass(_write(tmp_path, "b.yaml", {"n": 1, "scale": 4, "tag": None,
                                                   "values": [1, 2.5], "flag": True}), Rec)
    assert r == Rec(1, 4.0, None, (1.0, 2.5), True)
    assert isinstance(r.scale, float) and isinstance(r.values[0], float)
    bad = [({"n": 1.5}, "n", "expected an integer"), ({"n": 0}, "n", "must be >= 1"),
           ({"n": 1, "values": [1.0, -1.0]}, r"values\[1\]", "must be >= 0"),
           ({"n": 1, "flag": "yes"}, "flag", "expected true or false"),
           ({"n": 1, "tag": 5}, "tag", "expected a string")]
    for data, key, message in bad:
        path = _write(tmp_path, "c.yaml", data)
        with pytest.raises(ConfigError, match=rf"key '{key}': {message}"):
            load_dataclass(path, Rec)


def test_load_dataclass_requires_a_dataclass(tmp_path: Path) -> None:
    path = _write(tmp_path, "a.yaml", {"x": 1})
    with pytest.raises(TypeError):
        load_dataclass(path, dict)


def test_config_error_is_a_value_error() -> None:
    err = ConfigError("f.yaml", "tire.cp", "must be > 0")
    assert isinstance(err, ValueError)
    assert str(err) == "f.yaml: key 'tire.cp': must be > 0"
    assert (err.path, err.key, err.message) == ("f.yaml", "tire.cp", "must be > 0")
    assert str(ConfigError("f.yaml", None, "file not found")) == "f.yaml: file not found"
