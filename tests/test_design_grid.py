"""The design grid follows the vehicle's logs; an SQP that does not beat its start says so.

Facts checked: the speed range and the friction level read from a log (a sine-speed
track log of known range and a cornering sine of known peak, with a vibration the
low-pass must remove); a gentle log never lowers mu_max; the grids (and their operating
points) span that range; the search flags a start it cannot beat (a tiny grid on which
the Eq. 22 start is already inside RS everywhere) and not one it beats; the gains file
and stderr say it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import yaml

from frictionlab.cli import main
from frictionlab.config import load_dataclass, load_gains, load_vehicle, resolve_config
from frictionlab.design.observer import build_observer
from frictionlab.design.operating_range import (
    OperatingRange,
    grid_speeds,
    operating_range,
    with_operating_range,
)
from frictionlab.design.pipeline import DesignResult, gains_vector
from frictionlab.design.region import RegionEvaluator, make_grid
from frictionlab.design.search import StartResult, search_gains
from frictionlab.design.settings import DesignSettings, OperatingRangeSettings
from frictionlab.errors import UserInputError
from frictionlab.io.record import Log
from frictionlab.io.writer import write_log
from frictionlab.models.functions import parameter_vector
from frictionlab.models.parameters import GRAVITY

RULES = OperatingRangeSettings()
TINY = {"n_alpha_f": 5, "n_alpha_r": 5, "n_mu": 2, "vx": [20.0], "delta": [0.0]}


def _track_log(peak_g: float = 1.12, duration: float = 200.0, with_ax: bool = True,
               standing: float = 0.0, name: str = "track.csv") -> Log:
    """100 Hz: vx a 0.02 Hz sine over 16.5..61 m/s; ay a 0.5 Hz sine of ``peak_g`` plus
    a 25 Hz vibration of 3 m/s^2 (0.3 g: not friction, the low-pass removes it); ax = 0.
    ``standing`` s at 0 m/s first."""
    t = np.arange(0.0, duration, 0.01)
    vx = 38.75 + 22.25 * np.sin(2 * np.pi * 0.02 * t)
    ay = peak_g * GRAVITY * np.sin(2 * np.pi * 0.5 * t) + 3.0 * np.sin(2 * np.pi * 25.0 * t)
    vx[t < standing] = 0.0
    cols = {"t": t, "vx": vx, "ay": ay}
    if with_ax:
        cols["ax"] = np.zeros_like(t)
    return Log.from_columns(cols, source=name)


def _tiny_settings(tmp_path, **search) -> DesignSettings:
    """The default design on a 5 x 5 slip grid at one speed, 5 x 5 error samples, one
    start (Eq. 22), ``max_iter`` 1; ``search`` overrides keys."""
    data = yaml.safe_load(resolve_config("default", "design").read_text())
    data.update(grid=TINY, validation_grid=dict(TINY), annulus={"n_e1": 5, "n_e2": 5},
                validation_annulus={"n_e1": 5, "n_e2": 5})
    data["search"].update({"max_iter": 1, "starts": ["paper"], **search})
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


# ------------------------------------------------------------------ operating range


def test_speed_range_and_friction_of_a_track_log():
    """Speeds within 0.1 m/s of the sine's ends (the 0.1 % quantiles of an arcsine
    distribution are 1e-4 m/s inside them); utilisation within 0.5 % of 1.12 g although
    the raw ay reaches 1.42 g; mu_max = ceil(1.12 x 1.05 / 0.05) x 0.05 = 1.2 exactly."""
    rng = operating_range([_track_log()], RULES, mu_floor=1.0)
    assert rng.vx_min == pytest.approx(16.5, abs=0.1)
    assert rng.vx_max == pytest.approx(61.0, abs=0.1)
    assert rng.utilisation == pytest.approx(1.12, rel=0.005)
    assert rng.mu_max == pytest.approx(1.2, abs=1e-12)
    assert rng.sources == ("track.csv",) and rng.without_ax == ()


def test_a_gentle_log_never_lowers_mu_max():
    """0.3 g of cornering says nothing about a slippery road: mu_max stays the config's."""
    rng = operating_range([_track_log(peak_g=0.3)], RULES, mu_floor=1.0)
    assert rng.utilisation == pytest.approx(0.3, rel=0.01)
    assert rng.mu_max == 1.0


def test_standing_samples_are_not_the_range():
    """20 s at standstill out of 200 s: the low end is the moving part's (>= min_speed),
    and only moving samples are counted."""
    rng = operating_range([_track_log(standing=20.0)], RULES, mu_floor=1.0)
    assert rng.vx_min >= RULES.min_speed
    assert rng.n_samples == 18000


def test_the_hardest_log_sets_mu_and_ax_is_optional():
    """A 2 s log at 1.12 g beside a 400 s one at 0.5 g: the quantile is per log, so the
    short one sets mu_max = 1.2 (pooled samples would give 1.065 g -> 1.15, measured)."""
    slow = _track_log(peak_g=0.5, duration=400.0, with_ax=False, name="slow.csv")
    rng = operating_range([slow, _track_log(duration=2.0)], RULES, mu_floor=1.0)
    assert rng.utilisation == pytest.approx(1.12, rel=0.005)
    assert rng.mu_max == pytest.approx(1.2, abs=1e-12)
    assert rng.without_ax == ("slow.csv",)
    assert rng.n_samples == 40200


def test_acceleration_in_the_wrong_unit_is_refused():
    """ay in ft/s^2 (x 3.28): 3.7 g would need mu_max > 2."""
    with pytest.raises(UserInputError, match=r"m/s\^2"):
        operating_range([_track_log(peak_g=1.12 * 3.28)], RULES, mu_floor=1.0)


def test_a_log_without_ay_or_movement_is_refused():
    t = np.arange(0.0, 10.0, 0.01)
    with pytest.raises(UserInputError, match="'ay'"):
        operating_range([Log.from_columns({"t": t, "vx": 20 + 0 * t})], RULES, 1.0)
    still = Log.from_columns({"t": t, "vx": 0 * t, "ay": 0 * t})
    with pytest.raises(UserInputError, match="min_speed"):
        operating_range([still], RULES, 1.0)


# --------------------------------------------------------------------- the grids


def test_grids_span_the_range():
    """Both grids keep their number of speeds, now from the low to the high end; the mu
    axis of the operating points reaches mu_max; nothing else changes."""
    s = load_dataclass(resolve_config("default", "design"), DesignSettings)
    rng = OperatingRange(16.512, 61.036, 1.1224, 1.2, 1000, ("log.csv",))
    out = with_operating_range(s, rng)
    assert out.grid.vx == (16.5, 61.0)
    assert out.validation_grid.vx == (16.5, 38.8, 61.0)
    assert out.mu_max == 1.2
    assert replace(out, mu_max=s.mu_max, grid=s.grid, validation_grid=s.validation_grid) == s
    pts = make_grid(out.validation_grid, load_vehicle("stanford_track_car"), out.mu_max)
    assert set(np.round(pts.u[0], 6)) == {16.5, 38.8, 61.0}
    assert pts.z[1].max() == pytest.approx(1.2, abs=1e-12)


def test_constant_speed_gives_one_grid_speed():
    assert grid_speeds(30.0, 30.02, 3) == (30.0,)
    assert grid_speeds(10.0, 30.0, 1) == (20.0,)


# --------------------------------------------------------- an SQP that does not improve


def _start(initial: float, best_iterate: float, status: str) -> StartResult:
    g = (1.0,) * 5
    return StartResult(start="paper", initial_gains=g, gains=g, surrogate_initial=0.5,
                       surrogate=0.5, rs_fraction_initial=initial, rs_fraction=best_iterate,
                       status=status, iterations=30, best_gains=g,
                       best_rs_fraction=initial, rs_fraction_best_iterate=best_iterate)


def test_stall_rules():
    """Beaten means an iterate's exact RS above the start's by more than 1e-9."""
    assert _start(0.57, 0.58, "Maximum_Iterations_Exceeded").stall_note(30) == ""
    at_limit = _start(0.57, 0.57 + 1e-12, "Maximum_Iterations_Exceeded")
    assert at_limit.hit_iteration_limit and not at_limit.improved
    assert "iteration limit (max_iter = 30)" in at_limit.stall_note(30)
    assert "0.5700 on the optimisation grid" in at_limit.stall_note(30)
    early = _start(0.57, 0.40, "Search_Direction_Becomes_Too_Small")
    assert "stopped (Search_Direction_Becomes_Too_Small)" in early.stall_note(30)


def test_notices_of_a_collapsed_and_of_an_unconverged_search():
    """The track car's default search: best iterate 0.577, final 0.080 (collapsed, and
    beaten its start 0.574 at the iteration limit); a final at 0.30 of a best 0.58 is not
    below half of it."""
    from frictionlab.design.pipeline import _search_notices

    r = replace(_start(0.574, 0.577, "Maximum_Iterations_Exceeded"), rs_fraction=0.080)
    assert r.collapsed and r.improved
    collapsed, unconverged = _search_notices([r], 30)
    assert "ended at exact RS 0.0800, far below its best iterate's 0.5770" in collapsed
    assert "stopped at its iteration limit (max_iter = 30" in unconverged
    assert not replace(r, rs_fraction=0.30).collapsed
    assert _search_notices([_start(0.57, 0.58, "Solve_Succeeded")], 30) == ()


def test_the_search_flags_a_start_it_cannot_beat(tmp_path):
    """On the tiny grid the Eq. 22 gains are inside RS at every point (fraction 1): no
    iterate can beat them, and the search must say so."""
    s = load_dataclass(_tiny_settings(tmp_path), DesignSettings)
    veh = load_vehicle("jaguar_s_type")
    obs = build_observer(s.l1_form)
    region = RegionEvaluator.build(obs, veh, s, s.grid, s.annulus, parameter_vector(veh))
    (r,) = search_gains(region, s.search, {"paper": gains_vector(load_gains("paper_eq22"))})
    assert r.rs_fraction_initial == 1.0
    assert r.hit_iteration_limit and not r.improved
    assert "without beating its start" in r.stall_note(s.search.max_iter)


@pytest.mark.slow  # 7 x 7 grid, 4 SQP iterations (~4 s)
def test_the_search_does_not_flag_a_start_it_beats(tmp_path):
    """Jaguar at 38.8 m/s, mu <= 1.2, 7 x 7 slip grid: from Eq. 22 (RS 0.857) the SQP
    reaches 0.888 within 4 iterations (measured); an improvement is no stall."""
    s = load_dataclass(_tiny_settings(tmp_path, max_iter=4), DesignSettings)
    s = replace(s, grid=replace(s.grid, n_alpha_f=7, n_alpha_r=7),
                annulus=replace(s.annulus, n_e1=7, n_e2=7))
    s = with_operating_range(s, OperatingRange(16.5, 61.0, 1.12, 1.2, 1, ("x",)))
    veh = load_vehicle("jaguar_s_type")
    obs = build_observer(s.l1_form)
    region = RegionEvaluator.build(obs, veh, s, s.grid, s.annulus, parameter_vector(veh))
    (r,) = search_gains(region, s.search, {"paper": gains_vector(load_gains("paper_eq22"))})
    assert r.rs_fraction_best_iterate > r.rs_fraction_initial + 0.01
    assert r.improved and r.stall_note(s.search.max_iter) == ""


def test_the_gains_file_header_says_every_note():
    g = load_gains("paper_eq22")
    rng = OperatingRange(16.512, 61.036, 1.1224, 1.2, 1000, ("log.csv",))
    res = DesignResult(gains=g, rs_fraction=0.7, rs_fraction_paper_gains=0.7,
                       rs_fraction_unit_gains=0.5, q_positive_unit_gains={}, starts=(),
                       wall_time=1.0, outcome="compromise", fallback_reason="x",
                       notes=("the SQP from start 'paper' stopped at its iteration limit",),
                       operating_range=rng)
    lines = res.header().splitlines()
    assert "COMPROMISE" in lines[1]
    assert lines[2] == "WARNING: the SQP from start 'paper' stopped at its iteration limit."
    assert "vx 16.5-61.0 m/s, mu up to 1.2" in lines[3]


@pytest.mark.slow  # a whole (tiny) design with its settling runs (~10-20 s)
def test_design_from_a_log_end_to_end(tmp_path, capsys):
    """``design --log``: the gains file records the range and the grid it gave, and the
    stalled SQP is one warning line on stderr, in the header and in fallback_reason."""
    log = _track_log(duration=60.0)
    path = tmp_path / "track.csv"
    write_log(log, path)
    cfg = _tiny_settings(tmp_path)
    out = tmp_path / "gains.yaml"
    assert main(["design", "--vehicle", "jaguar_s_type", "--config", str(cfg), "--log",
                 str(path), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    stalls = [ln for ln in err.splitlines() if "without beating its start" in ln]
    assert len(stalls) == 1 and stalls[0].startswith("warning: ")
    g = load_gains(out)
    rec = g.design["operating_range"]
    assert rec["vx_min_m_s"] == pytest.approx(16.5, abs=0.1)
    assert rec["mu_max"] == pytest.approx(1.2, abs=1e-12) and rec["logs"] == ["track.csv"]
    assert g.design["mu_max"] == pytest.approx(1.2, abs=1e-12)
    assert g.design["grid"]["vx"] == [38.8]  # one speed: the middle of the range
    assert g.metrics["search_stalled_starts"] == ["paper"]
    assert g.metrics["outcome"] != "designed"
    assert "without beating its start" in g.design["fallback_reason"]
    header = out.read_text().splitlines()[:6]
    assert any(ln.startswith("# WARNING: the SQP from start 'paper'") for ln in header)
    assert not math.isnan(g.metrics["rs_fraction"])
