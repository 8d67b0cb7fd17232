"""The lateral tire's load sensitivity: ``stiffness_load_exponent`` (p) and
``trail_load_exponent`` (q) -- the scaling law, the plant, the config keys, the
``turn_accel`` segments and the recovery of known exponents from noisy data."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from lateral_tire_support import WHEELS, vehicle_yaml

from frictionlab.config import ConfigError, load_dataclass, load_vehicle, resolve_config
from frictionlab.identification.common import make_estimate
from frictionlab.identification.load_sensitivity import fit_load_sensitivity
from frictionlab.identification.results import FitResult
from frictionlab.identification.segments import detect_segments
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.identification.tire import TireData, lateral_tire_model, lateral_trail_model
from frictionlab.io.record import Log
from frictionlab.models.lateral_plant import WheelInputs, aligning_moment_model
from frictionlab.models.lateral_tire import LOAD_RATIO_FLOOR, load_scaled


def _settings() -> IdentificationSettings:
    return load_dataclass(resolve_config("default", "identification"), IdentificationSettings)


def test_load_scaling_law():
    assert load_scaled(5.0, 1000.0, 800.0, None) == 5.0  # no exponent: the value itself
    assert float(load_scaled(5.0, 800.0, 800.0, 0.7)) == pytest.approx(5.0, rel=1e-15)
    assert float(load_scaled(5.0, 1.21 * 800.0, 800.0, 0.5)) == pytest.approx(5.5, rel=1e-12)
    # a lifting wheel keeps a positive value: the load ratio is floored
    assert float(load_scaled(5.0, -100.0, 800.0, 1.0)) == pytest.approx(5.0 * LOAD_RATIO_FLOOR)


def _plant(veh, fz_front: float, fz_rear: float, alpha: float = 0.02):
    wheels = WheelInputs((0.0,) * 4, (fz_front, fz_front, fz_rear, fz_rear))
    _, h = aligning_moment_model(alpha, 0.9, 20.0, 0.1, alpha + 0.005, 0.0, wheels, veh)
    return np.asarray(ca.DM(h)).ravel()  # (Fyf + Fyr, tau_a)


def test_plant_with_zero_exponents_is_the_plant_without(tmp_path):
    base = load_vehicle(vehicle_yaml(tmp_path, "  trail_front: 0.04\n  trail_shape_C: 1.6\n"))
    zero = replace(base, lateral_tire=replace(base.lateral_tire, stiffness_load_exponent=0.0,
                                              trail_load_exponent=0.0))
    for ff in (0.9, 1.0, 1.1):
        np.testing.assert_allclose(_plant(zero, ff * base.Fz_front, base.Fz_rear),
                                   _plant(base, ff * base.Fz_front, base.Fz_rear), rtol=1e-12)


def test_a_heavier_front_raises_the_moment_by_the_trail_exponent(tmp_path):
    base = load_vehicle(vehicle_yaml(tmp_path, "  trail_front: 0.04\n  trail_shape_C: 1.6\n"))
    q = replace(base, lateral_tire=replace(base.lateral_tire, trail_load_exponent=1.0))
    fz = base.Fz_front
    # the same slip angle, 10 % more front load (braking): with q = 1 the trail at zero
    # slip grows 10 %; the moment's ratio to the q = 0 model is the trail's at this slip
    up, up0 = _plant(q, 1.1 * fz, base.Fz_rear), _plant(base, 1.1 * fz, base.Fz_rear)
    assert up[1] / up0[1] == pytest.approx(1.1, rel=1e-9)
    np.testing.assert_allclose(up[0], up0[0], rtol=1e-12)  # the force does not change
    # at the static load the exponent does nothing
    np.testing.assert_allclose(_plant(q, fz, base.Fz_rear), _plant(base, fz, base.Fz_rear),
                               rtol=1e-12)


def test_the_trail_exponent_needs_a_trail(tmp_path):
    path = vehicle_yaml(tmp_path, "  trail_load_exponent: 1.0\n")
    with pytest.raises(ConfigError, match="trail_front.*trail_load_exponent"):
        load_vehicle(path)


def test_turns_under_drive_and_brake_are_found_apart_from_steady_cornering(simulated):
    s = _settings()
    veh, res = simulated("turn_throttle_brake", vehicle="test_truth", tire="brush")
    rep = detect_segments(Log.from_columns(dict(res.log)), veh, s)
    turns = rep.of("turn_accel")
    assert len(turns) >= 4  # throttle and brake, left and right
    ax = np.asarray(res.log["ax"])
    for g in turns:
        assert np.mean(np.abs(ax[g.start:g.stop])) > s.segments.turn_min_ax
    # the kinds are disjoint: no sample is fitted twice
    for log_name in ("turn_throttle_brake", "steady_state"):
        _, r = simulated(log_name, vehicle="test_truth", tire="brush")
        rep = detect_segments(Log.from_columns(dict(r.log)), veh, s)
        for g in rep.of("turn_accel"):
            for h in rep.of("steady_state"):
                assert g.stop <= h.start or h.stop <= g.start, (g, h)
    # a straight acceleration has no turn
    _, straight = simulated("straight_accel_concrete", vehicle="test_truth", tire="brush")
    rep = detect_segments(Log.from_columns(dict(straight.log)), veh, s)
    assert not rep.of("turn_accel") and "turn_accel" in rep.missing


def _synthetic(veh, p: float, q: float, t0: float, ct: float, seed: int = 4) -> TireData:
    """Axle forces and front moment of the similarity tire with known exponents: 24
    segments of held slip (1-5 deg), the front loads moved together by -10, 0, +10 %
    (drive, cruise, brake) and left/right by a lateral transfer growing with the slip;
    noise 40 N on the forces, 1.5 N m on the moment."""
    rng = np.random.default_rng(seed)
    rows = []
    seg = 0
    for level in np.radians([1.0, 2.0, 3.5, 5.0]):
        for sign in (1.0, -1.0):
            for dlong in (-0.1, 0.0, 0.1):
                n = 15
                a_f = sign * level + rng.normal(0.0, 2e-4, n)
                dlat = 0.3 * level / np.radians(5.0)
                fzf, fzr = veh.Fz_front * (1 + dlong), veh.Fz_rear * (1 - 0.8 * dlong)
                rows.append({"alpha_fl": a_f, "alpha_fr": a_f, "alpha_rl": 0.9 * a_f,
                             "alpha_rr": 0.9 * a_f,
                             "Fz_fl": np.full(n, fzf * (1 - sign * dlat)),
                             "Fz_fr": np.full(n, fzf * (1 + sign * dlat)),
                             "Fz_rl": np.full(n, fzr * (1 - sign * dlat)),
                             "Fz_rr": np.full(n, fzr * (1 + sign * dlat)),
                             "seg": np.full(n, seg)})
                seg += 1
    cat = {k: np.concatenate([r[k] for r in rows]) for k in rows[0]}
    n = len(cat["seg"])
    z = np.zeros(n)
    d = TireData(alpha={w: cat[f"alpha_{w}"] for w in WHEELS},
                 Fz={w: cat[f"Fz_{w}"] for w in WHEELS}, kappa={w: z for w in WHEELS},
                 delta=z + 0.02, Ff=z, Fr=z, tau=z, tau_source="tau_a_ref", mu_ref=z + 0.9,
                 seg_id=cat["seg"], n_segments=seg, combined=False,
                 slip_cov={w: np.zeros((3, n)) for w in WHEELS}, slip_noise={})
    lt = veh.lateral_tire
    mu = ca.DM(d.mu_ref)
    ff, fr = lateral_tire_model(d, veh, lt.C_alpha_front, lt.C_alpha_rear, lt.shape_C,
                                lt.curvature_E, mu, load_exponent=p)
    tau = lateral_trail_model(d, veh, lt.C_alpha_front, mu, t0, ct, load_exponents=(p, q))
    return replace(d, Ff=np.asarray(ff).ravel() + rng.normal(0.0, 40.0, n),
                   Fr=np.asarray(fr).ravel() + rng.normal(0.0, 40.0, n),
                   tau=np.asarray(tau).ravel() + rng.normal(0.0, 1.5, n))


def _fit_result(name: str, values: dict) -> FitResult:
    ests = tuple(make_estimate(k, v, 0.0, "-", 1.96, 1, 1, 0.0, None) for k, v in values.items())
    return FitResult(name, ests, True, "Solve_Succeeded", 1, 0.0, {}, 1, 1)


@pytest.mark.slow  # two small IPOPT fits (~2 s)
def test_known_exponents_are_recovered_from_noisy_data(tmp_path):
    veh = load_vehicle(vehicle_yaml(tmp_path, ""))
    p_true, q_true, t0, ct = 0.45, 0.9, 0.04, 1.6
    d = _synthetic(veh, p_true, q_true, t0, ct)
    lt = veh.lateral_tire
    # start from stiffnesses and a trail 10 % off, as the steady-state fits would give
    lateral = _fit_result("lateral_tire", {"lateral_tire.C_alpha_front": 1.1 * lt.C_alpha_front,
                                           "lateral_tire.C_alpha_rear": 0.9 * lt.C_alpha_rear})
    trail = _fit_result("lateral_trail", {"lateral_tire.trail_front": 1.1 * t0,
                                          "lateral_tire.trail_shape_C": 1.5})
    fit = fit_load_sensitivity(d, 8, veh, _settings(), lateral, trail)
    assert fit.diagnostics["load_sensitivity"]["written"], fit.notes
    p = fit.estimate("lateral_tire.stiffness_load_exponent")
    q = fit.estimate("lateral_tire.trail_load_exponent")
    # within the fit's own 95 % interval, and that interval is informative
    for est, true in ((p, p_true), (q, q_true)):
        assert est.ci95[0] <= true <= est.ci95[1], (est, true)
        assert est.ci95[1] - est.ci95[0] < 0.5, est
    assert fit.estimate("lateral_tire.C_alpha_front").value == pytest.approx(lt.C_alpha_front,
                                                                             rel=0.02)
    assert fit.estimate("lateral_tire.trail_front").value == pytest.approx(t0, rel=0.03)


@pytest.mark.slow  # a tire identification (~10 s)
def test_without_the_road_friction_reference_undetermined_exponents_are_not_written():
    """As on a real car: no ``mu_ref`` in any log, so mu is refitted with the exponents.
    From a steady-state and a turn log alone the stiffness exponent is then confounded
    with mu (measured p 0.06 +- 0.14, q 0.93 +- 0.26): reported, marked not identifiable,
    not written -- and the identification still succeeds."""
    from identification_support import truth_log
    from test_identification_recovery import settings_for_truth

    from frictionlab.identification.api import identify
    from frictionlab.identification.load_sensitivity import EXPONENT_MAX_CI

    def blind(lg):
        return Log.from_columns({k: np.asarray(lg[k]) for k in lg.columns if k != "mu_ref"})

    logs = [blind(truth_log(sc, tire="magic_formula"))
            for sc in ("steady_state", "turn_throttle_brake")]
    res = identify(logs, load_vehicle("jaguar_s_type"), settings_for_truth(), only="tire")
    lt = res.vehicle.lateral_tire
    assert lt is not None
    fit = res.fit("lateral_load_sensitivity")
    written = fit.diagnostics["load_sensitivity"]["written"]
    assert (lt.stiffness_load_exponent is not None) == written
    for name in ("stiffness_load_exponent", "trail_load_exponent"):
        est = res.parameter(f"lateral_tire.{name}")
        narrow = est.ci95[1] - est.ci95[0] < EXPONENT_MAX_CI
        assert written <= narrow, est  # nothing undetermined is written
    assert any(n.startswith("lateral tire load sensitivity") for n in res.notes)
