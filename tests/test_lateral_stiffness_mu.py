"""The friction-scaled cornering stiffness of the lateral tire (issue 13):
``C_alpha(mu) = C_alpha (mu / stiffness_mu_fit)^stiffness_mu_exponent``.

Physics: unchanged at ``mu_fit``, the power law elsewhere, mu floored; without the exponent
the plant's expressions are identical to the constant-stiffness ones (symbolically, not just
numerically).  The slide cap / gate angle uses the same stiffness.  Identification rule: the
log-log slope of the identified magic_formula K(mu) points, None otherwise.
"""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from lateral_tire_support import vehicle_yaml

from frictionlab.config import ConfigError, load_dataclass, load_vehicle
from frictionlab.identification.api import BASE_SOURCE, stiffness_mu_exponent
from frictionlab.models.lateral_plant import (
    WheelInputs,
    aligning_moment_model,
    force_only_model,
    front_peak_slip_angle,
    lateral_tire_stiffness,
    wheel_loads,
)
from frictionlab.models.lateral_tire import (
    MU_STIFFNESS_FLOOR,
    cornering_stiffness,
    peak_normalised_slip,
    similarity_lateral_force,
)
from frictionlab.models.parameters import LateralTireParameters, StiffnessPoint, VehicleParameters

VEH = load_vehicle("jaguar_s_type")
LT = LateralTireParameters("similarity", 52e3, 51e3, 1.65, 0.0, trail_front=0.04,
                           trail_shape_C=1.8)
LT_MU = replace(LT, stiffness_mu_exponent=0.5, stiffness_mu_fit=0.925)


def _num(x) -> float:
    return float(ca.evalf(x))


def test_stiffness_unchanged_at_mu_fit_and_scales_as_the_power_law():
    """C(mu_fit) = C_alpha to 1e-12 relative; C(mu)/C(mu_fit) = (mu/mu_fit)^n to 1e-12 for
    n in {0.5, 1}; below the floor the stiffness is that of the floor."""
    c0, mu_fit = 52e3, 0.925
    for n in (0.5, 1.0):
        assert _num(cornering_stiffness(c0, mu_fit, n, mu_fit)) == pytest.approx(c0, rel=1e-12)
        for mu in (0.175, 0.375, 1.2):
            assert _num(cornering_stiffness(c0, mu, n, mu_fit)) == pytest.approx(
                c0 * (mu / mu_fit) ** n, rel=1e-12)
    # at mu 0.175 and n 0.5 the stiffness is 43.5 % of the concrete one (a real change)
    assert _num(cornering_stiffness(c0, 0.175, 0.5, mu_fit)) / c0 == pytest.approx(
        math.sqrt(0.175 / 0.925), rel=1e-12)
    floor = _num(cornering_stiffness(c0, MU_STIFFNESS_FLOOR, 0.5, mu_fit))
    assert _num(cornering_stiffness(c0, 0.0, 0.5, mu_fit)) == floor
    assert _num(cornering_stiffness(c0, -0.3, 0.5, mu_fit)) == floor > 0.0


def test_without_exponent_the_stiffness_is_the_constant_itself():
    """exponent None returns the very C_alpha object, numbers or symbols."""
    mu = ca.SX.sym("mu")
    assert cornering_stiffness(52e3, mu) == 52e3
    c = ca.SX.sym("c")
    assert cornering_stiffness(c, mu) is c
    assert lateral_tire_stiffness(mu, replace(VEH, lateral_tire=LT)) == (52e3, 51e3)


def _plant(lt, model):
    a, mu = ca.SX.sym("a"), ca.SX.sym("mu")
    w = WheelInputs((0.0, 0.01, 0.0, 0.01), wheel_loads(VEH, 0.5, 2.0, True))
    f, h = model(a, mu, 20.0, 0.2, 0.02, 0.01, w, replace(VEH, lateral_tire=lt))
    return ca.Function("p", [a, mu], [f, h]), str(f), str(h)


@pytest.mark.parametrize("model", [force_only_model, aligning_moment_model])
def test_none_gives_the_identical_expression(model):
    """A tire with the exponent's keys absent gives the same printed expression as one built
    without them (the default), and differs from the scaled one away from mu_fit."""
    _, f0, h0 = _plant(LT, model)
    _, f1, h1 = _plant(replace(LT, stiffness_mu_exponent=None, stiffness_mu_fit=None), model)
    assert (f0, h0) == (f1, h1)
    fn0, _, _ = _plant(LT, model)
    fn, _, _ = _plant(LT_MU, model)
    # at mu_fit the scaled plant equals the constant one (1e-9 relative)
    for out0, out in zip(fn0(0.03, 0.925), fn(0.03, 0.925), strict=True):
        np.testing.assert_allclose(np.asarray(out), np.asarray(out0), rtol=1e-9)
    # pure small slip (no kappa, r, delta: alpha_r = alpha_f) at mu 0.175: the axle force
    # is softer by sqrt(0.175/0.925) = 0.435 (1 % relative; the curve's own nonlinearity at
    # alpha 0.001 rad is below that)
    w = WheelInputs((0.0,) * 4, wheel_loads(VEH, 0.0, 0.0, False))
    fy0, fy1 = (_num(model(1e-3, 0.175, 20.0, 0.0, 0.0, 0.0, w,
                           replace(VEH, lateral_tire=lt))[1][0]) for lt in (LT, LT_MU))
    assert fy1 / fy0 == pytest.approx(math.sqrt(0.175 / 0.925), rel=0.01)


def test_peak_slip_angle_uses_the_scaled_stiffness():
    """The slide cap / gate angle is atan(u* mu Fz / C(mu)): at mu_fit unchanged, at mu 0.175
    tan of it larger by sqrt(0.925/0.175) (1e-12 relative), and the force curve peaks there
    (dFy/dalpha = 0 to 1e-6 of the slope at zero slip)."""
    v0, v1 = replace(VEH, lateral_tire=LT), replace(VEH, lateral_tire=LT_MU)
    assert _num(front_peak_slip_angle(0.925, v1)) == pytest.approx(
        _num(front_peak_slip_angle(0.925, v0)), rel=1e-12)
    t0, t1 = (math.tan(_num(front_peak_slip_angle(0.175, v))) for v in (v0, v1))
    assert t1 / t0 == pytest.approx(math.sqrt(0.925 / 0.175), rel=1e-12)
    us = peak_normalised_slip(1.65, 0.0)
    assert t1 == pytest.approx(us * 0.175 * VEH.Fz_front
                               / (52e3 * math.sqrt(0.175 / 0.925)), rel=1e-12)
    a = ca.SX.sym("a")
    c = _num(lateral_tire_stiffness(0.175, v1)[0])
    dfy = ca.Function("d", [a], [ca.jacobian(similarity_lateral_force(
        a, 0.175, VEH.Fz_front, c, 1.65, 0.0), a)])
    assert abs(float(dfy(math.atan(t1)))) < 1e-6 * c


def _vehicle_yaml(tmp_path, extra: str) -> str:
    return vehicle_yaml(tmp_path, extra)


def test_exponent_keys_are_optional_and_come_in_pairs(tmp_path):
    """Absent: None (current files stay valid); both: loaded; one alone: a ConfigError naming
    the missing key."""
    veh = load_dataclass(_vehicle_yaml(tmp_path, ""), VehicleParameters)
    assert veh.lateral_tire.stiffness_mu_exponent is None
    veh = load_dataclass(_vehicle_yaml(tmp_path, "  stiffness_mu_exponent: 0.5\n"
                                                 "  stiffness_mu_fit: 0.925\n"),
                         VehicleParameters)
    assert (veh.lateral_tire.stiffness_mu_exponent, veh.lateral_tire.stiffness_mu_fit) == (
        0.5, 0.925)
    with pytest.raises(ConfigError, match="lateral_tire.stiffness_mu_fit"):
        load_dataclass(_vehicle_yaml(tmp_path, "  stiffness_mu_exponent: 0.5\n"),
                       VehicleParameters)


# ---- the identification rule ------------------------------------------------------------
MUS = (0.175, 0.375, 0.925)


def _map(n: float, k_ref: float = 111.6e3, noise=(0.0, 0.0, 0.0)):
    return tuple(StiffnessPoint(mu=m, K=k_ref * (m / 0.925) ** n * math.exp(e))
                 for m, e in zip(MUS, noise, strict=True))


def test_exponent_is_the_log_log_slope_of_identified_points():
    """Exact power law: n recovered to 1e-12; with +-2 % scatter it is the least-squares
    slope (np.polyfit reference, 1e-12) and within 0.05 of the truth; the MF truth's map of
    the issue (48.5 / 70.8 / 111.6 kN) gives 0.50 +- 0.01."""
    src = ("log a", "log b", "log c")
    for n in (0.3, 0.5, 1.0):
        assert stiffness_mu_exponent(_map(n), src, "magic_formula") == pytest.approx(
            n, rel=1e-12)
    noisy = _map(0.5, noise=(0.02, -0.02, 0.01))
    ref = np.polyfit(np.log(MUS), np.log([p.K for p in noisy]), 1)[0]
    got = stiffness_mu_exponent(noisy, src, "magic_formula")
    assert got == pytest.approx(ref, rel=1e-12) and abs(got - 0.5) < 0.05
    issue = tuple(StiffnessPoint(m, k) for m, k in zip(MUS, (48.5e3, 70.8e3, 111.6e3),
                                                      strict=True))
    assert stiffness_mu_exponent(issue, src, "magic_formula") == pytest.approx(0.50, abs=0.01)


def test_exponent_needs_two_identified_magic_formula_points():
    """Base points are ignored (one identified point left: None); the brush curve: None; no
    sources (no longitudinal fit): None; a slope outside [0, 2]: None."""
    m = _map(0.5)
    assert stiffness_mu_exponent(m, ("log a", BASE_SOURCE, BASE_SOURCE), "magic_formula") is None
    two = stiffness_mu_exponent(m, ("log a", BASE_SOURCE, "log c"), "magic_formula")
    assert two == pytest.approx(0.5, rel=1e-12)
    assert stiffness_mu_exponent(m, ("log a", "log b", "log c"), "brush") is None
    assert stiffness_mu_exponent(m, (), "magic_formula") is None
    assert stiffness_mu_exponent(_map(-0.2), ("a", "b", "c"), "magic_formula") is None
