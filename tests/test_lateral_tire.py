"""The similarity lateral tire (``vehicle.lateral_tire``): physics, the force-only plant's
new path, and the identification's per-axle fit and family choice.

Physics: slope at zero slip = C_alpha, peak = mu Fz at the peak angle, odd symmetry,
combined slip equal to pure slip at kappa = 0, CasADi derivative against central
differences; without the block the force-only plant is the Brush one; the fit recovers
per-axle stiffnesses from noisy axle forces and keeps the Brush on Brush data.
"""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from lateral_tire_support import axle_samples

from frictionlab.config import load_dataclass, load_vehicle, resolve_config
from frictionlab.errors import UserInputError
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.identification.tire import (
    LATERAL_TIRE_SHAPE,
    TireData,
    fit_lateral_tire,
    fit_tire,
    lateral_tire_model,
    tire_model,
)
from frictionlab.models.lateral_plant import (
    WheelInputs,
    force_measurement_model,
    force_only_model,
    front_peak_slip_angle,
    lateral_model,
    wheel_loads,
)
from frictionlab.models.lateral_tire import (
    peak_normalised_slip,
    peak_slip_angle,
    similarity_combined_slip,
    similarity_lateral_force,
)
from frictionlab.models.parameters import LateralTireParameters

VEH = load_vehicle("jaguar_s_type")
CA, C, E, MU, FZ = 60e3, 1.65, -0.5, 0.9, 4500.0  # N/rad, -, -, -, N


def _num(x) -> float:
    return float(ca.evalf(x))


def test_slope_at_zero_slip_is_the_cornering_stiffness():
    """-dFy/dalpha at alpha = 0 equals C_alpha to 1e-12 relative, whatever mu."""
    a = ca.SX.sym("a")
    for mu in (0.3, 0.9, 1.2):
        slope = ca.Function("s", [a], [ca.jacobian(similarity_lateral_force(a, mu, FZ, CA, C,
                                                                            E), a)])
        assert -float(slope(0.0)) == pytest.approx(CA, rel=1e-12)


@pytest.mark.parametrize("shape_c, curv_e", [(1.3, -1.0), (1.65, 0.0), (1.9, 0.5)])
def test_peak_is_mu_fz_at_the_peak_angle(shape_c, curv_e):
    """|Fy| = mu Fz at peak_slip_angle (1e-10 relative) and nowhere above it on a 2000-point
    grid to 30 deg (1e-12)."""
    ap = _num(peak_slip_angle(MU, FZ, CA, shape_c, curv_e))
    assert -_num(similarity_lateral_force(ap, MU, FZ, CA, shape_c, curv_e)) == pytest.approx(
        MU * FZ, rel=1e-10)
    grid = np.linspace(0.0, math.radians(30.0), 2000)
    fy = -np.asarray(ca.evalf(similarity_lateral_force(ca.DM(grid), MU, FZ, CA, shape_c,
                                                       curv_e))).ravel()
    assert np.max(fy) <= MU * FZ * (1.0 + 1e-12)
    assert peak_normalised_slip(shape_c, curv_e) > 0.0


def test_force_is_odd_and_opposes_the_slip_angle():
    for a in (0.01, 0.05, 0.2):
        fp, fm = (_num(similarity_lateral_force(s * a, MU, FZ, CA, C, E)) for s in (1, -1))
        assert fp < 0.0 and fm == pytest.approx(-fp, rel=1e-14)


def test_peak_needs_a_shape_factor_above_one():
    with pytest.raises(UserInputError, match="1 < C < 2"):
        peak_normalised_slip(1.0, 0.0)


@pytest.mark.parametrize("alpha", [0.0, 0.02, -0.07, 0.3])
def test_combined_slip_at_zero_kappa_is_pure_slip(alpha):
    """Fy of the combined model at kappa = 0 equals the pure-slip force (1e-12 relative,
    1e-9 N absolute), Fx = 0."""
    fx, fy = similarity_combined_slip(0.0, alpha, MU, FZ, CA, C, E, 150e3)
    assert _num(fy) == pytest.approx(_num(similarity_lateral_force(alpha, MU, FZ, CA, C, E)),
                                     rel=1e-12, abs=1e-9)
    assert _num(fx) == pytest.approx(0.0, abs=1e-9)


def test_combined_slip_stays_inside_the_friction_circle_and_sheds_lateral_force():
    """Driving slip lowers |Fy| at a fixed slip angle and |F| <= mu Fz (1e-12)."""
    fx, fy = (np.asarray(ca.evalf(v)).ravel() for v in similarity_combined_slip(
        ca.DM(np.linspace(0.0, 0.2, 50)), 0.05, MU, FZ, CA, C, E, 150e3))
    assert np.all(np.diff(np.abs(fy)) < 0.0)
    assert np.all(np.hypot(fx, fy) <= MU * FZ * (1.0 + 1e-12))


def test_derivatives_match_central_differences():
    """d(Fx, Fy)/d(kappa, alpha, mu) of CasADi against central differences (h = 1e-6,
    agreement 1e-5 relative to the largest entry)."""
    x = ca.SX.sym("x", 3)
    out = ca.vertcat(*similarity_combined_slip(x[0], x[1], x[2], FZ, CA, C, E, 150e3))
    f = ca.Function("f", [x], [out])
    jac = ca.Function("j", [x], [ca.jacobian(out, x)])
    for p in ([0.01, 0.03, 0.9], [-0.02, -0.08, 0.6], [0.0, 0.15, 1.1]):
        p = np.asarray(p)
        h = 1e-6
        fd = np.column_stack([(np.asarray(f(p + h * e)) - np.asarray(f(p - h * e))).ravel()
                              / (2 * h) for e in np.eye(3)])
        j = np.asarray(jac(p))
        assert np.max(np.abs(j - fd)) <= 1e-5 * np.max(np.abs(j))


def test_zero_slip_is_finite_and_differentiable():
    x = ca.SX.sym("x", 2)
    out = ca.vertcat(*similarity_combined_slip(x[0], x[1], MU, FZ, CA, C, E, 150e3))
    j = np.asarray(ca.Function("j", [x], [ca.jacobian(out, x)])([0.0, 0.0]))
    assert np.all(np.isfinite(j))
    assert j[1, 1] == pytest.approx(-CA, rel=1e-12) and j[0, 0] == pytest.approx(150e3, rel=1e-12)


# ---- the force-only plant's new path ----------------------------------------------------
def _wheels(ay=2.0):
    return WheelInputs((0.0, 0.01, 0.0, 0.01), wheel_loads(VEH, 0.5, ay, True))


def test_without_the_block_the_force_only_plant_is_the_brush_one():
    """force_only_model = (lateral_model f, force_measurement_model h) exactly (0 difference)."""
    args = (0.03, 0.8, 20.0, 0.2, 0.02)
    f, h = force_only_model(*args, 0.01, _wheels(), VEH)
    f0, _ = lateral_model(*args, 0.01, _wheels(), VEH)
    h0 = force_measurement_model(*args, _wheels(), VEH)
    assert _num(f) == _num(f0)
    assert np.array_equal(np.asarray(ca.evalf(h)), np.asarray(ca.evalf(h0)))


def test_with_the_block_axle_forces_use_the_per_axle_stiffness():
    """At small slip, no drive slip, the lateral-force row is -(2 C_f alpha_f cos(delta) +
    2 C_r alpha_r) to 1e-3 relative (alpha 0.1 deg: the curve's bend is 1e-5)."""
    lt = LateralTireParameters("similarity", 30e3, 70e3, 1.65, 0.0)
    veh = replace(VEH, lateral_tire=lt)
    w = WheelInputs((0.0,) * 4, wheel_loads(VEH, 0.0, 0.0, False))
    a_f, r, vx, delta = math.radians(0.1), 0.01, 20.0, 0.002
    _, h = force_only_model(a_f, 0.9, vx, r, delta, 0.0, w, veh)
    a_r = a_f + delta - (VEH.a + VEH.b) * r / vx
    expected = -(2 * lt.C_alpha_front * a_f * math.cos(delta) + 2 * lt.C_alpha_rear * a_r)
    assert float(ca.evalf(h[0])) == pytest.approx(expected, rel=1e-3)
    ap = _num(front_peak_slip_angle(0.9, veh))
    assert ap == pytest.approx(math.atan(peak_normalised_slip(1.65, 0.0) * 0.9 * VEH.Fz_front
                                         / 30e3), rel=1e-12)


# ---- identification ---------------------------------------------------------------------
def _settings() -> IdentificationSettings:
    return load_dataclass(resolve_config("default", "identification"), IdentificationSettings)


def _axle_data(seed: int = 5, alpha_max_deg: float = 7.0) -> TireData:
    """Steady-state samples up to alpha_max_deg front slip, mu_ref 1 (forces zero)."""
    return axle_samples(VEH, seed, alpha_max_deg)


def _with_forces(d: TireData, ff, fr, noise: float, seed: int = 9) -> TireData:
    rng = np.random.default_rng(seed)
    n = len(d.delta)
    return replace(d, Ff=np.asarray(ff).ravel() + rng.normal(0.0, noise, n),
                   Fr=np.asarray(fr).ravel() + rng.normal(0.0, noise, n))


def _per_axle_case(settings):
    """Similarity axle forces, front 36 / rear 60 kN/rad per tire, 150 N noise, and the
    Brush fit to them."""
    d = _axle_data()
    c, e = LATERAL_TIRE_SHAPE
    ff, fr = lateral_tire_model(d, VEH, 36e3, 60e3, c, e, ca.DM(d.mu_ref))
    d = _with_forces(d, ca.evalf(ff), ca.evalf(fr), 150.0)
    return d, fit_tire(d, VEH, settings)


@pytest.mark.slow
def test_fit_recovers_per_axle_stiffness_and_is_chosen():
    """Similarity axle forces with a front 0.6x as stiff as the rear (36 / 60 kN/rad per
    tire, neither the Jaguar's 33 kN/rad), 150 N noise: both stiffnesses within 2 % and
    inside their 95 % intervals, and the family beats the one-stiffness Brush."""
    settings = _settings()
    d, brush = _per_axle_case(settings)
    fit = fit_lateral_tire(d, VEH, settings, brush)
    for name, true in (("lateral_tire.C_alpha_front", 36e3), ("lateral_tire.C_alpha_rear",
                                                               60e3)):
        est = fit.estimate(name)
        assert est.value == pytest.approx(true, rel=0.02)
        assert est.ci95[0] <= true <= est.ci95[1]
    fam = fit.diagnostics["family"]
    assert fam["chosen"] == "similarity" and fam["similarity_rms_N"] < 200.0  # noise 150 N


def test_an_unconverged_lateral_tire_fit_keeps_the_brush_and_does_not_fail():
    """The similarity fit is optional: stopped at its iteration limit (max_iter 1) it
    returns unconverged, is not chosen whatever its residual, and says why."""
    settings = _settings()
    d, brush = _per_axle_case(settings)
    few = replace(settings, tire=replace(settings.tire, max_iter=1))
    fit = fit_lateral_tire(d, VEH, few, brush)
    assert not fit.success
    assert fit.diagnostics["family"]["chosen"] == "brush"
    assert any("IPOPT did not converge" in n for n in fit.notes)


@pytest.mark.slow
def test_brush_data_keep_the_brush():
    """Brush axle forces (the Jaguar's tire, 150 N noise): the similarity fit is not 5 %
    better, so the family stays Brush."""
    settings = _settings()
    d = _axle_data(alpha_max_deg=12.0)
    ff, fr, _ = tire_model(d, VEH, VEH.tire.cp, VEH.tire.l, ca.DM(d.mu_ref))
    d = _with_forces(d, ca.evalf(ff), ca.evalf(fr), 150.0)
    fit = fit_lateral_tire(d, VEH, settings, fit_tire(d, VEH, settings))
    fam = fit.diagnostics["family"]
    assert fam["chosen"] == "brush", fam
