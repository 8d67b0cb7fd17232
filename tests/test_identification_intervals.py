"""mu of the tire fit: the peak-utilisation bound and intervals under model error.

The fast tests check the physics on hand-made data: the peak utilisation of a log
(``identification/utilisation.py``), and the bound in the IPOPT fit on Brush forces of a
known mu (active when the bound is above it, inactive below, the interval's lower end
the bound, no upper end when the data stay far below the limit).

The slow tests simulate logs whose truth tire differs from the fitted Brush model (the
Magic-Formula truth, ``truth.tire: magic_formula``) or whose car reaches its limit, and
require the interval to contain the true road mu (0.925); ``bench/mu_coverage.py``
repeats them over seeds and prints the coverage.  The real track log (skipped when
``shared/`` is absent) must give a mu at least its own peak utilisation.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from identification_support import truth_settings
from test_identification_recovery import settings_for_truth

from frictionlab.config import load_dataclass, load_vehicle, resolve_config
from frictionlab.identification.api import identify
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.identification.tire import WHEELS, TireData, fit_tire, tire_model
from frictionlab.identification.utilisation import PeakUtilisation, log_utilisation
from frictionlab.logs import Log
from frictionlab.models.parameters import GRAVITY
from frictionlab.simulator import profiles as pf
from frictionlab.simulator.engine import simulate_scenario
from frictionlab.simulator.scenarios import (
    SURFACE_MU,
    Scenario,
    build_scenario,
    steer_for_lateral_acceleration,
)

TRUE_MU = SURFACE_MU["concrete"]
REAL_LOG = Path(__file__).resolve().parents[2] / "shared" / "data" / "stanford-20140222" / \
    "log.csv"


def _default_settings() -> IdentificationSettings:
    return load_dataclass(resolve_config("default", "identification"), IdentificationSettings)


# --- peak utilisation on hand-made logs ----------------------------------------------------

def _circle_log(ax_g: float, ay_g: float, n: int = 20000, spikes: int = 5) -> Log:
    """Constant accelerations [g] at 20 m/s, 100 Hz, with single-sample 3 g spikes."""
    ay = np.full(n, ay_g * GRAVITY)
    ay[np.linspace(1000, n - 1000, spikes).astype(int)] = 3.0 * GRAVITY
    z = np.zeros(n)
    return Log.from_columns({"t": np.arange(n) * 0.01, "vx": np.full(n, 20.0),
                             "ax": np.full(n, ax_g * GRAVITY), "ay": ay, "r": z, "r_dot": z,
                             "delta": z})


def test_peak_utilisation_ignores_spikes_and_is_ay_over_g_on_a_circle():
    veh = load_vehicle("stanford_track_car")
    comb, front, rear, n = log_utilisation(_circle_log(0.0, 0.9), veh, 99.0, 5.0, 5.0)
    assert n == 20000
    # 99th percentile of a constant 0.9 g: the 5 spikes (0.025 %, spread by the filter
    # over ~0.1 s each) stay out of it; the maximum would be about 1.1 g
    assert comb == pytest.approx(0.9, abs=1e-3)
    # no r_dot, no ax: Eq. 38 gives F_axle = m ay x (static axle share), so each axle
    # carries ay/g of its load
    assert front == pytest.approx(0.9, abs=1e-3)
    assert rear == pytest.approx(0.9, abs=1e-3)


def test_peak_utilisation_combines_ax_and_moves_axle_load_when_braking():
    veh = load_vehicle("stanford_track_car")
    comb, front, rear, _n = log_utilisation(_circle_log(-0.6, 0.6, spikes=0), veh, 99.0, 5.0,
                                            5.0)
    assert comb == pytest.approx(0.6 * np.sqrt(2.0), rel=1e-6)
    # braking at 0.6 g moves m ax h / L from the rear axle to the front one
    m, L, h = veh.mass, veh.wheelbase, veh.cg_height  # noqa: N806
    shift = m * 0.6 * GRAVITY * h / L
    fz_f, fz_r = 2.0 * veh.Fz_front + shift, 2.0 * veh.Fz_rear - shift
    assert front == pytest.approx(m * 0.6 * GRAVITY * veh.b / L / fz_f, rel=1e-6)
    assert rear == pytest.approx(m * 0.6 * GRAVITY * veh.a / L / fz_r, rel=1e-6)


# --- the bound in the fit, on Brush forces of a known mu -----------------------------------

def _brush_data(mu: float, alpha_max_deg: float, noise: float = 20.0) -> tuple[TireData, object]:
    """Steady-state Brush axle forces at ``mu`` (pure slip, static loads) of the Jaguar
    with a 4x stiffer tread (front saturation at 6.6 deg for mu 1), 8 segments both ways
    up to ``alpha_max_deg`` front slip, with white noise [N]."""
    veh = load_vehicle("jaguar_s_type")
    veh = replace(veh, tire=replace(veh.tire, cp=4.0 * veh.tire.cp))
    rng = np.random.default_rng(3)
    levels = np.linspace(0.1, 1.0, 8) * np.radians(alpha_max_deg)
    alpha_f = np.concatenate([np.full(10, a) + rng.normal(0.0, 2e-4, 10) for a in levels])
    alpha_f = np.concatenate([alpha_f, -alpha_f])
    n = alpha_f.size
    z = np.zeros(n)
    d = TireData(alpha={"fl": alpha_f, "fr": alpha_f, "rl": 0.8 * alpha_f, "rr": 0.8 * alpha_f},
                 Fz={"fl": z + veh.Fz_front, "fr": z + veh.Fz_front, "rl": z + veh.Fz_rear,
                     "rr": z + veh.Fz_rear},
                 kappa={w: z for w in WHEELS}, delta=z + 0.02, Ff=z, Fr=z, tau=None,
                 tau_source="none", mu_ref=None, seg_id=np.repeat(np.arange(16), 10),
                 n_segments=16, combined=False, slip_cov={w: np.zeros((3, n)) for w in WHEELS},
                 slip_noise={})
    ff, fr, _t = tire_model(d, veh, veh.tire.cp, veh.tire.l, mu)
    d = replace(d, Ff=np.asarray(ff).ravel() + rng.normal(0.0, noise, n),
                Fr=np.asarray(fr).ravel() + rng.normal(0.0, noise, n))
    return d, veh


def _bound(value: float) -> PeakUtilisation:
    return PeakUtilisation(combined=value, front=float("nan"), rear=float("nan"),
                           percentile=99.0, lowpass_hz=5.0, n_samples=1)


@pytest.fixture(scope="module")
def saturated_data():
    return _brush_data(1.0, 10.0)  # beyond saturation: the fit sees the limit


def test_bound_above_the_data_holds_mu_and_says_so(saturated_data):
    d, veh = saturated_data
    fit = fit_tire(d, veh, _default_settings(), utilisation=_bound(1.1))
    mu = fit.estimate("mu_test_surface")
    diag = fit.diagnostics["mu_bound"]
    assert diag["active"] and diag["value"] == 1.1
    assert mu.value == 1.1 and mu.ci95[0] == 1.1  # exactly the bound (reported as such)
    # the fit without the bound finds the true mu of the data (noise 20 N on ~10 kN)
    assert diag["mu_unconstrained"] == pytest.approx(1.0, rel=2e-3)
    assert np.isfinite(mu.ci95[1]) and mu.ci95[1] > 1.1
    assert "held at its lower bound 1.100" in mu.note


def test_bound_below_the_data_is_inactive(saturated_data):
    d, veh = saturated_data
    fit = fit_tire(d, veh, _default_settings(), utilisation=_bound(0.9))
    mu = fit.estimate("mu_test_surface")
    assert not fit.diagnostics["mu_bound"]["active"]
    assert mu.value == pytest.approx(1.0, rel=2e-3)
    assert mu.ci95[0] == 0.9  # the lower end is the physical bound, not mu - z sd
    assert mu.ci95[0] <= 1.0 <= mu.ci95[1] and mu.identifiable


def test_data_far_below_the_limit_give_a_lower_bound_only():
    d, veh = _brush_data(1.0, 1.5)  # at most 54 % of the limit
    fit = fit_tire(d, veh, _default_settings(), utilisation=_bound(0.3))
    mu = fit.estimate("mu_test_surface")
    sat = fit.diagnostics["saturation"]
    assert not sat["saturated"] and sat["ratio"] < 0.9
    assert mu.ci95 == (0.3, float("inf")) and not mu.identifiable
    assert "lower bound only" in mu.note


def test_no_bound_keeps_the_symmetric_sandwich_interval(saturated_data):
    d, veh = saturated_data
    s = _default_settings()
    s = replace(s, tire=replace(s.tire, mu_lower_bound="none"))
    mu = fit_tire(d, veh, s, utilisation=_bound(1.1)).estimate("mu_test_surface")
    z = s.uncertainty.confidence_z
    assert mu.value == pytest.approx(1.0, rel=2e-3)
    assert mu.ci95 == pytest.approx((mu.value - z * mu.std_error, mu.value + z * mu.std_error),
                                    rel=1e-12)


def test_an_infinite_upper_end_is_null_in_json():
    import json

    d, veh = _brush_data(1.0, 1.5)
    mu = fit_tire(d, veh, _default_settings(), utilisation=_bound(0.3)).estimate(
        "mu_test_surface")
    data = json.loads(json.dumps(mu.to_json(), allow_nan=False))
    assert data["ci95"] == [0.3, None]


def test_bound_settings_are_validated(tmp_path):
    from frictionlab.config import ConfigError

    text = resolve_config("default", "identification").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("  max_iter: 200\nsteering:",
                                "  max_iter: 200\n  mu_lower_bound: sideways\nsteering:", 1))
    with pytest.raises(ConfigError, match="tire.mu_lower_bound.*combined, axle, none"):
        load_dataclass(bad, IdentificationSettings)
    s = _default_settings()  # the keys are optional: the packaged files do not list them
    assert (s.tire.mu_lower_bound, s.tire.utilisation_percentile,
            s.tire.utilisation_lowpass_hz, s.tire.mu_saturation_min) == ("combined", 99.0,
                                                                         5.0, 0.9)


# --- simulated model error (Magic-Formula truth) and cars at their limit -------------------

@dataclass(frozen=True)
class Case:
    """A simulated tire-identification log: truth tire, driven axle, truth cp factor and
    maneuver (``steady_state``: the packaged one, up to 0.8 mu g on a RWD car that spins
    beyond; ``near_limit``: :func:`near_limit_scenario` on a FWD car).  The base file's
    K(mu) map (Table 2, 11 % stiffer than the truth's; the tire fit scales it, not having
    it identified: tests/test_identification_stiffness_error.py) sets the driven axle's
    combined slip unless ``true_k_map``."""

    tire: str
    drive: str
    cp_scale: float
    scenario: str
    true_k_map: bool = False


CASES = {
    "mf_steady_state": Case("magic_formula", "rear", 1.0, "steady_state"),
    "brush_steady_state": Case("brush", "rear", 1.0, "steady_state"),
    "mf_fwd_limit": Case("magic_formula", "front", 1.0, "near_limit"),
    "brush_fwd_limit": Case("brush", "front", 4.0, "near_limit"),
    "brush_fwd_limit_true_k": Case("brush", "front", 4.0, "near_limit", true_k_map=True),
}
"""The cases of :func:`case_result` (``bench/mu_coverage.py`` runs them all)."""


def near_limit_scenario(veh, mu: float = TRUE_MU, v: float = 12.0,
                        levels=(0.3, 0.5, 0.7, 0.85, 0.95), beyond=(1.3, 1.6)) -> Scenario:
    """Held steer steps both ways at 12 m/s: Brush steady-state steers for ``levels`` mu g,
    then ``beyond`` times the 0.95 mu g steer (an understeering car pushes its front
    axle past the peak); 3 s holds, 4 s straight between the directions."""
    hold, ramp, settle = 3.0, 1.0, 4.0
    d95 = steer_for_lateral_acceleration(veh, mu, v, 0.95 * mu * GRAVITY)
    steps = [steer_for_lateral_acceleration(veh, mu, v, lev * mu * GRAVITY) for lev in levels]
    steps += [d95 * k for k in beyond]
    times, deltas, t = [0.0], [0.0], settle
    for sign in (1.0, -1.0):
        times.append(t)
        deltas.append(0.0)
        for dl in steps:
            times += [t + ramp, t + ramp + hold]
            deltas += [sign * dl, sign * dl]
            t += ramp + hold
        times.append(t + ramp)
        deltas.append(0.0)
        t += ramp + settle
    return Scenario("near_limit", "held steer steps to and beyond the limit", t, v, (0.0,),
                    (mu,), steer=lambda tt: pf.piecewise_linear(tt, times, deltas),
                    speed_target=lambda tt: v + 0.0 * tt)


def case_truth(case: Case):
    """The true vehicle of a case (``test_truth`` with its drive and cp factor)."""
    veh = load_vehicle("test_truth")
    return replace(veh, drive=case.drive, tire=replace(veh.tire, cp=veh.tire.cp * case.cp_scale))


@cache
def case_result(name: str, seed: int = 1, bound: str = "combined"):
    """Tire-only identification (no torques, no mu_ref: cp l^2 and mu) of a simulated
    case from the Jaguar base file with the case's drive."""
    case = CASES[name]
    veh = case_truth(case)
    sim = truth_settings(case.tire)
    sim = replace(sim, sensors=replace(sim.sensors, seed=seed))
    scn = (build_scenario("steady_state", veh) if case.scenario == "steady_state"
           else near_limit_scenario(veh))
    cols = {k: v for k, v in simulate_scenario(veh, scn, sim).log.items()
            if k not in ("tau_a_ref", "tau_s", "tau_m", "mu_ref")}
    s = settings_for_truth()
    s = replace(s, tire=replace(s.tire, mu_lower_bound=bound))
    base = replace(load_vehicle("jaguar_s_type"), drive=case.drive)
    if case.true_k_map:
        base = replace(base, longitudinal=veh.longitudinal)
    return identify([Log.from_columns(cols)], base, s, only="tire")


def _sandwich_interval(p, z: float = 1.96) -> tuple[float, float]:
    return p.value - z * p.std_error, p.value + z * p.std_error


@pytest.mark.slow
def test_mf_truth_at_its_limit_interval_holds_where_the_sandwich_alone_misses():
    """The Brush fit of a Magic-Formula car pushed past the front peak overestimates mu
    (measured 1.007 +- 0.022 for 0.925): the symmetric sandwich interval excludes the
    truth, the reported one (lower end the peak utilisation, no upper end because the
    data reach only ~83 % of the fitted limit) contains it."""
    mu = case_result("mf_fwd_limit").parameter("mu_test_surface")
    lo, hi = _sandwich_interval(mu)
    assert not lo <= TRUE_MU <= hi, (mu.value, mu.std_error)
    assert mu.ci95[0] <= TRUE_MU <= mu.ci95[1], mu
    assert mu.ci95[0] > 0.8  # the bound is informative: the car used > 0.8 g


@pytest.mark.slow
def test_brush_truth_at_its_limit_gives_a_two_sided_interval_with_the_truth():
    res = case_result("brush_fwd_limit")
    mu = res.parameter("mu_test_surface")
    diag = res.fit("tire").diagnostics
    assert diag["saturation"]["saturated"] and not diag["mu_bound"]["active"]
    assert mu.value == pytest.approx(TRUE_MU, rel=0.01)
    assert np.isfinite(mu.ci95[1]) and mu.ci95[0] <= TRUE_MU <= mu.ci95[1], mu


@pytest.mark.slow
@pytest.mark.skipif(not REAL_LOG.is_file(), reason="shared/data/stanford-20140222/log.csv "
                    "not found beside the clone (the real track log)")
def test_real_track_log_mu_is_at_least_its_peak_utilisation():
    from frictionlab.io.ingest import gap_free_log

    lg = gap_free_log(REAL_LOG, "stanford_20140222")
    s = load_dataclass(resolve_config("track", "identification"), IdentificationSettings)
    res = identify([lg], load_vehicle("stanford_track_car"), s, only="tire")
    mu = res.parameter("mu_test_surface")
    b = res.fit("tire").diagnostics["mu_bound"]
    # the log's combined acceleration reaches 1.087 g at its 99th percentile (5 Hz)
    assert b["value"] == pytest.approx(1.087, abs=0.002)
    # the Brush fit alone would put mu at 0.98-0.99, below what the car used
    assert b["active"] and b["mu_unconstrained"] < 1.0
    assert mu.value == b["value"] and mu.ci95[0] == b["value"]
    assert 1.1 < mu.ci95[1] < 1.2
