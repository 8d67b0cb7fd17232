"""CLI tests: the installed entry point, subcommands, exit codes and error messages."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from frictionlab.cli import console, main
from frictionlab.config import resolve_config
from frictionlab.logs import read_log


def _exe() -> list[str]:
    found = shutil.which("frictionlab")
    if found is None:
        pytest.fail("the console script 'frictionlab' is not installed (pip install -e .)")
    return [found]


def test_installed_entry_point_prints_help():
    out = subprocess.run(_exe() + ["--help"], capture_output=True, text=True, check=False)
    assert out.returncode == 0
    assert "simulate" in out.stdout and "run" in out.stdout


def test_version():
    out = subprocess.run(_exe() + ["--version"], capture_output=True, text=True, check=False)
    assert out.returncode == 0
    assert out.stdout.startswith("frictionlab ")


def test_the_console_script_returns_mains_code_and_freezes_what_is_left(
        monkeypatch, tmp_path, capsys):
    import gc

    monkeypatch.setattr(sys, "argv", ["frictionlab", "estimate", str(tmp_path / "none.csv"),
                                      "--out", str(tmp_path / "e.csv")])
    gc.unfreeze()
    try:
        assert console() == 2  # the missing log: a usage error, as main returns it
        assert gc.get_freeze_count() > 0  # the exit's collection then skips those objects
    finally:
        gc.unfreeze()
    assert "error:" in capsys.readouterr().err


def test_no_command_is_a_usage_error(capsys):
    assert main([]) == 2


def test_simulate_list(capsys):
    assert main(["simulate", "--list"]) == 0
    listed = capsys.readouterr().out
    for name in ("steady_state", "steering_transient", "straight_accel_concrete",
                 "straight_accel_snow", "straight_accel_ice", "wheel_spin", "daily_driving",
                 "lateral_excitation", "combined"):
        assert name in listed


@pytest.mark.slow
@pytest.mark.parametrize("ext", [".csv", ".parquet"])
def test_simulate_writes_a_readable_log(tmp_path, ext):
    out = tmp_path / f"d{ext}"
    png = tmp_path / "d.png"
    assert main(["simulate", "--scenario", "combined", "--out", str(out),
                 "--plot", str(png)]) == 0
    log = read_log(out, require=("lateral", "longitudinal"))
    assert log.n_samples == 2801
    assert png.stat().st_size > 10_000


@pytest.mark.slow
def test_unknown_scenario_is_a_clear_usage_error(tmp_path):
    out = subprocess.run(_exe() + ["simulate", "--scenario", "nope", "--out",
                                   str(tmp_path / "x.csv")],
                         capture_output=True, text=True, check=False)
    assert out.returncode == 2
    assert "unknown scenario 'nope'" in out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.slow
def test_bad_vehicle_config_names_file_and_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    text = (sys.modules["frictionlab.config"].default_vehicle_path().read_text()
            .replace("mass: 2050", "mass: -2050"))
    bad.write_text(text)
    out = subprocess.run(_exe() + ["simulate", "--vehicle", str(bad), "--scenario", "combined",
                                   "--out", str(tmp_path / "x.csv")],
                         capture_output=True, text=True, check=False)
    assert out.returncode == 2, out.stderr
    assert "bad.yaml" in out.stderr and "'mass'" in out.stderr
    assert "Traceback" not in out.stderr


def test_bad_output_extension(tmp_path):
    assert main(["simulate", "--scenario", "combined", "--out", str(tmp_path / "x.txt")]) == 2


@pytest.mark.slow
def test_run_quick_writes_the_run_folder(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "--quick", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for artefact in ("report.md", "report.html", "identification/identified.yaml",
                     "identification/identified.report.json", "design/gains.yaml",
                     "build/manifest.json", "estimates/integrated/daily_driving.csv",
                     "estimates/ekf/lateral_excitation.csv", "logs/evaluation/daily_driving.csv",
                     "metrics/summary.json", "plots/fig23a.png", "configs/truth_vehicle.yaml"):
        assert (out / artefact).exists(), artefact
    assert set(summary["summary"]) == {"integrated", "lateral", "longitudinal", "ekf"}
    report = (out / "report.md").read_text()
    # the run settings put the EKF into the integrated estimator's lateral mode: the
    # build contains it (its settings key the build) and the report says so
    assert summary["lateral_channel"] == "ekf"
    assert "ekf" in json.loads((out / "build" / "manifest.json").read_text())["inputs_sha256"]
    assert "Lateral channel of the integrated estimator: ekf" in report
    html = (out / "report.html").read_text()
    assert "data:image/png;base64," in html and "<img" in html
    # the numbers in the report are the run's own: the integrated estimator's mean error
    mean_err = summary["summary"]["integrated"]["mean_steady_state_error"]
    assert f"{mean_err:.3f}" in report
    # the default truth is the Magic Formula: the report says so, and cp has no truth
    assert summary["truth_model"]["tire"] == "magic_formula"
    assert "Truth tire: Magic Formula" in report
    cp = next(p for p in summary["parameters"] if p["name"] == "tire.cp")
    assert cp["truth"] is None and abs(cp["estimate"] - cp["base"]) / cp["base"] > 0.1
    # the steering does not depend on the tire: recovered (not the base values)
    j = next(p for p in summary["parameters"] if p["name"] == "steering.J_eff")
    assert abs(j["estimate"] - j["truth"]) / j["truth"] < 0.05
    assert abs(j["estimate"] - j["base"]) / j["base"] > 0.1
    # the design outcome is stated (designed, fallback or compromise)
    assert summary["design"]["outcome"] in ("designed", "fallback", "compromise")
    # and every note and notice of the search reaches the report
    for n in summary["design"]["notes"] + summary["design"]["notices"]:
        assert f"Design notice: {n}." in report


@pytest.mark.slow
def test_run_can_design_on_the_grid_of_its_identification_logs(tmp_path):
    cfg = tmp_path / "run.yaml"
    text = Path(resolve_config("quick", "run")).read_text()
    cfg.write_text(text.replace("evaluation_scenarios: [daily_driving, lateral_excitation]",
                                "evaluation_scenarios: [daily_driving]")
                   + "design_grid: logs\n")
    out = tmp_path / "run"
    assert main(["run", "--run-config", str(cfg), "--out", str(out)]) == 0
    design = json.loads((out / "summary.json").read_text())["design"]
    rng = design["operating_range"]
    # the identification maneuvers drive 8-34 m/s on concrete (mu 0.925): the grid
    # spans the speeds they drive, and mu_max is never lowered below the config's
    assert rng["vx_min_m_s"] < 16.0 and rng["vx_max_m_s"] > 24.0 and rng["mu_max"] >= 1.0
    assert rng["logs"] and all(name.endswith(".csv") for name in rng["logs"])
    assert f"Design grid: {design['grid']}" in (out / "report.md").read_text()


@pytest.mark.slow
def test_unwritable_output_is_a_failure_not_a_traceback(tmp_path):
    target = tmp_path / "ro"
    target.mkdir()
    target.chmod(0o500)
    out = subprocess.run(_exe() + ["simulate", "--scenario", "combined", "--out",
                                   str(target / "x.csv")],
                         capture_output=True, text=True, check=False)
    target.chmod(0o700)
    if out.returncode == 0:  # running as a user that ignores permissions (root): use /proc
        out = subprocess.run(_exe() + ["simulate", "--scenario", "combined", "--out",
                                       "/proc/frictionlab-test.csv"],
                             capture_output=True, text=True, check=False)
    assert out.returncode == 1, out.stderr
    assert "failed" in out.stderr and "Traceback" not in out.stderr
