"""CLI, messages and failure handling of ``frictionlab identify``."""

from __future__ import annotations

import json
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from identification_support import BASE, truth_log

from frictionlab.cli import main
from frictionlab.commands.identify import read_identification_log
from frictionlab.config import load_dataclass, load_vehicle, resolve_config
from frictionlab.errors import FrictionlabFailure, UserInputError
from frictionlab.identification.api import identify
from frictionlab.identification.segments import detect_segments
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.io.ingest import DataQualityWarning
from frictionlab.io.record import Log, LogError
from frictionlab.logs import read_log, write_log

REAL_LOG = Path(__file__).resolve().parents[2] / "shared" / "data" / "stanford-20140222" / \
    "log.csv"


def _settings():
    return load_dataclass(resolve_config("default", "identification"), IdentificationSettings)


def test_settings_file_loads():
    s = _settings()
    assert s.segments.steady_min_ay == 2.0


def test_missing_excitation_message():
    lg = truth_log("coast_down")
    with pytest.raises(UserInputError, match="no steady-state cornering above 2 m/s"):
        identify([lg], load_vehicle(BASE), _settings(), only="tire")


def test_segments_of_scenarios():
    veh = load_vehicle(BASE)
    rep = detect_segments(truth_log("steering_transient"), veh, _settings())
    assert len(rep.of("transient")) >= 1
    rep = detect_segments(truth_log("coast_down"), veh, _settings())
    assert len(rep.of("coast_down")) == 1


@pytest.mark.slow
def test_solver_failure_is_reported_and_nothing_written(tmp_path):
    s = _settings()
    s = replace(s, tire=replace(s.tire, max_iter=1))
    with pytest.raises(FrictionlabFailure, match="status"):
        identify([truth_log("steady_state")], load_vehicle(BASE), s, only="tire")
    cfg = tmp_path / "cfg.yaml"
    text = resolve_config("default", "identification").read_text()
    cfg.write_text(text.replace("max_iter: 200\nsteering", "max_iter: 1\nsteering"))
    write_log(truth_log("steady_state"), tmp_path / "ss.csv")
    code = main(["identify", str(tmp_path / "ss.csv"), "--vehicle", BASE, "--only", "tire",
                 "--config", str(cfg), "--out", str(tmp_path / "o.yaml")])
    assert code == 1
    assert not (tmp_path / "o.yaml").exists()


@pytest.mark.slow
def test_cli_steering_only(tmp_path, capsys):
    write_log(truth_log("steering_transient"), tmp_path / "st.csv")
    code = main(["identify", str(tmp_path / "st.csv"), "--vehicle", BASE, "--only", "steering",
                 "--out", str(tmp_path / "o.yaml"), "--report", str(tmp_path / "rep")])
    assert code == 0
    data = json.loads((tmp_path / "o.report.json").read_text())
    names = [p["name"] for p in data["parameters"]]
    assert "steering.J_eff" in names
    assert (tmp_path / "rep" / "report.md").is_file()
    assert load_vehicle(tmp_path / "o.yaml").steering.J_eff == pytest.approx(3.2, rel=0.05)
    assert "wrote" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.skipif(not REAL_LOG.is_file(), reason="real log not available")
def test_real_log_tire_only(tmp_path):
    lg = read_log(REAL_LOG, require="any").slice_time(150.0, 330.0)
    write_log(lg, tmp_path / "real.csv")
    code = main(["identify", str(tmp_path / "real.csv"), "--vehicle", "stanford_track_car",
                 "--only", "tire", "--config", "track", "--out", str(tmp_path / "real_id.yaml"),
                 "--report", str(tmp_path / "rep")])
    assert code == 0
    data = json.loads((tmp_path / "real_id.report.json").read_text())
    tire = next(f for f in data["fits"] if f["name"] == "tire")
    assert set(tire["residual_rms"]) == {"Ff", "Fr"}
    assert np.isfinite(tire["residual_rms"]["Ff"])
    ell = next(p for p in data["parameters"] if p["name"] == "tire.l")
    assert ell["value"] is None and not ell["identifiable"]
    assert (tmp_path / "rep" / "tire_alpha_F.png").is_file()


@pytest.mark.slow
def test_a_needed_channel_in_the_wrong_unit_is_refused(tmp_path, capsys):
    lg = truth_log("steady_state")
    path = tmp_path / "ay_in_g.csv"
    write_log(lg.with_columns(ay=np.asarray(lg["ay"]) / 9.81), path)
    out = tmp_path / "o.yaml"
    code = main(["identify", str(path), "--vehicle", BASE, "--only", "tire",
                 "--out", str(out)])
    assert code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "column 'ay'" in last and "ay looks like g" in last and "Traceback" not in last
    assert not out.exists()
    # the longitudinal fits do not read ay: the same check is only a warning for them
    with pytest.warns(DataQualityWarning, match="ay looks like g"):
        read = read_identification_log(path, None, "longitudinal")
    np.testing.assert_array_equal(read["ay"], np.asarray(lg["ay"]) / 9.81)
    # without tau_a_ref the steering fit reads ay too (the Brush aligning moment, Eq. 4)
    no_ref = tmp_path / "ay_in_g_no_tau_a_ref.csv"
    write_log(Log.from_columns({c: read[c] for c in read if c != "tau_a_ref"}), no_ref)
    with pytest.raises(LogError, match="ay looks like g"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        read_identification_log(no_ref, None, "steering")
    with pytest.raises(LogError, match="ay looks like g"), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the note issued before the refusal
        read_identification_log(path, None, None)  # without --only: every fit it can feed
