"""The similarity tire's pneumatic trail (``lateral_tire.trail_front``, ``trail_shape_C``):
physics, the aligning-moment plant and EKF path, the parameter record, and the trail fit.

Physics: ``t(0) = t0`` (moment slope ``t0 C_alpha``), the trail's zero at the force peak for
every mu and load, odd symmetry of ``Mz``, combined slip equal to pure slip at kappa = 0,
CasADi derivatives against central differences.  Without a trail the aligning-moment plant
and the EKF step are the Brush ones exactly; the fit recovers ``(t0, Ct)`` from a noisy
moment and writes nothing without a moment.
"""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from lateral_tire_support import axle_samples, vehicle_yaml

from frictionlab.config import ConfigError, load_dataclass, load_vehicle, resolve_config
from frictionlab.errors import UserInputError
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.identification.tire import (
    LATERAL_TIRE_SHAPE,
    TireData,
    fit_lateral_tire,
    fit_lateral_trail,
    fit_tire,
    lateral_tire_model,
    lateral_trail_model,
)
from frictionlab.models.lateral_plant import (
    WheelInputs,
    aligning_moment_model,
    force_only_model,
    lateral_model,
    wheel_loads,
)
from frictionlab.models.lateral_tire import (
    peak_slip_angle,
    similarity_aligning_moment,
    similarity_combined_moment,
    similarity_combined_slip,
    similarity_trail,
    trail_slope,
)
from frictionlab.models.parameters import LateralTireParameters, VehicleParameters

VEH = load_vehicle("jaguar_s_type")
CA, C, E, FZ, T0, CT = 50e3, 1.65, 0.0, 4500.0, 0.04, 1.8  # N/rad, -, -, N, m, -


def _num(x) -> float:
    return float(ca.evalf(x))


def test_trail_at_zero_slip_is_t0_and_sets_the_moment_slope():
    """t(0) = t0 exactly; dMz/dalpha at 0 = t0 C_alpha to 1e-12 relative, for any mu."""
    assert _num(similarity_trail(0.0, T0, CT, trail_slope(CT, C, E))) == T0
    a = ca.SX.sym("a")
    for mu in (0.2, 0.9):
        mz = similarity_aligning_moment(a, mu, FZ, CA, C, E, T0, CT)
        slope = float(ca.Function("s", [a], [ca.jacobian(mz, a)])(0.0))
        assert slope == pytest.approx(T0 * CA, rel=1e-12)


@pytest.mark.parametrize("mu, fz", [(0.175, 3000.0), (0.5, 4500.0), (0.925, 6500.0)])
def test_trail_vanishes_at_the_force_peak(mu, fz):
    """Mz = 0 at the force-peak angle (|Mz| < 1e-9 N m), > 0 at 0.9 of it, < 0 at 1.1: the
    zero crossing moves with mu Fz like the peak."""
    ap = _num(peak_slip_angle(mu, fz, CA, C, E))
    def mz(a):
        return _num(similarity_aligning_moment(a, mu, fz, CA, C, E, T0, CT))
    assert abs(mz(ap)) < 1e-9
    assert mz(0.9 * ap) > 0.0 > mz(1.1 * ap)


def test_trail_tends_to_its_negative_limit():
    """Far beyond the peak t -> t0 cos(Ct pi/2) (within 1e-3 t0 at u = 1e4)."""
    t = _num(similarity_trail(1e4, T0, CT, trail_slope(CT, C, E)))
    assert t == pytest.approx(T0 * math.cos(CT * math.pi / 2.0), abs=1e-3 * T0)


def test_moment_is_odd_in_the_slip_angle():
    """Mz(-alpha) = -Mz(alpha) to 1e-12 relative over 0.1-15 deg."""
    for deg in (0.1, 2.0, 6.0, 15.0):
        a = math.radians(deg)
        p = _num(similarity_aligning_moment(a, 0.7, FZ, CA, C, E, T0, CT))
        m = _num(similarity_aligning_moment(-a, 0.7, FZ, CA, C, E, T0, CT))
        assert m == pytest.approx(-p, rel=1e-12)


@pytest.mark.parametrize("alpha", [0.0, 0.02, -0.07, 0.3])
def test_combined_slip_at_zero_kappa_is_pure_slip(alpha):
    """kappa = 0: Mz of the combined model equals the pure one (1e-12 relative, 1e-12 N m
    absolute) and (Fx, Fy) equal similarity_combined_slip exactly."""
    fx, fy, mz = similarity_combined_moment(0.0, alpha, 0.8, FZ, CA, C, E, 80e3, T0, CT)
    pure = _num(similarity_aligning_moment(alpha, 0.8, FZ, CA, C, E, T0, CT))
    assert _num(mz) == pytest.approx(pure, rel=1e-12, abs=1e-12)
    fx0, fy0 = similarity_combined_slip(0.0, alpha, 0.8, FZ, CA, C, E, 80e3)
    assert (_num(fx), _num(fy)) == (_num(fx0), _num(fy0))


def test_drive_slip_shortens_the_trail():
    """At 3 deg slip angle, kappa 0.05 lowers |Mz| (the combined norm is nearer the peak)."""
    a = math.radians(3.0)
    _, _, mz0 = similarity_combined_moment(0.0, a, 0.8, FZ, CA, C, E, 80e3, T0, CT)
    _, _, mz1 = similarity_combined_moment(0.05, a, 0.8, FZ, CA, C, E, 80e3, T0, CT)
    assert 0.0 < _num(mz1) < _num(mz0)


def test_derivatives_match_central_differences():
    """d Mz / d(alpha, mu, kappa, Fz) by CasADi against central differences (step 1e-6
    relative): 1e-6 relative of the largest entry."""
    x = ca.SX.sym("x", 4)
    _, _, mz = similarity_combined_moment(x[2], x[0], x[1], x[3], CA, C, E, 80e3, T0, CT)
    f = ca.Function("f", [x], [mz])
    jac = ca.Function("j", [x], [ca.jacobian(mz, x)])
    x0 = np.array([0.05, 0.7, 0.02, FZ])
    j = np.asarray(jac(x0)).ravel()
    for i in range(4):
        h = 1e-6 * max(abs(x0[i]), 1.0)
        e = np.zeros(4)
        e[i] = h
        fd = (float(f(x0 + e)) - float(f(x0 - e))) / (2 * h)
        assert fd == pytest.approx(j[i], rel=1e-6, abs=1e-6 * np.max(np.abs(j[:3])))


def test_trail_slope_needs_ct_in_its_domain():
    """Ct outside (1, 2) has no single zero crossing: an error naming Ct."""
    with pytest.raises(UserInputError, match="1 < Ct < 2"):
        trail_slope(1.0, C, E)


# ---- the parameter record ---------------------------------------------------------------
def _vehicle_yaml(tmp_path, extra: str) -> str:
    return vehicle_yaml(tmp_path, extra)


def test_trail_keys_are_optional_and_come_in_pairs(tmp_path):
    """No trail keys: has_trail False (current files stay valid); both: True; one alone: a
    ConfigError naming the missing key."""
    veh = load_dataclass(_vehicle_yaml(tmp_path, ""), VehicleParameters)
    assert veh.lateral_tire.trail_front is None and not veh.lateral_tire.has_trail
    veh = load_dataclass(_vehicle_yaml(tmp_path, "  trail_front: 0.04\n  trail_shape_C: 1.8\n"),
                         VehicleParameters)
    assert veh.lateral_tire.has_trail
    with pytest.raises(ConfigError, match="lateral_tire.trail_shape_C"):
        load_dataclass(_vehicle_yaml(tmp_path, "  trail_front: 0.04\n"), VehicleParameters)


# ---- the aligning-moment plant ----------------------------------------------------------
def _wheels(ay=2.0):
    return WheelInputs((0.0, 0.01, 0.0, 0.01), wheel_loads(VEH, 0.5, ay, True))


LT = LateralTireParameters("similarity", 40e3, 60e3, 1.65, 0.0)


@pytest.mark.parametrize("lt", [None, LT], ids=["no block", "block without trail"])
def test_without_a_trail_the_aligning_moment_plant_is_the_brush_one(lt):
    """aligning_moment_model = lateral_model exactly (0 difference) without a trail."""
    veh = replace(VEH, lateral_tire=lt)
    args = (0.03, 0.8, 20.0, 0.2, 0.02, 0.01, _wheels(), veh)
    f, h = aligning_moment_model(*args)
    f0, h0 = lateral_model(*args)
    assert _num(f) == _num(f0)
    assert np.array_equal(np.asarray(ca.evalf(h)), np.asarray(ca.evalf(h0)))


def test_with_a_trail_the_plant_uses_the_similarity_moment():
    """With a trail: f and the force row equal the force-only plant's (exactly), the
    moment row is the sum of the two front similarity moments (1e-12 relative)."""
    veh = replace(VEH, lateral_tire=replace(LT, trail_front=T0, trail_shape_C=CT))
    alpha_f, mu = 0.03, 0.8
    w = _wheels()
    f, h = aligning_moment_model(alpha_f, mu, 20.0, 0.2, 0.02, 0.01, w, veh)
    f1, h1 = force_only_model(alpha_f, mu, 20.0, 0.2, 0.02, 0.01, w, veh)
    assert _num(f) == _num(f1) and _num(h[0]) == _num(h1[0])
    from frictionlab.models.longitudinal import stiffness_from_mu
    smap = VEH.longitudinal.stiffness_map
    ck = _num(stiffness_from_mu(mu, [p.mu for p in smap], [p.K for p in smap]))
    tau = sum(_num(similarity_combined_moment(w.kappa[i], alpha_f, mu, w.Fz[i], LT.C_alpha_front,
                                              1.65, 0.0, ck, T0, CT)[2]) for i in (0, 1))
    assert _num(h[1]) == pytest.approx(tau, rel=1e-12)


@pytest.mark.slow
def test_ekf_step_without_a_trail_is_unchanged():
    """The aligning-moment EKF step of a vehicle whose lateral_tire has no trail equals the
    one without the block exactly (memory and outputs over 30 random samples); with a trail
    the moment prediction differs."""
    from frictionlab.runtime.ekf import build_ekf_step, default_ekf_settings
    from frictionlab.runtime.estimator import FLAG_NAMES, MEAS_NAMES
    from frictionlab.settings_files import load_estimator_settings
    settings, ekf = load_estimator_settings(None), default_ekf_settings()
    base = build_ekf_step(VEH, settings, ekf)
    same = build_ekf_step(replace(VEH, lateral_tire=LT), settings, ekf)
    trail = build_ekf_step(replace(VEH, lateral_tire=replace(LT, trail_front=T0,
                                                              trail_shape_C=CT)), settings, ekf)
    rng = np.random.default_rng(3)
    meas = dict.fromkeys(MEAS_NAMES, 0.0)
    flags = dict.fromkeys(FLAG_NAMES, 0.0)
    flags["enable_lateral"] = flags["has_delta_dot"] = 1.0
    mem_b, mem_s, mem_t = (s.initial_memory for s in (base, same, trail))
    differs = False
    for _ in range(30):
        meas.update(vx=20.0, ay=rng.normal(0, 3), r=rng.normal(0, 0.2),
                    delta=rng.normal(0, 0.03), delta_dot=rng.normal(0, 0.1),
                    tau_s=rng.normal(0, 5), tau_m=rng.normal(0, 5))
        m = np.array([meas[n] for n in MEAS_NAMES])
        fl = np.array([flags[n] for n in FLAG_NAMES])
        mem_b, out_b = (np.asarray(v) for v in base.function(mem_b, m, fl, 0.01))
        mem_s, out_s = (np.asarray(v) for v in same.function(mem_s, m, fl, 0.01))
        mem_t, out_t = (np.asarray(v) for v in trail.function(mem_t, m, fl, 0.01))
        assert np.array_equal(mem_b, mem_s) and np.array_equal(out_b, out_s)
        differs |= not np.array_equal(out_b, out_t)
    assert differs


def test_a_stiff_lateral_tire_without_a_trail_leaves_the_brush_ekf_sub_steps_alone():
    """The Eq. 5 EKF without a trail integrates the Brush: a lateral_tire block much stiffer
    than the Brush (its pole above the filter's) must not change its sub-step count; the
    force-only step, which integrates the block, counts its pole."""
    from frictionlab.runtime.ekf import build_ekf_step, default_ekf_settings
    from frictionlab.settings_files import load_estimator_settings
    settings, ekf = load_estimator_settings(None), default_ekf_settings()
    stiff = replace(VEH, lateral_tire=replace(LT, C_alpha_front=3e5, C_alpha_rear=3e5))
    base = build_ekf_step(VEH, settings, ekf)
    assert build_ekf_step(stiff, settings, ekf).n_sub == base.n_sub
    force_base = build_ekf_step(VEH, settings, ekf, measurement="yaw_moment")
    assert build_ekf_step(stiff, settings, ekf, measurement="yaw_moment").n_sub > force_base.n_sub


# ---- identification ---------------------------------------------------------------------
def _settings() -> IdentificationSettings:
    return load_dataclass(resolve_config("default", "identification"), IdentificationSettings)


def _moment_data(seed: int = 5, alpha_max_deg: float = 6.0) -> TireData:
    """Steady-state samples up to alpha_max_deg front slip, mu_ref 0.9, with a moment
    column (forces and moment zero, filled by the caller)."""
    return axle_samples(VEH, seed, alpha_max_deg, mu_ref=0.9, with_moment=True)


@pytest.mark.slow
def test_fit_recovers_the_trail_and_writes_it():
    """Similarity forces (40 / 60 kN/rad, 150 N noise) and moment (t0 40 mm, Ct 1.8, 1 N m
    noise): t0 within 2 %, Ct within 0.05 (not tested against its interval: that is
    conditional on the fitted C_alpha, whose 0.2 % error here moves Ct by 3 sd); the trail
    beats the Brush's moment and is written.  Without a moment the fit returns None."""
    settings = _settings()
    d = _moment_data()
    c, e = LATERAL_TIRE_SHAPE
    mu = ca.DM(d.mu_ref)
    ff, fr = lateral_tire_model(d, VEH, 40e3, 60e3, c, e, mu)
    tau = lateral_trail_model(d, VEH, 40e3, mu, T0, CT)
    rng = np.random.default_rng(9)
    n = len(d.delta)
    d = replace(d, Ff=np.asarray(ca.evalf(ff)).ravel() + rng.normal(0, 150.0, n),
                Fr=np.asarray(ca.evalf(fr)).ravel() + rng.normal(0, 150.0, n),
                tau=np.asarray(ca.evalf(tau)).ravel() + rng.normal(0, 1.0, n))
    brush = fit_tire(d, VEH, settings)
    lat = fit_lateral_tire(d, VEH, settings, brush)
    fit = fit_lateral_trail(d, VEH, settings, brush, lat)
    t0, ct = fit.estimate("lateral_tire.trail_front"), fit.estimate("lateral_tire.trail_shape_C")
    assert t0.value == pytest.approx(T0, rel=0.02)
    assert ct.value == pytest.approx(CT, abs=0.05)
    assert fit.diagnostics["trail"]["written"], fit.notes
    assert fit.residual_rms["tau_a"] < 1.3  # noise 1 N m
    assert fit_lateral_trail(replace(d, tau=None), VEH, settings, brush, lat) is None
