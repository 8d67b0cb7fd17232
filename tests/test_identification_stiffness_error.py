"""cp l^2 of the tire fit under a K(mu) map error (issue 14, item 4).

With wheel speeds the tire fit models the driven axle's combined slip, whose slip
stiffness ``C_kappa`` comes from the K(mu) map.  When that map is the base file's (not
identified in the run), the fit scales it by a fitted ``s_K`` informed by the driven axle's
forces and the longitudinal force balance ``m ax + resistances = sum of the tires' Fx``;
when a point identified in the run lies at the test surface, the map is known and its
uncertainty is propagated (two-step correction).  docs/identification.md, "cp l^2 under a
K(mu) map error".

The fast tests use hand-made steady-state cornering samples of a rear-driven car whose
tire is not the base file's (tread 0.6x, K map 0.85x, mu 0.9): per-wheel combined Brush
forces at static loads, the driven slip the steady turn needs, white noise on the axle
forces and on ax.  The slow tests take the simulated cases of
tests/test_identification_intervals.py (``bench/mu_coverage.py`` repeats them over seeds).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from frictionlab.config import load_dataclass, load_vehicle, resolve_config
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.identification.tire import (
    WHEELS,
    TireData,
    _axle_outputs,
    _body_x_force,
    _scaled_map,
    _wheel_forces,
    fit_tire,
    longitudinal_balance,
)
from frictionlab.identification.utilisation import PeakUtilisation
from frictionlab.models.parameters import StiffnessPoint

MU = 0.9
K_FACTOR = 0.85
"""Truth K(mu) map over the base file's (Table 2): the base map is 18 % too stiff."""


def _settings() -> IdentificationSettings:
    return load_dataclass(resolve_config("default", "identification"), IdentificationSettings)


def _bound() -> PeakUtilisation:
    return PeakUtilisation(combined=0.3, front=float("nan"), rear=float("nan"),
                           percentile=99.0, lowpass_hz=5.0, n_samples=1)


def _cornering(k_factor: float = K_FACTOR, seed: int = 3, noise: float = 1.0,
               speed: float = 15.0):
    """Steady-state samples of 16 segments (8 front slip levels up to 9 deg, both ways,
    rear slip 0.85 of the front, steer -0.8 of it) of the rear-driven Jaguar with the truth
    tire: per-wheel combined Brush at static loads, ``mu`` = :data:`MU`; the rear slip
    ratio carries the resistances and the steady turn's ``m ax = -m r vy``.  White noise of
    ``noise`` x 20 N on each axle force and x 0.1 m/s^2 on ax (about 200 N on the force
    balance; the simulator's slip-ratio noise gives it 280 N).

    Returns ``(data, base, truth)``: the base file and the true vehicle.
    """
    base = load_vehicle("jaguar_s_type")
    truth = replace(_scaled_map(base, k_factor), tire=replace(base.tire, cp=0.6 * base.tire.cp))
    rng = np.random.default_rng(seed)
    n_per = 10
    levels = np.linspace(0.1, 1.0, 8) * np.radians(9.0)
    a_f = np.concatenate([np.full(n_per, a) + rng.normal(0.0, 2e-4, n_per) for a in levels])
    a_f = np.concatenate([a_f, -a_f])
    n = a_f.size
    z = np.zeros(n)
    d = TireData(alpha={"fl": a_f, "fr": a_f, "rl": 0.85 * a_f, "rr": 0.85 * a_f},
                 Fz={"fl": z + base.Fz_front, "fr": z + base.Fz_front,
                     "rl": z + base.Fz_rear, "rr": z + base.Fz_rear},
                 kappa={w: z for w in WHEELS}, delta=-0.8 * a_f, Ff=z, Fr=z, tau=None,
                 tau_source="none", mu_ref=None, seg_id=np.repeat(np.arange(16), n_per),
                 n_segments=16, combined=True, slip_cov={w: np.zeros((3, n)) for w in WHEELS},
                 slip_noise={}, vx=z + speed, ax=z, grade=z)
    lon = base.longitudinal
    resist = np.asarray(longitudinal_balance(d, base, lon.rolling_resistance,
                                             lon.drag_area)).ravel()
    lo, hi = z.copy(), z + 0.1
    for _ in range(40):  # bisection on the driven slip: sum Fx = m ax + resistances
        kap = 0.5 * (lo + hi)
        d = replace(d, kappa={"fl": z, "fr": z, "rl": kap, "rr": kap})
        f = _wheel_forces(d, truth, truth.tire.cp, truth.tire.l, MU)
        ff, fr, _ = (np.asarray(v).ravel() for v in _axle_outputs(d, truth, f))
        ay = (ff * np.cos(d.delta) + fr) / base.mass
        # steady turn: ax = -r vy with vy = vx tan(alpha_r) + b r and r = ay / vx
        ax = -ay * np.tan(d.alpha["rl"]) - base.b * ay**2 / speed**2
        more = np.asarray(_body_x_force(d, f)).ravel() > base.mass * ax + resist
        hi, lo = np.where(more, kap, hi), np.where(more, lo, kap)
    ff, fr = ff + rng.normal(0.0, 20.0 * noise, n), fr + rng.normal(0.0, 20.0 * noise, n)
    ax = ax + rng.normal(0.0, 0.1 * noise, n)
    return replace(d, Ff=ff, Fr=fr, ax=ax), base, truth


def _known(veh) -> tuple:
    """``stiffness_sd`` declaring the map's concrete point (mu 0.925) identified, exact."""
    return tuple(0.0 if abs(p.mu - 0.925) < 1e-9 else None
                 for p in veh.longitudinal.stiffness_map)


def _cpl2(veh) -> float:
    return veh.tire.cp * veh.tire.l**2


@pytest.fixture(scope="module")
def noisy():
    return _cornering()


def test_with_a_base_file_k_map_error_the_interval_holds(noisy):
    d, base, truth = noisy
    fit = fit_tire(d, base, _settings(), utilisation=_bound())
    p = fit.estimate("tire.cp_l2")
    st = fit.diagnostics["stiffness"]
    assert p.ci95[0] <= _cpl2(truth) <= p.ci95[1], (p, st)
    z = _settings().uncertainty.confidence_z
    assert abs(st["scale"] - K_FACTOR) <= z * st["scale_sd"], st
    assert any("base file's (not identified in this run)" in n for n in fit.notes)


def test_a_stiffness_sd_of_the_wrong_length_is_a_clear_error(noisy):
    from frictionlab.errors import UserInputError

    d, base, _truth = noisy
    with pytest.raises(UserInputError, match="stiffness_sd has 1 entries"):
        fit_tire(d, base, _settings(), utilisation=_bound(), stiffness_sd=(0.0,))


@pytest.mark.slow
def test_with_the_right_map_the_interval_is_as_wide_as_with_a_known_map():
    d, _base, truth = _cornering(k_factor=1.0)
    s = _settings()
    new = fit_tire(d, truth, s, utilisation=_bound()).estimate("tire.cp_l2")
    known = fit_tire(d, truth, s, utilisation=_bound(),
                     stiffness_sd=_known(truth)).estimate("tire.cp_l2")
    ratio = (new.ci95[1] - new.ci95[0]) / (known.ci95[1] - known.ci95[0])
    assert 0.8 < ratio < 1.25, ratio
    assert abs(new.value - known.value) < 0.5 * known.std_error
    assert new.ci95[0] <= _cpl2(truth) <= new.ci95[1]


@pytest.mark.slow
def test_an_identified_map_adds_its_uncertainty_by_the_two_step_correction():
    """The variance of ln cp l^2 grows by (d ln cp l^2 / d ln K)^2 sd_K^2 with the slope
    from refits with the concrete K moved by +-0.5 %.  The correction is the Gauss-Newton
    linearisation (weights held, residual curvature neglected), which the refit matches as
    the noise goes to zero: low noise here (1 N, 0.005 m/s^2)."""
    d, _base, truth = _cornering(k_factor=1.0, noise=0.05)
    s = _settings()
    rel_sd = 0.01
    sd = tuple(rel_sd if v == 0.0 else v for v in _known(truth))
    fit = fit_tire(d, truth, s, utilisation=_bound(), stiffness_sd=sd)
    st = fit.diagnostics["stiffness"]
    assert st["k_map"] == "identified" and not st["scale_fitted"]

    def refit(f):
        pts = tuple(StiffnessPoint(p.mu, p.K * (f if abs(p.mu - 0.925) < 1e-9 else 1.0))
                    for p in truth.longitudinal.stiffness_map)
        veh = replace(truth, longitudinal=replace(truth.longitudinal, stiffness_map=pts))
        return fit_tire(d, veh, s, utilisation=_bound(), stiffness_sd=_known(truth))

    h = 0.005
    slope = np.log(refit(1.0 + h).estimate("tire.cp_l2").value
                   / refit(1.0 - h).estimate("tire.cp_l2").value) / np.log((1 + h) / (1 - h))
    assert st["plug_in_rel_sd"] == pytest.approx(abs(slope) * rel_sd, rel=0.03)
    exact = refit(1.0).estimate("tire.cp_l2")
    p = fit.estimate("tire.cp_l2")
    assert p.value == exact.value  # the same fit; only the interval grows
    assert (p.std_error / p.value) ** 2 - (exact.std_error / exact.value) ** 2 == \
        pytest.approx(st["plug_in_rel_sd"] ** 2, rel=1e-6)


def _tire_data_of(name: str):
    """The tire-fit samples, base vehicle and peak utilisation of a simulated case, as
    :func:`frictionlab.identification.api.identify` builds them."""
    from identification_support import truth_settings
    from test_identification_intervals import CASES, case_truth, near_limit_scenario
    from test_identification_recovery import settings_for_truth

    from frictionlab.identification.segments import detect_segments
    from frictionlab.identification.tire import tire_data
    from frictionlab.identification.utilisation import peak_utilisation
    from frictionlab.logs import Log
    from frictionlab.simulator.engine import simulate_scenario
    from frictionlab.simulator.scenarios import build_scenario

    case = CASES[name]
    veh = case_truth(case)
    scn = (build_scenario("steady_state", veh) if case.scenario == "steady_state"
           else near_limit_scenario(veh))
    cols = {k: v for k, v in simulate_scenario(veh, scn, truth_settings(case.tire)).log.items()
            if k not in ("tau_a_ref", "tau_s", "tau_m", "mu_ref")}
    lg = Log.from_columns(cols)
    s = settings_for_truth()
    base = replace(load_vehicle("jaguar_s_type"), drive=case.drive)
    segs = detect_segments(lg, base, s, 0).of("steady_state")
    util = peak_utilisation([lg], base, s.tire.utilisation_percentile,
                            s.tire.utilisation_lowpass_hz, s.segments.min_speed)
    return tire_data([lg], segs, base, s), base, util, s, veh


@pytest.mark.slow
@pytest.mark.parametrize("name", ["brush_steady_state", "brush_fwd_limit"])
def test_simulated_k_map_error_misses_as_known_and_holds_with_the_fitted_scale(name):
    """The simulated Brush cars (seed 1) with the base file's map, 11 % stiffer than the
    truth's: taken as known it puts cp l^2 low by more than its sd (seed 1: -0.14 % at
    z -1.2 on the RWD car, -0.41 % at z -5.0 on the FWD car at its limit); with the fitted
    scale the interval holds and the scale's contains the true 0.9."""
    d, base, util, s, truth = _tire_data_of(name)
    t = _cpl2(truth)
    known = fit_tire(d, base, s, utilisation=util,
                     stiffness_sd=_known(base)).estimate("tire.cp_l2")
    assert known.value < t - known.std_error, known
    fit = fit_tire(d, base, s, utilisation=util)
    p = fit.estimate("tire.cp_l2")
    assert p.ci95[0] <= t <= p.ci95[1], p
    st = fit.diagnostics["stiffness"]
    ratio = truth.longitudinal.stiffness_map[-1].K / base.longitudinal.stiffness_map[-1].K
    assert st["k_map"] == "base file" and st["x_balance"]
    assert abs(st["scale"] - ratio) <= s.uncertainty.confidence_z * st["scale_sd"], st
