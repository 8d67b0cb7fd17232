"""Physics tests of the steering system (Eq. 5) and the longitudinal models
(Eqs. 27-33, Table 2): models/steering.py, models/longitudinal.py.

Expected values are written independently here from
/work/shared/paper/EQUATIONS.md; Table 1 / Table 2 values are used directly.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from frictionlab.models.brush import brush_aligning_moment
from frictionlab.models.casadi_ops import smooth_sign
from frictionlab.models.functions import parameter_vector, steering_functions
from frictionlab.models.longitudinal import (
    drag_force,
    large_slip_regression,
    longitudinal_acceleration,
    mu_from_stiffness,
    slip_ratio,
    small_slip_regression,
    stiffness_from_mu,
)
from frictionlab.models.parameters import ModelParameters
from frictionlab.models.steering import aligning_moment_sensor, steering_acceleration
from frictionlab.models.vehicle import slip_angles

# --- Table 1 ---
M, IZ, A, B, W = 2050.0, 3344.0, 1.432, 1.472, 1.52
L_CONTACT, CP = 0.1, 1.65e6
J_EFF, B_EFF, K_JACK = 4.0, 88.0, 362.0
G = 9.81
WB = A + B
FZ_F = M * G * B / (2.0 * WB)
FZ_R = M * G * A / (2.0 * WB)
C_ALPHA = 2.0 * CP * L_CONTACT**2

# Not in Table 1: test values for the resistances and friction (typical sedan).
TAU_F, F_R, CDA, RHO_AIR = 1.5, 0.015, 0.75, 1.2

MP = ModelParameters(mass=M, yaw_inertia=IZ, a=A, b=B, track=W, wheel_radius=0.33,
                     cg_height=0.55, cp=CP, l=L_CONTACT, J_eff=J_EFF, b_eff=B_EFF, k=K_JACK,
                     coulomb_friction=TAU_F, rolling_resistance=F_R, drag_area=CDA,
                     air_density=RHO_AIR)

# Table 2 (mid-points of the mu ranges; ice "0.15~2" read as 0.15~0.2):
# ice 0.15-0.2 -> 1.8e4, snow 0.35-0.4 -> 6.6e4, concrete 0.85-1.0 -> 16.0e4 N.
TABLE2_MU = (0.175, 0.375, 0.925)
TABLE2_K = (1.8e4, 6.6e4, 16.0e4)

RNG = np.random.default_rng(5)


def num(x):
    """Evaluate a constant CasADi expression (or a float) to a float."""
    return float(ca.evalf(ca.SX(x))) if not isinstance(x, float) else x


def resistance_eq27(v):
    """R_xf + R_xr + D_A with R = f_r Fz per axle (static loads) and D_A = rho Cd A v|v|/2."""
    return F_R * (2.0 * FZ_F + 2.0 * FZ_R) + 0.5 * RHO_AIR * CDA * v * abs(v)


# ---------------------------------------------------------------------------
# Steering (Eq. 5)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("width", [1e-2, 0.0])
def test_aligning_moment_sensor_inverts_steering_acceleration(width):
    for _ in range(40):
        d, dd = RNG.uniform(-0.5, 0.5), RNG.choice([RNG.uniform(-2, 2), RNG.uniform(-0.02, 0.02)])
        ts, tm, ta, tfx = RNG.uniform(-10, 10), RNG.uniform(-20, 20), RNG.uniform(-150, 150), \
            RNG.uniform(-5, 5)
        acc = num(steering_acceleration(d, dd, ts, tm, ta, J_EFF, B_EFF, K_JACK, tau_f=TAU_F,
                                        tau_fx=tfx, coulomb_width=width))
        # Eq. 5 (EQUATIONS.md reading) written here: J acc = ts + tm + ta - tfx
        # - tau_f sgn(dd) - b dd - k d, sgn replaced by tanh(dd/width) if width > 0.
        sgn = math.tanh(dd / width) if width > 0 else float(np.sign(dd))
        acc_ref = (ts + tm + ta - tfx - TAU_F * sgn - B_EFF * dd - K_JACK * d) / J_EFF
        # Sums of O(100 N m) terms: atol 1e-11 rad/s^2 (1e-13 relative).
        assert acc == pytest.approx(acc_ref, rel=1e-12, abs=1e-11)
        back = num(aligning_moment_sensor(d, dd, acc, ts, tm, J_EFF, B_EFF, K_JACK, tau_f=TAU_F,
                                          tau_fx=tfx, coulomb_width=width))
        assert back == pytest.approx(ta, rel=1e-12, abs=1e-10)


def test_steering_function_wrappers_invert_each_other():
    acc_f, sensor_f = steering_functions()
    p = parameter_vector(MP)
    for _ in range(20):
        d, dd, ts, tm, ta = (RNG.uniform(-0.5, 0.5), RNG.uniform(-1, 1), RNG.uniform(-10, 10),
                             RNG.uniform(-20, 20), RNG.uniform(-150, 150))
        acc = float(acc_f(d, dd, ts, tm, ta, p))
        # Coulomb friction on: the parameter vector carries tau_f = 1.5 N m,
        # default smooth sign width 1e-2 rad/s.
        ref = (ts + tm + ta - TAU_F * math.tanh(dd / 1e-2) - B_EFF * dd - K_JACK * d) / J_EFF
        assert acc == pytest.approx(ref, rel=1e-12, abs=1e-11)
        assert float(sensor_f(d, dd, acc, ts, tm, p)) == pytest.approx(ta, rel=1e-12, abs=1e-10)


@pytest.mark.parametrize(("vx", "r", "mu"), [(20.0, 0.25, 1.0), (15.0, 0.3, 0.8), (30.0, 0.1, 1.0)])
def test_steady_left_turn_needs_positive_driver_torque(vx, r, mu):
    # Linear steady turn (axle stiffness 2 C_alpha): alpha_f = -b m vx r/(L 2 C_alpha),
    # delta from Eq. 2.
    alpha_r = -A * M * vx * r / (WB * 2.0 * C_ALPHA)
    alpha_f_exp = -B * M * vx * r / (WB * 2.0 * C_ALPHA)
    vy = vx * alpha_r + B * r
    delta = (vy + A * r) / vx - alpha_f_exp
    assert delta > 0.0
    alpha_f = num(slip_angles(vy, r, vx, delta, A, B)[0])
    assert alpha_f < 0.0
    tau_a_tot = 2.0 * num(brush_aligning_moment(alpha_f, mu, FZ_F, CP, L_CONTACT))
    assert tau_a_tot < 0.0  # restoring: resists the left steer
    # delta_dot = delta_ddot = 0: the sensor with zero driver/assist torque
    # returns k delta; the torque that balances is T = k delta - tau_a_tot.
    t_needed = K_JACK * delta - tau_a_tot
    assert t_needed > 0.0
    assert t_needed == pytest.approx(K_JACK * delta + abs(tau_a_tot), rel=1e-14)
    # Split between driver and assist arbitrarily: zero steering acceleration
    # (round-off of O(100 N m) / J: atol 1e-12).
    acc = num(steering_acceleration(delta, 0.0, 0.3 * t_needed, 0.7 * t_needed, tau_a_tot,
                                    J_EFF, B_EFF, K_JACK, tau_f=TAU_F))
    assert abs(acc) < 1e-12
    sensed = num(aligning_moment_sensor(delta, 0.0, 0.0, 0.3 * t_needed, 0.7 * t_needed,
                                        J_EFF, B_EFF, K_JACK, tau_f=TAU_F))
    assert sensed == pytest.approx(tau_a_tot, rel=1e-12)


def test_smooth_sign_width_zero_is_exact_sign():
    x = np.array([-3.0, -1e-12, 0.0, 1e-12, 2.0])
    np.testing.assert_array_equal(np.asarray(smooth_sign(ca.DM(x), 0.0)).ravel(), np.sign(x))
    # width > 0 is tanh(x/width): |sign error| at x = width is 1 - tanh(1) = 0.238.
    got = np.asarray(smooth_sign(ca.DM(x), 1e-2)).ravel()
    np.testing.assert_allclose(got, np.tanh(x / 1e-2), rtol=1e-15)
    # Exact Coulomb friction at a tiny rate: the full tau_f acts with width 0.
    a0 = num(steering_acceleration(0.0, 1e-9, 0.0, 0.0, 0.0, J_EFF, B_EFF, K_JACK,
                                   tau_f=TAU_F, coulomb_width=0.0))
    assert a0 == pytest.approx(-(TAU_F + B_EFF * 1e-9) / J_EFF, rel=1e-14)


# ---------------------------------------------------------------------------
# Longitudinal (Eqs. 27-33)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("v", [2.0, 10.0, 35.0])
def test_slip_ratio_landmarks(v):
    R = 0.33  # noqa: N806
    # Exact landmarks: (omega R - v)/v with omega R = v, 2 v, 0.  rtol 1e-15.
    assert num(slip_ratio(v / R, R, v)) == pytest.approx(0.0, abs=1e-15)
    assert num(slip_ratio(2.0 * v / R, R, v)) == pytest.approx(1.0, rel=1e-15)
    assert num(slip_ratio(0.0, R, v)) == -1.0


def test_slip_ratio_finite_at_standstill():
    om, v = ca.SX.sym("omega"), ca.SX.sym("v")
    k = slip_ratio(om, 0.33, v)
    f = ca.Function("k", [om, v], [k, ca.jacobian(k, ca.vertcat(om, v))])
    for omega in (0.0, 3.0):
        val, jac = f(omega, 0.0)
        assert np.all(np.isfinite(np.asarray(val))) and np.all(np.isfinite(np.asarray(jac)))


@pytest.mark.parametrize("v", [0.0, 5.0, 30.0, 55.0])
def test_drag_force_quadratic_and_odd(v):
    # D_A = rho Cd A v^2 / 2, e.g. 1.2 * 0.75 * 30^2 / 2 = 405 N at 30 m/s.
    expected = 0.5 * RHO_AIR * CDA * v**2
    assert num(drag_force(v, RHO_AIR, CDA)) == pytest.approx(expected, rel=1e-15)
    assert num(drag_force(-v, RHO_AIR, CDA)) == pytest.approx(-expected, rel=1e-15)
    if v == 30.0:
        assert expected == pytest.approx(405.0, rel=1e-15)


@pytest.mark.parametrize("grade", [0.0, 0.05, -0.03])
@pytest.mark.parametrize(("K", "kappa_l", "kappa_r"), [(16.0e4, 0.01, 0.012),
                                                       (1.8e4, 0.004, 0.006),
                                                       (6.6e4, 0.015, 0.015)])
def test_small_slip_regression_recovers_stiffness(grade, K, kappa_l, kappa_r):  # noqa: N803
    v = 25.0
    # Eq. 27 with Fx = K kappa per driven (rear) tire, written here:
    ax = (K * (kappa_l + kappa_r) - resistance_eq27(v)) / M - G * math.sin(grade)
    y, phi = (num(x) for x in small_slip_regression(ax, grade, v, kappa_l, kappa_r, MP))
    # y = phi K: the sums cancel to O(1 m/s^2); rtol 1e-12.
    assert y == pytest.approx(phi * K, rel=1e-12)
    assert phi == pytest.approx((kappa_l + kappa_r) / M, rel=1e-15)
    assert y / phi == pytest.approx(K, rel=1e-11)
    # The model's own Eq. 27 forward function agrees with the one above.
    ax_model = num(longitudinal_acceleration(K * (kappa_l + kappa_r), v, grade, MP))
    assert ax_model == pytest.approx(ax, rel=1e-12, abs=1e-14)


@pytest.mark.parametrize("grade", [0.0, 0.06, -0.04])
@pytest.mark.parametrize(("mu", "v"), [(0.2, 8.0), (0.4, 15.0), (1.0, 30.0)])
def test_large_slip_regression_returns_mu(grade, mu, v):
    # Eq. 31: the rear axle at its limit, Fxr = mu m g a/(a+b) = mu * 2 Fz_r.
    fxr = mu * 2.0 * FZ_R
    ax = (fxr - resistance_eq27(v)) / M - G * math.sin(grade)
    got = num(large_slip_regression(ax, grade, v, MP))
    # Eq. 32 cancels O(1) terms: rtol 1e-12.
    assert got == pytest.approx(mu, rel=1e-12)


def test_stiffness_map_table2():
    mus, ks = TABLE2_MU, TABLE2_K
    # Exact at the nodes (sum of slopes * widths: rtol 1e-14).
    for mu, k in zip(mus, ks, strict=True):
        assert num(stiffness_from_mu(mu, mus, ks)) == pytest.approx(k, rel=1e-14)
    # Linear between nodes: midpoint of snow-concrete is (6.6e4 + 16e4)/2 = 11.3e4.
    assert num(stiffness_from_mu(0.65, mus, ks)) == pytest.approx(11.3e4, rel=1e-14)
    # Held constant outside the map.
    assert num(stiffness_from_mu(0.05, mus, ks)) == pytest.approx(1.8e4, rel=1e-14)
    assert num(stiffness_from_mu(1.3, mus, ks)) == pytest.approx(16.0e4, rel=1e-14)
    # Monotone: non-decreasing everywhere, strictly increasing inside.
    grid = np.linspace(0.0, 1.5, 3001)
    mu_s = ca.SX.sym("mu")
    f = ca.Function("K", [mu_s], [stiffness_from_mu(mu_s, mus, ks)])
    kk = np.asarray(f(grid.reshape(1, -1))).ravel()
    assert np.all(np.diff(kk) >= 0.0)
    inside = (grid[:-1] >= mus[0]) & (grid[1:] <= mus[-1])
    assert np.all(np.diff(kk)[inside] > 0.0)
    # The inverse map recovers mu inside the table (rtol 1e-12; piecewise-linear
    # inverse of piecewise-linear).
    g = ca.Function("mu", [mu_s], [mu_from_stiffness(mu_s, mus, ks)])
    grid_in = grid[(grid >= mus[0]) & (grid <= mus[-1])]
    back = np.asarray(g(np.asarray(f(grid_in.reshape(1, -1))))).ravel()
    np.testing.assert_allclose(back, grid_in, rtol=1e-12)
    for mu, k in zip(mus, ks, strict=True):
        assert num(mu_from_stiffness(k, mus, ks)) == pytest.approx(mu, rel=1e-14)
