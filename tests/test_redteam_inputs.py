"""Hostile input files and implausible time bases: one clear line, exit 2, no hang.

Each case is a file a user (or an attacker) can hand to a command: YAML bombs and deep
nesting, numbers beyond float64, gains too fast for the RK4 sub-step cap, FIFOs,
symlinks to /dev/zero, directories, binary garbage, truncated files, a time column in
milliseconds. The CLI is run in a subprocess only where a regression would hang the
test run or print through ``sys.unraisablehook`` (FIFO, /dev/zero, YAML bombs, the
truncated MDF file); everything else runs in-process.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import subprocess
import sys
import warnings
from typing import Any

import numpy as np
import pytest
import yaml

from frictionlab import channels, input_files
from frictionlab.channels import load_channel_map
from frictionlab.cli import main
from frictionlab.config import (
    MAX_YAML_ALIASES,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
    ConfigError,
    default_vehicle_path,
    load_dataclass,
    load_gains,
    load_vehicle,
    resolve_config,
)
from frictionlab.design.settings import DesignSettings
from frictionlab.errors import UserInputError
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.ingest import load_measurements
from frictionlab.input_files import MAX_CONFIG_BYTES, excerpt
from frictionlab.logs import Log, LogError, check_time_base, read_log, write_log
from frictionlab.run_settings import RunSettings
from frictionlab.runtime.ekf import EKFSettings, ekf_substeps
from frictionlab.runtime.settings import EstimatorSettings
from frictionlab.runtime.stability import MAX_SUBSTEPS, choose_substeps
from frictionlab.simulator.settings import SimulatorSettings

TIMEOUT = 30  # s: every subprocess case ends within ~2 s when it works

# ------------------------------------------------------------------------- helpers


def _exe() -> list[str]:
    found = shutil.which("frictionlab")
    if found is None:
        pytest.fail("the console script 'frictionlab' is not installed (pip install -e .)")
    return [found]


def _cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    """The CLI in a subprocess; a hang fails the test after TIMEOUT seconds."""
    try:
        return subprocess.run(_exe() + list(args), capture_output=True, text=True,
                              timeout=TIMEOUT, check=False, cwd=cwd)
    except subprocess.TimeoutExpired:
        pytest.fail(f"frictionlab {' '.join(args)} hung for more than {TIMEOUT} s")


def _assert_one_clear_line(err: str, *needles: str, limit: int = 400) -> None:
    """stderr is one short line with the needles, no traceback, no ignored exception."""
    assert "Traceback" not in err and "Exception ignored" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert len(lines[0]) <= limit, f"{len(lines[0])} characters: {lines[0][:300]}"
    for needle in needles:
        assert needle in lines[0], lines[0]


def _in_process(capsys, *args: str) -> str:
    """Run the CLI in-process, expect exit 2, return stderr."""
    rc = main(list(args))
    err = capsys.readouterr().err
    assert rc == 2, err
    return err


def _vehicle_text() -> str:
    return default_vehicle_path().read_text()


def _vehicle_with(tmp_path, key: str, value: str, extra: str = "", name: str = "v.yaml"):
    """The packaged vehicle with ``key: value`` (the first such line) and `extra` appended."""
    text, n = re.subn(rf"(?m)^(\s*){key}:[^#\n]*", lambda m: f"{m.group(1)}{key}: {value} ",
                      _vehicle_text(), count=1)
    assert n == 1, key
    path = tmp_path / name
    path.write_text(text + extra)
    return path


def _gains_with(tmp_path, **values):
    data = yaml.safe_load(resolve_config("paper_eq22", "gains").read_text())
    data.update(values)
    path = tmp_path / "g.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _lateral_log(tmp_path, name="l.csv", scale=1.0, n=400, jump_at=None):
    """A 100 Hz lateral log; ``scale`` multiplies t (1000: milliseconds)."""
    t = np.arange(n) * 0.01
    if jump_at is not None:
        t[jump_at:] += 1.0e5
    s = np.sin(t)
    cols = {"t": t * scale, "vx": np.full(n, 20.0), "ax": np.zeros(n), "ay": 2 * s,
            "r": 0.1 * s, "delta": 0.02 * s, "tau_s": s, "tau_m": 2 * s}
    return write_log(Log.from_columns(cols), tmp_path / name)


# ---------------------------------------------------------------- 4. time base


@pytest.mark.parametrize(("scale", "unit"), [(1e3, "milliseconds"), (1e6, "microseconds"),
                                             (1.0 / 3600.0, "hours")])
def test_time_in_the_wrong_unit_names_the_unit(tmp_path, scale, unit):
    path = _lateral_log(tmp_path, scale=scale)
    with pytest.raises(LogError, match=f"t looks like {unit}") as info:
        load_measurements(path)
    assert info.value.column == "t"
    assert "outside the plausible 10 Hz-5 kHz" in str(info.value)


def test_estimate_refuses_a_log_in_milliseconds(tmp_path, capsys):
    path = _lateral_log(tmp_path, scale=1e3)
    err = _in_process(capsys, "estimate", str(path), "--out", str(tmp_path / "e.csv"))
    _assert_one_clear_line(err, "l.csv", "column 't'", "nominal sample rate 0.1 Hz",
                           "t looks like milliseconds", "unit: ms")
    assert not (tmp_path / "e.csv").exists()


def test_inspect_reports_the_time_unit_problem(tmp_path, capsys):
    path = _lateral_log(tmp_path, scale=1e3)
    err = _in_process(capsys, "inspect", str(path))
    _assert_one_clear_line(err, "nominal sample rate 0.1 Hz", "milliseconds")
    assert "problems: none found" not in capsys.readouterr().out


def test_identify_refuses_a_log_in_hours(tmp_path, capsys):
    path = _lateral_log(tmp_path, scale=1.0 / 3600.0)
    err = _in_process(capsys, "identify", str(path), "--vehicle", "jaguar_s_type", "--out",
                      str(tmp_path / "id.yaml"))
    assert "Traceback" not in err  # the progress line "reading ..." comes first
    _assert_one_clear_line(err.strip().splitlines()[-1], "t looks like hours")


def test_a_channel_map_in_ms_fixes_it(tmp_path):
    path = _lateral_log(tmp_path, scale=1e3)
    names = ("vx", "ax", "ay", "r", "delta", "tau_s", "tau_m")
    cmap = tmp_path / "m.yaml"
    cmap.write_text("channels:\n  t: {source: t, unit: ms}\n"
                    + "".join(f"  {c}: {c}\n" for c in names))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = load_measurements(path, cmap)
    assert res.log.n_samples == 400 and res.log.t[1] == pytest.approx(0.01)


def test_a_huge_jump_in_t_is_a_gap_not_a_rate(tmp_path, capsys):
    path = _lateral_log(tmp_path, n=600, jump_at=300)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = load_measurements(path)
    assert res.log.n_samples == 600
    assert res.quality.reset[300] and res.quality.reset.sum() == 1
    assert not res.quality.hold.any()
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "100 " in out and "reset 1" in out


@pytest.mark.slow
def test_a_gap_is_bridged_by_the_estimator(tmp_path, simulated):
    _, sim = simulated("daily_driving")
    cols = {k: np.asarray(v) for k, v in sim.log.items()}
    t = cols["t"].copy()
    t[len(t) // 2:] += 3600.0  # one hour without data in the middle
    cols["t"] = t
    path = write_log(Log.from_columns(cols), tmp_path / "gap.csv")
    out = tmp_path / "e.csv"
    assert main(["estimate", str(path), "--out", str(out), "--backend", "casadi"]) == 0
    mode = np.genfromtxt(out, delimiter=",", names=True, dtype=None, encoding="utf-8")["mode"]
    assert (mode != "open_loop").mean() > 0.2  # not open_loop everywhere


def test_check_time_base_accepts_the_plausible_range():
    for rate in (10.0, 100.0, 1000.0, 5000.0):
        check_time_base(np.arange(50) / rate)
    check_time_base(np.array([0.0]))  # one sample: nothing to check
    with pytest.raises(LogError, match="check the time unit"):
        check_time_base(np.arange(50) * 1e-9 * 1e-3)  # no unit puts this in range


# ------------------------------------------------------- 5. hostile YAML configs


BILLION_LAUGHS = "".join(
    [f"a0: &a0 [{', '.join(['lol'] * 9)}]\n"]
    + [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]\n" for i in range(1, 10)])


@pytest.mark.slow
def test_billion_laughs_is_refused_at_once(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(BILLION_LAUGHS)
    assert len(BILLION_LAUGHS) < 700
    out = _cli("simulate", "--vehicle", str(path), "--scenario", "combined", "--out",
               str(tmp_path / "x.csv"))
    assert out.returncode == 2
    _assert_one_clear_line(out.stderr, "bomb.yaml",
                           f"YAML aliases expand the document to more than {MAX_YAML_NODES}")


def test_a_recursive_alias_is_refused(tmp_path):
    path = tmp_path / "rec.yaml"
    path.write_text("mass: &m [*m]\n")
    with pytest.raises(ConfigError, match=r"recursive YAML alias \(alias \*m at line 1") as info:
        load_vehicle(path)
    assert info.value.key is None


def test_too_many_aliases_are_refused(tmp_path):
    path = tmp_path / "many.yaml"
    path.write_text("a: &a 1\nb: [" + ", ".join(["*a"] * (MAX_YAML_ALIASES + 1)) + "]\n")
    with pytest.raises(ConfigError, match=f"more than {MAX_YAML_ALIASES} YAML aliases"):
        load_vehicle(path)


def test_aliases_cannot_nest_deeper_than_the_limit(tmp_path):
    half = MAX_YAML_DEPTH // 2 + 2
    path = tmp_path / "nest.yaml"
    path.write_text("a: &a " + "[" * half + "]" * half + "\nb: " + "[" * half + "*a"
                    + "]" * half + "\n")
    with pytest.raises(ConfigError, match="YAML aliases nest mappings and lists deeper"):
        load_vehicle(path)


def test_a_few_plain_aliases_still_load(tmp_path):
    """``yaml.safe_dump`` writes aliases for shared objects: a config like that loads."""
    data = yaml.safe_load(resolve_config("quick", "design").read_text())
    data["validation_grid"]["vx"] = data["grid"]["vx"]  # one list object in two places
    path = tmp_path / "d.yaml"
    path.write_text(yaml.safe_dump(data))
    assert "&id001" in path.read_text()
    assert load_dataclass(path, DesignSettings).validation_grid.vx == tuple(data["grid"]["vx"])


@pytest.mark.parametrize("text", ["mass: " + "[" * 5000 + "]" * 5000 + "\n",
                                  "mass:\n" + "".join(" " * i + "- \n" for i in range(1, 60)),
                                  "mass: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n"])
def test_deep_nesting_is_a_clear_error(tmp_path, text):
    path = tmp_path / "deep.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=f"nested deeper than {MAX_YAML_DEPTH} levels"):
        load_vehicle(path)


def test_nesting_up_to_the_limit_still_parses(tmp_path):
    path = tmp_path / "ok.yaml"
    path.write_text("x: " + "[" * (MAX_YAML_DEPTH - 1) + "1" + "]" * (MAX_YAML_DEPTH - 1)
                    + "\n")

    @dataclasses.dataclass(frozen=True)
    class Free:
        x: Any = None

    assert load_dataclass(path, Free).x is not None


def test_python_tags_are_refused(tmp_path):
    path = tmp_path / "py.yaml"
    path.write_text("!!python/object/apply:os.system ['touch pwned']\n")
    with pytest.raises(ConfigError, match="could not determine a constructor"):
        load_vehicle(path)
    path.write_text("mass: !!python/object:builtins.dict {}\n")
    with pytest.raises(ConfigError, match="python/object"):
        load_vehicle(path)
    assert not (tmp_path / "pwned").exists()


@pytest.mark.parametrize(("name", "value", "key", "message"), [
    ("mass", "1.0e+308", "mass", "must be <= 100000"),
    ("mass", "9" * 400, "mass", "beyond the float64 range"),
    ("mass", ".nan", "mass", "must be a finite number"),
    ("mass", "-.inf", "mass", "must be a finite number"),
    ("mass", "[2050]", "mass", "expected a number"),
    ("mass", "'2050'", "mass", "expected a number"),
    ("cp", "1.0e+300", "tire.cp", r"must be <= 1e\+09"),
    ("cp", "1.0e-300", "tire.cp", "must be >= 1000"),
    ("J_eff", "1.0e+200", "steering.J_eff", "must be <= 1000"),
    ("a", "1.0e-300", "a", "must be >= 0.05"),
])
def test_vehicle_values_have_a_physical_range(tmp_path, name, value, key, message):
    path = _vehicle_with(tmp_path, name, value)
    with pytest.raises(ConfigError, match=message) as info:
        load_vehicle(path)
    assert info.value.key == key
    assert len(str(info.value)) < 300


def test_a_5000_digit_integer_is_a_clear_error(tmp_path):
    path = _vehicle_with(tmp_path, "mass", "9" * 5000)
    with pytest.raises(ConfigError, match="thousands of digits") as info:
        load_vehicle(path)
    assert len(str(info.value)) < 200


def test_huge_integer_in_an_integer_field(tmp_path):
    text = resolve_config("default", "estimator").read_text()
    path = tmp_path / "e.yaml"
    path.write_text(text.replace("peak_blocks: 8", "peak_blocks: " + "7" * 400))
    with pytest.raises(ConfigError, match="must be a 64-bit integer") as info:
        load_dataclass(path, EstimatorSettings)
    assert info.value.key == "peak_blocks" and len(str(info.value)) < 300


@pytest.mark.parametrize(("old", "new", "key"), [
    ("rate: 100.0", "rate: 1.0e-3", "rate"),
    ("rate: 100.0", "rate: 1.0e+6", "rate"),
    ("filter_bandwidth: 8.0", "filter_bandwidth: 1.0e+6", "filter_bandwidth"),
    ("rk4_margin: 2.0", "rk4_margin: 1.0e-6", "rk4_margin"),
    ("min_speed: 3.0", "min_speed: 1.0e-300", "min_speed"),
    ("rls_forgetting: 0.98", "rls_forgetting: 1.0e-300", "rls_forgetting"),
])
def test_estimator_settings_have_a_physical_range(tmp_path, old, new, key):
    text = resolve_config("default", "estimator").read_text()
    assert old in text
    path = tmp_path / "e.yaml"
    path.write_text(text.replace(old, new))
    with pytest.raises(ConfigError, match="must be") as info:
        load_dataclass(path, EstimatorSettings)
    assert info.value.key == key


def test_gains_have_a_range(tmp_path):
    with pytest.raises(ConfigError, match="must be <= 1e\\+06") as info:
        load_gains(_gains_with(tmp_path, k2=1.0e300))
    assert info.value.key == "k2"
    with pytest.raises(ConfigError, match="must be >= 1e-15"):
        load_gains(_gains_with(tmp_path, k1=1.0e-300))


@pytest.mark.parametrize(("kind", "cls"), [
    ("vehicles", None), ("gains", None), ("simulator", SimulatorSettings),
    ("design", DesignSettings), ("identification", IdentificationSettings),
    ("run", RunSettings), ("channel_maps", None)])
def test_every_packaged_config_is_inside_the_ranges(kind, cls):
    from frictionlab.config import available_configs

    for name in available_configs(kind):
        src = resolve_config(name, kind)
        if kind == "vehicles":
            load_vehicle(src)
        elif kind == "gains":
            load_gains(src)
        elif kind == "channel_maps":
            load_channel_map(name)
        else:
            load_dataclass(src, cls)
    load_dataclass(resolve_config("default", "estimator"), EstimatorSettings)
    load_dataclass(resolve_config("ekf", "estimator"), EKFSettings)


# ------------------------------------------------------------- RK4 sub-step cap


def test_codegen_refuses_gains_too_fast_for_the_cap(tmp_path, capsys):
    gains = _gains_with(tmp_path, k4=1.0e6)
    err = _in_process(capsys, "codegen", "--gains", str(gains), "--out", str(tmp_path / "b"))
    _assert_one_clear_line(err, "k4 = 1e+06", "|lambda_max|", "rate 100 Hz",
                           "rk4_margin 2", f"more than the cap {MAX_SUBSTEPS}", "lower k4")
    assert not (tmp_path / "b" / "manifest.json").exists()


def test_the_cap_names_a_too_fast_filter():
    settings = load_dataclass(resolve_config("default", "estimator"), EstimatorSettings)
    fast = dataclasses.replace(settings, filter_bandwidth=1.0e6)
    with pytest.raises(UserInputError, match="filter_bandwidth = 1e\\+06 Hz .* lower "
                                             "filter_bandwidth"):
        choose_substeps(load_vehicle(), load_gains(), fast)
    with pytest.raises(UserInputError, match="filter_bandwidth"):
        ekf_substeps(load_vehicle(), fast)
    slow = dataclasses.replace(settings, rate=1.0e-3)  # bypassing the loader's range
    with pytest.raises(UserInputError, match="rate 0.001 Hz"):
        choose_substeps(load_vehicle(), load_gains(), slow)


def test_packaged_configs_stay_well_below_the_cap():
    settings = load_dataclass(resolve_config("default", "estimator"), EstimatorSettings)
    for g in ("paper_eq22", "eq22_x10", "designed_jaguar_s_type"):
        assert choose_substeps(load_vehicle(), load_gains(g), settings).n_sub <= 8
    slowest = dataclasses.replace(settings, rate=10.0)  # the lowest rate the loader accepts
    assert choose_substeps(load_vehicle(), load_gains(), slowest).n_sub <= MAX_SUBSTEPS
    assert ekf_substeps(load_vehicle(), settings)[0] == 1


# ------------------------------------------------------------- special files


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs os.mkfifo")
def test_a_fifo_log_does_not_hang(tmp_path):
    os.mkfifo(tmp_path / "x.csv")
    out = _cli("inspect", str(tmp_path / "x.csv"))
    assert out.returncode == 2
    _assert_one_clear_line(out.stderr, "x.csv", "is a FIFO (named pipe)")


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs os.mkfifo")
def test_a_fifo_config_does_not_hang(tmp_path):
    os.mkfifo(tmp_path / "v.yaml")
    out = _cli("simulate", "--vehicle", str(tmp_path / "v.yaml"), "--scenario", "combined",
               "--out", str(tmp_path / "x.csv"))
    assert out.returncode == 2
    _assert_one_clear_line(out.stderr, "v.yaml", "is a FIFO")


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs os.mkfifo")
def test_a_fifo_estimate_or_channel_map_does_not_hang(tmp_path):
    os.mkfifo(tmp_path / "est.csv")
    os.mkfifo(tmp_path / "m.yaml")
    log = _lateral_log(tmp_path)
    out = _cli("evaluate", str(tmp_path / "est.csv"), "--log", str(log))
    assert out.returncode == 2
    _assert_one_clear_line(out.stderr, "est.csv", "is a FIFO")
    out = _cli("inspect", str(log), "--channel-map", str(tmp_path / "m.yaml"))
    assert out.returncode == 2
    _assert_one_clear_line(out.stderr, "m.yaml", "is a FIFO")


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
@pytest.mark.parametrize("name", ["z.csv", "z.parquet"])
def test_a_symlink_to_dev_zero_as_a_log(tmp_path, name):
    os.symlink("/dev/zero", tmp_path / name)
    out = _cli("estimate", str(tmp_path / name), "--out", str(tmp_path / "e.csv"))
    assert out.returncode == 2
    _assert_one_clear_line(out.stderr, name, "is a character device")


@pytest.mark.slow
@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_a_symlink_to_dev_zero_as_a_config_or_map(tmp_path):
    os.symlink("/dev/zero", tmp_path / "z.yaml")
    out = _cli("simulate", "--vehicle", str(tmp_path / "z.yaml"), "--scenario", "combined",
               "--out", str(tmp_path / "x.csv"))
    assert out.returncode == 2
    _assert_one_clear_line(out.stderr, "z.yaml", "is a character device")
    with pytest.raises(ConfigError, match="is a character device"):
        load_channel_map(tmp_path / "z.yaml")


def test_a_directory_as_a_log_or_a_config(tmp_path, capsys):
    (tmp_path / "d.csv").mkdir()
    (tmp_path / "v.yaml").mkdir()
    _assert_one_clear_line(_in_process(capsys, "inspect", str(tmp_path / "d.csv")),
                           "is a directory")
    with pytest.raises(LogError, match="is a directory"):
        read_log(tmp_path / "d.csv")
    with pytest.raises(ConfigError, match="is a directory"):
        load_vehicle(str(tmp_path / "v.yaml"))


def test_a_dangling_symlink(tmp_path):
    os.symlink(tmp_path / "nowhere", tmp_path / "v.yaml")
    with pytest.raises(ConfigError, match="file not found"):
        load_vehicle(str(tmp_path / "v.yaml"))


def test_unreadable_files(tmp_path, monkeypatch):
    cfg = _vehicle_with(tmp_path, "mass", "2050.0")
    log = _lateral_log(tmp_path)
    if os.geteuid() != 0:
        cfg.chmod(0)
        log.chmod(0)
    else:  # root reads anything: make the open of these two files fail
        real_os_open, real_open = os.open, open

        def denied(opener):
            def fake(path, *args, **kwargs):
                if os.fspath(path) in (str(cfg), str(log)):
                    raise PermissionError(13, "Permission denied")
                return opener(path, *args, **kwargs)
            return fake

        monkeypatch.setattr(input_files.os, "open", denied(real_os_open))
        monkeypatch.setattr("frictionlab.io.readers.open", denied(real_open), raising=False)
    with pytest.raises(ConfigError, match="Permission denied"):
        load_vehicle(cfg)
    with pytest.raises(LogError, match="Permission denied"):
        read_log(log)


def test_size_limits(tmp_path, monkeypatch):
    big = tmp_path / "big.yaml"
    big.write_text("# padding\n" * (MAX_CONFIG_BYTES // 10 + 1))
    with pytest.raises(ConfigError, match="larger than the limit of 1 MiB"):
        load_vehicle(big)
    log = _lateral_log(tmp_path)
    monkeypatch.setenv(input_files.MAX_LOG_BYTES_ENV, "1000")
    with pytest.raises(LogError, match="larger than the limit of 1000 bytes.*"
                                       "FRICTIONLAB_MAX_LOG_BYTES"):
        load_measurements(log)
    monkeypatch.setenv(input_files.MAX_LOG_BYTES_ENV, "lots")
    with pytest.raises(UserInputError, match="FRICTIONLAB_MAX_LOG_BYTES must be"):
        read_log(log)
    monkeypatch.delenv(input_files.MAX_LOG_BYTES_ENV)
    assert read_log(log).n_samples == 400


def test_a_huge_csv_header_line_is_refused(tmp_path):
    path = tmp_path / "h.csv"
    path.write_bytes(b"t," + b"x" * (2 << 20))
    with pytest.raises(LogError, match="header line .* longer than 1 MiB"):
        read_log(path, require="any")


# ------------------------------------------------------------- truncated and garbage


def test_empty_files(tmp_path, capsys):
    (tmp_path / "e.csv").write_text("")
    (tmp_path / "e.yaml").write_text("")
    _assert_one_clear_line(_in_process(capsys, "inspect", str(tmp_path / "e.csv")),
                           "the file is empty")
    with pytest.raises(ConfigError, match="file is empty"):
        load_vehicle(tmp_path / "e.yaml")
    (tmp_path / "c.yaml").write_text("# only a comment\n")
    with pytest.raises(ConfigError, match="file is empty"):
        load_vehicle(tmp_path / "c.yaml")


def test_truncated_files(tmp_path, capsys):
    full = _lateral_log(tmp_path).read_bytes()
    cut = tmp_path / "cut.csv"
    cut.write_bytes(full[: len(full) // 2])  # ends in the middle of a row
    with pytest.raises(LogError, match="field"):
        read_log(cut)
    text = _vehicle_text()
    half = tmp_path / "half.yaml"
    half.write_text(text[: text.index("steering:")])
    with pytest.raises(ConfigError, match="missing key"):
        load_vehicle(half)
    log = Log.from_columns({"t": np.arange(50) * 0.01, "vx": np.full(50, 10.0)})
    pq = write_log(log, tmp_path / "p.parquet").read_bytes()
    (tmp_path / "cut.parquet").write_bytes(pq[: len(pq) // 2])
    err = _in_process(capsys, "inspect", str(tmp_path / "cut.parquet"))
    _assert_one_clear_line(err, "cut.parquet", "not a readable Parquet file")


def test_binary_garbage(tmp_path, capsys):
    rng = np.random.default_rng(7)
    junk = rng.integers(0, 256, 4000, dtype=np.uint8).tobytes()
    for name in ("g.csv", "g.parquet", "g.yaml"):
        (tmp_path / name).write_bytes(junk)
    for name in ("g.csv", "g.parquet"):
        _assert_one_clear_line(_in_process(capsys, "inspect", str(tmp_path / name)), name)
    err = _in_process(capsys, "simulate", "--vehicle", str(tmp_path / "g.yaml"), "--scenario",
                      "combined", "--out", str(tmp_path / "x.csv"))
    _assert_one_clear_line(err, "g.yaml", "not UTF-8")
    (tmp_path / "n.yaml").write_bytes(b"mass: 2\x00050\n")
    with pytest.raises(ConfigError, match="not a YAML text file"):
        load_vehicle(tmp_path / "n.yaml")


def test_a_log_given_as_a_config_is_quoted_briefly(tmp_path, capsys):
    path = _lateral_log(tmp_path, n=5000)  # about 0.5 MB of CSV text
    err = _in_process(capsys, "simulate", "--vehicle", str(path), "--scenario", "combined",
                      "--out", str(tmp_path / "x.csv"))
    _assert_one_clear_line(err, "top level must be a mapping", "...", limit=250)


def test_a_long_line_is_quoted_briefly_and_escaped(tmp_path):
    path = tmp_path / "v.yaml"
    path.write_text("mass: 2050: \t" + "x" * 50000 + "\n")
    with pytest.raises(ConfigError, match="mapping values are not allowed") as info:
        load_vehicle(path)
    msg = str(info.value)
    assert len(msg) < 300 and "\n" not in msg and msg.endswith("...")
    assert "\\t" in msg  # the tab shown escaped


def test_long_strings_and_keys_are_shortened(tmp_path):
    path = _vehicle_with(tmp_path, "drive", "r" * 100000)
    with pytest.raises(ConfigError, match="must be one of") as info:
        load_vehicle(path)
    assert len(str(info.value)) < 300
    path = _vehicle_with(tmp_path, "mass", "2050.0", extra="k" * 1000 + ": 1\n")
    with pytest.raises(ConfigError, match="unknown key") as info:
        load_vehicle(path)
    assert len(str(info.value)) < 500
    path = _vehicle_with(tmp_path, "mass", "2050.0", extra="k" * 100000 + ": 1\n")
    with pytest.raises(ConfigError, match="could not find expected ':'") as info:
        load_vehicle(path)  # PyYAML's own limit of 1024 characters for a simple key
    assert len(str(info.value)) < 500


def test_wrong_typed_values(tmp_path):
    for new in ("true", "null", "{value: 1}", "2001-01-01", "!!binary aGVsbG8="):
        path = _vehicle_with(tmp_path, "mass", new)
        with pytest.raises(ConfigError, match="expected a number") as info:
            load_vehicle(path)
        assert info.value.key == "mass"
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        load_vehicle(path)


def test_invalid_yaml_timestamp_is_a_config_error(tmp_path):
    path = _vehicle_with(tmp_path, "mass", "2001-13-45")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_vehicle(path)


# ------------------------------------------------------------- names and maps


@pytest.mark.parametrize("name", ["../../etc/passwd", "../gains/paper_eq22",
                                  "../vehicles/jaguar_s_type", "/etc/shadow.yaml",
                                  "jaguar_s_type\x00", "..", "."])
def test_path_traversal_in_packaged_names(tmp_path, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError) as info:
        load_vehicle(name)
    msg = str(info.value)
    assert "root:" not in msg and len(msg) < 300 and "\x00" not in msg


def test_an_explicit_path_outside_is_read_as_given_and_quoted_briefly(tmp_path):
    path = tmp_path / "passwd"
    path.write_text("root:x:0:0:root:/root:/bin/bash\n" * 200)
    with pytest.raises(ConfigError, match="top level must be a mapping") as info:
        load_vehicle(str(path))
    assert len(str(info.value)) < 250


@pytest.mark.parametrize(("body", "key", "message"), [
    ("channels:\n  vx: {source: '" + "V" * 1000 + "'}\n", "channels.vx.source",
     "at most 256 characters"),
    ("channels:\n  vx: {source: \"V\\x00\\n\"}\n", "channels.vx.source", "printable"),
    ("channels:\n  vx: {source: V, scale: 1.0e+308}\n", "channels.vx.scale", r"<= 1e\+09"),
    ("channels:\n  vx: {source: V, scale: 1.0e-300}\n", "channels.vx.scale", "must not be 0"),
    ("channels:\n  vx: {source: V, offset: " + "9" * 400 + "}\n", "channels.vx.offset",
     "finite"),
    ("channels:\n  delta: {source: S, steering_ratio: 1.0e-320}\n",
     "channels.delta.steering_ratio", "must be 1-100"),
    ("channels:\n  " + "q" * 500 + ": V\n", "channels." + "q" * 500,
     "unknown canonical column"),
    ("channels:\n  vx: {source: V, unit: '" + "u" * 5000 + "'}\n", "channels.vx.unit",
     "unknown unit"),
    ("channels:\n  vx: {source: V}\nx: &x [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n"
     + "".join(f"x{i}: &x{i} [{', '.join(['*x' + (str(i - 1) if i else '')] * 10)}]\n"
               for i in range(8)), None, "YAML aliases expand"),
    ("channels:\n  vx: {source: V}\nrate: 1.0e+7\n", "rate", "<= 5000"),
    ("channels: " + "[" * 100 + "]" * 100 + "\n", None, "nested deeper"),
])
def test_hostile_channel_maps(tmp_path, body, key, message):
    path = tmp_path / "m.yaml"
    path.write_text(body)
    with pytest.raises(ConfigError, match=message) as info:
        load_channel_map(path)
    if key is not None:
        assert info.value.key == key
    assert len(str(info.value)) < 500 and "\n" not in str(info.value)
    assert channels.MAX_SOURCE_NAME == 256


def test_hostile_header_names_are_shortened(tmp_path):
    path = tmp_path / "h.csv"
    path.write_text("Time," + "n" * 10000 + "\n0,1\n0.01,2\n")
    (tmp_path / "m.yaml").write_text("channels:\n  t: {source: Time}\n  vx: {source: Speed}\n")
    with pytest.raises(LogError, match="not in the file") as info:
        load_measurements(path, tmp_path / "m.yaml", require="any")
    assert len(str(info.value)) < 500


# ------------------------------------------------------------- MDF4


@pytest.mark.slow
def test_a_truncated_mdf_file_prints_one_line(tmp_path):
    pytest.importorskip("asammdf")
    from asammdf import MDF, Signal

    t = np.arange(500) * 0.01
    mdf = MDF(version="4.10")
    mdf.append([Signal(np.full(500, 20.0), t, name="vx", unit="m/s")])
    mdf.save(str(tmp_path / "ok.mf4"), overwrite=True)
    mdf.close()
    data = (tmp_path / "ok.mf4").read_bytes()
    (tmp_path / "cut.mf4").write_bytes(data[: len(data) // 2])
    out = _cli("inspect", str(tmp_path / "cut.mf4"))
    assert out.returncode == 2
    _assert_one_clear_line(out.stderr, "cut.mf4", "not a readable MDF file")


def test_an_mdf_file_with_millisecond_time_stamps(tmp_path):
    pytest.importorskip("asammdf")
    from asammdf import MDF, Signal

    t = np.arange(500) * 10.0  # ms written as s
    mdf = MDF(version="4.10")
    mdf.append([Signal(np.full(500, 20.0), t, name="vx", unit="m/s")])
    mdf.save(str(tmp_path / "ms.mf4"), overwrite=True)
    mdf.close()
    with pytest.raises(LogError, match="milliseconds.*MDF master"):
        load_measurements(tmp_path / "ms.mf4", require="any")


# ------------------------------------------------------------- the excerpt helper


def test_excerpt_is_short_and_escaped():
    assert excerpt("abc") == "'abc'"
    assert excerpt("a\nb\x00") == "'a\\nb\\x00'"
    long = excerpt("x" * 10000)
    assert len(long) <= 83 and long.endswith("...")
    assert excerpt(10**400) == "<an integer of 401 digits>"
    assert len(excerpt(b"\xff" * 1000)) <= 83


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-q"]))
