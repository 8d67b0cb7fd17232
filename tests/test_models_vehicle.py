"""Physics tests of the bicycle models and the observer plant (models/vehicle.py,
models/functions.py; Eqs. 1-3, 17-20, 35-38).

Expected values are computed independently in this file (NumPy transcriptions
of /work/shared/paper/EQUATIONS.md, closed-form steady states, or moment sums
over the four contact points).  Table 1 values are used directly.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from frictionlab.models.functions import (
    axle_forces_function,
    parameter_vector,
    slip_friction_plant_function,
)
from frictionlab.models.parameters import ModelParameters
from frictionlab.models.vehicle import (
    axle_forces_from_measurements,
    axle_lateral_forces,
    bicycle_dynamics,
    four_wheel_yaw_moment,
    front_slip_angle_rate,
    rear_slip_angle,
    slip_angles,
)

# --- Table 1 (Jaguar S-type) ---
M, IZ, A, B, W = 2050.0, 3344.0, 1.432, 1.472, 1.52
L_CONTACT, CP = 0.1, 1.65e6
J_EFF, B_EFF, K_JACK = 4.0, 88.0, 362.0
G = 9.81
WB = A + B
FZ_F = M * G * B / (2.0 * WB)
FZ_R = M * G * A / (2.0 * WB)
C_ALPHA = 2.0 * CP * L_CONTACT**2  # one tire [N/rad]

# Table 1 plus test values for the fields the paper does not give (unused by
# the lateral models, but ModelParameters needs all 16).
MP = ModelParameters(mass=M, yaw_inertia=IZ, a=A, b=B, track=W, wheel_radius=0.33,
                     cg_height=0.55, cp=CP, l=L_CONTACT, J_eff=J_EFF, b_eff=B_EFF, k=K_JACK,
                     coulomb_friction=1.5, rolling_resistance=0.015, drag_area=0.75,
                     air_density=1.2)

RNG = np.random.default_rng(20120601)


def num(x):
    """Evaluate a constant CasADi expression (or a float) to a float."""
    return float(ca.evalf(ca.SX(x))) if not isinstance(x, float) else x


# ---------------------------------------------------------------------------
# Independent NumPy transcriptions (EQUATIONS.md sections 2, 5, 8)
# ---------------------------------------------------------------------------
def ref_fy_ta(alpha, mu, fz):
    """Eq. 4 per tire, piecewise."""
    theta = 2.0 * CP * L_CONTACT**2 / (3.0 * mu * fz)
    rho = theta * math.tan(alpha)
    if abs(rho) < 1.0:
        return (-3.0 * mu * fz * rho * (1.0 - abs(rho) + rho**2 / 3.0),
                mu * fz * L_CONTACT * rho * (1.0 - abs(rho)) ** 3)
    return -mu * fz * math.copysign(1.0, alpha), 0.0


def ref_combined(kappa, alpha, mu, fz):
    """Isotropic Eq. 34 per tire: (Fx, Fy, Mz) with Mz = t |Fy| sgn(alpha)."""
    sx, sy = kappa / (1.0 + kappa), math.tan(alpha) / (1.0 + kappa)
    s = math.hypot(sx, sy)
    theta = 2.0 * CP * L_CONTACT**2 / (3.0 * mu * fz)
    if s == 0.0:
        return 0.0, 0.0, 0.0
    if theta * s >= 1.0:
        return mu * fz * sx / s, -mu * fz * sy / s, 0.0
    psi = 1.0 - theta * s
    F = mu * fz * (1.0 - psi**3)
    fy = -sy / s * F
    t = L_CONTACT * psi**3 / (3.0 - 3.0 * theta * s + (theta * s) ** 2)
    return sx / s * F, fy, t * abs(fy) * math.copysign(1.0, alpha)


def ref_plant(alpha_f, mu, vx, r, delta, delta_dot, kappas=None):
    """Eq. 19-20 (and Eq. 36 with slip ratios: d/dt of Eq. 17 with the yaw Eq. 35)."""
    alpha_r = alpha_f - WB * r / vx + delta
    if kappas is None:
        fyf, taf = ref_fy_ta(alpha_f, mu, FZ_F)
        fyr, _ = ref_fy_ta(alpha_r, mu, FZ_R)
        Fyf, Fyr, tau_tot, dfx = 2 * fyf * math.cos(delta), 2 * fyr, 2 * taf, 0.0
    else:
        fl = ref_combined(kappas[0], alpha_f, mu, FZ_F)
        fr = ref_combined(kappas[1], alpha_f, mu, FZ_F)
        rl = ref_combined(kappas[2], alpha_r, mu, FZ_R)
        rr = ref_combined(kappas[3], alpha_r, mu, FZ_R)
        Fyf = (fl[1] + fr[1]) * math.cos(delta)
        Fyr = rl[1] + rr[1]
        tau_tot = fl[2] + fr[2]
        dfx = (fr[0] + rr[0]) - (fl[0] + rl[0])  # right minus left
    # vy_dot = (Fyf + Fyr)/m - vx r ; r_dot = (a Fyf - b Fyr + w/2 dfx)/Iz ;
    # alpha_f_dot = (vy_dot + a r_dot)/vx - delta_dot  (vx constant)
    vy_dot = (Fyf + Fyr) / M - vx * r
    r_dot = (A * Fyf - B * Fyr + 0.5 * W * dfx) / IZ
    f = (vy_dot + A * r_dot) / vx - delta_dot
    return f, np.array([Fyf + Fyr, tau_tot])


def linear_steady_turn(vx, r):
    """Steady cornering of the linear bicycle (axle stiffness 2 C_alpha):
    Fyf = b m vx r / L, Fyr = a m vx r / L, alpha = -Fy / (2 C_alpha).
    Returns (vy, delta, alpha_f, alpha_r)."""
    alpha_f = -B * M * vx * r / (WB * 2.0 * C_ALPHA)
    alpha_r = -A * M * vx * r / (WB * 2.0 * C_ALPHA)
    vy = vx * alpha_r + B * r
    delta = (vy + A * r) / vx - alpha_f
    return vy, delta, alpha_f, alpha_r


# ---------------------------------------------------------------------------
# Kinematics (Eq. 2)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize(("vx", "r"), [(10.0, 0.2), (20.0, 0.2), (30.0, 0.1)])
def test_slip_angles_steady_left_turn(vx, r):
    vy, delta, af_exp, ar_exp = linear_steady_turn(vx, r)
    # The Table 1 car understeers (b > a with equal tires): delta > L r / vx.
    assert delta > WB * r / vx > 0.0
    af, ar = (num(x) for x in slip_angles(vy, r, vx, delta, A, B))
    assert af < 0.0 and ar < 0.0  # left turn -> negative slip angles (ISO)
    # Kinematic identity, a few flops: rtol 1e-12.
    assert af == pytest.approx(af_exp, rel=1e-12)
    assert ar == pytest.approx(ar_exp, rel=1e-12)
    # The brush force at that slip angle points left (into the turn).
    assert ref_fy_ta(af, 1.0, FZ_F)[0] > 0.0


def test_rear_slip_angle_consistent_with_slip_angles():
    # Random consistent inputs (vx above the 0.5 m/s floor); rtol 1e-12 with an
    # absolute 1e-14 rad for alpha near 0 (cancellation of O(1) terms).
    for _ in range(50):
        vy, r, vx, delta = RNG.uniform(-3, 3), RNG.uniform(-1, 1), RNG.uniform(1, 40), \
            RNG.uniform(-0.5, 0.5)
        af, ar = (num(x) for x in slip_angles(vy, r, vx, delta, A, B))
        ar2 = num(rear_slip_angle(af, r, vx, delta, A, B))
        assert ar2 == pytest.approx(ar, rel=1e-12, abs=1e-14)
        # independent Eq. 2
        assert ar == pytest.approx((vy - B * r) / vx, rel=1e-12, abs=1e-14)
        assert af == pytest.approx((vy + A * r) / vx - delta, rel=1e-12, abs=1e-14)


# ---------------------------------------------------------------------------
# Bicycle dynamics (Eq. 1, 35) and the force identification (Eq. 38)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize(("vx", "r"), [(10.0, 0.2), (20.0, 0.25), (30.0, -0.1)])
def test_bicycle_steady_state_from_eq38(vx, r):
    vy, delta, _, _ = linear_steady_turn(vx, r)
    ay = vx * r  # steady state: vy_dot = 0 -> ay = vy_dot + vx r = vx r
    ff, fr = (num(x) for x in axle_forces_from_measurements(ay, 0.0, delta, M, IZ, A, B))
    # Ff acts along the wheel: its body-lateral component is Ff cos(delta).
    vy_dot, r_dot = (num(x) for x in bicycle_dynamics(vy, r, vx, ff * math.cos(delta), fr,
                                                     M, IZ, A, B))
    # Zero up to round-off of O(vx r) = O(5 m/s^2) and O(a Ff / Iz) terms: atol 1e-12.
    assert abs(vy_dot) < 1e-12
    assert abs(r_dot) < 1e-12
    # Steady-state axle split b/L, a/L of m ay (hand check of Eq. 38)
    assert ff * math.cos(delta) == pytest.approx(B / WB * M * ay, rel=1e-12)
    assert fr == pytest.approx(A / WB * M * ay, rel=1e-12)


def test_axle_forces_invert_force_and_moment_balance():
    f = axle_forces_function()
    p = parameter_vector(MP)
    for _ in range(30):
        ay, r_dot, delta = RNG.uniform(-9, 9), RNG.uniform(-2, 2), RNG.uniform(-0.6, 0.6)
        ff, fr = (num(x) for x in axle_forces_from_measurements(ay, r_dot, delta, M, IZ, A, B))
        # Balances of Eq. 1 with the body-lateral front force Ff cos(delta);
        # tolerance 1e-12 of the force / moment scale m * 10 m/s^2 = 2e4 N (a few
        # flops on O(2e4) numbers, round-off ~1e-12 N).
        scale = M * 10.0
        assert abs(ff * math.cos(delta) + fr - M * ay) < 1e-12 * scale
        assert abs(A * ff * math.cos(delta) - B * fr - IZ * r_dot) < 1e-12 * scale
        # bicycle_dynamics with those forces returns vy_dot = ay - vx r and r_dot
        vx, r = 20.0, 0.1
        vyd, rd = (num(x) for x in bicycle_dynamics(0.0, r, vx, ff * math.cos(delta), fr,
                                                    M, IZ, A, B))
        assert vyd == pytest.approx(ay - vx * r, rel=1e-12, abs=1e-12)
        assert rd == pytest.approx(r_dot, rel=1e-12, abs=1e-12)
        # The Function wrapper (parameters as the vector p) agrees exactly.
        ffw, frw = (float(x) for x in f(ay, r_dot, delta, p))
        assert ffw == pytest.approx(ff, rel=1e-14, abs=1e-12)
        assert frw == pytest.approx(fr, rel=1e-14, abs=1e-12)
    # Guarded divisor: finite at delta = pi/2 (cos -> 0).
    assert all(math.isfinite(num(x))
               for x in axle_forces_from_measurements(3.0, 0.1, math.pi / 2, M, IZ, A, B))


def test_four_wheel_yaw_moment_is_sum_of_contact_moments():
    # Mz = sum(x_i Fy_i - y_i Fx_i) over the four contact points (a, +-w/2),
    # (-b, +-w/2), left at y = +w/2; axle lateral force split evenly (the split
    # does not matter since both wheels of an axle share x).
    for _ in range(20):
        fyf, fyr, fxl, fxr = RNG.uniform(-5e3, 5e3, 4)
        wheels = [(A, W / 2, fyf / 2, 0.0), (A, -W / 2, fyf / 2, 0.0),
                  (-B, W / 2, fyr / 2, fxl), (-B, -W / 2, fyr / 2, fxr)]
        mz = sum(x * fy - y * fx for x, y, fy, fx in wheels)
        got = num(four_wheel_yaw_moment(fyf, fyr, fxl, fxr, A, B, W))
        assert got == pytest.approx(mz, rel=1e-12, abs=1e-9)
    # More traction on the right wheel yaws the car to the left (Mz > 0).
    assert num(four_wheel_yaw_moment(0.0, 0.0, 0.0, 1000.0, A, B, W)) > 0.0


@pytest.mark.parametrize("with_fx", [False, True], ids=["eq19", "eq36"])
def test_front_slip_angle_rate_is_derivative_of_eq17(with_fx):
    # alpha_f = (vy + a r)/vx - delta at constant vx, so
    # d alpha_f/dt = (vy_dot + a r_dot)/vx - delta_dot: built here from
    # bicycle_dynamics (+ the Eq. 35 yaw moment) and, independently, from the
    # CasADi gradient of slip_angles times the state derivative.
    vy_s, r_s, d_s = ca.SX.sym("vy"), ca.SX.sym("r"), ca.SX.sym("delta")
    vx0 = ca.SX.sym("vx")
    af_expr = slip_angles(vy_s, r_s, vx0, d_s, A, B)[0]
    grad = ca.Function("g", [vy_s, r_s, d_s, vx0], [ca.jacobian(af_expr, ca.vertcat(vy_s, r_s,
                                                                                    d_s))])
    for _ in range(30):
        vx, vy, r = RNG.uniform(3, 40), RNG.uniform(-2, 2), RNG.uniform(-0.6, 0.6)
        delta, ddot = RNG.uniform(-0.3, 0.3), RNG.uniform(-1, 1)
        fyf, fyr = RNG.uniform(-8e3, 8e3, 2)
        fxl, fxr = (RNG.uniform(-4e3, 4e3, 2) if with_fx else (0.0, 0.0))
        extra = num(four_wheel_yaw_moment(fyf, fyr, fxl, fxr, A, B, W)) - (A * fyf - B * fyr)
        vy_dot, r_dot = (num(x) for x in bicycle_dynamics(vy, r, vx, fyf, fyr, M, IZ, A, B,
                                                          yaw_moment_extra=extra))
        expected = (vy_dot + A * r_dot) / vx - ddot
        chain = float(np.asarray(grad(vy, r, delta, vx)).ravel() @ np.array([vy_dot, r_dot, ddot]))
        got = num(front_slip_angle_rate(fyf, fyr, vx, r, ddot, M, IZ, A, B,
                                        Fx_left=fxl, Fx_right=fxr, w=W))
        # O(1) rad/s terms that partly cancel: atol 1e-12 rad/s.
        assert got == pytest.approx(expected, rel=1e-12, abs=1e-12)
        assert got == pytest.approx(chain, rel=1e-12, abs=1e-12)
    # The differential-traction term is present and has the right sign:
    # right wheel pushing -> r_dot > 0 -> alpha_f grows.
    if with_fx:
        base = num(front_slip_angle_rate(0.0, 0.0, 20.0, 0.0, 0.0, M, IZ, A, B))
        push = num(front_slip_angle_rate(0.0, 0.0, 20.0, 0.0, 0.0, M, IZ, A, B,
                                         Fx_left=0.0, Fx_right=1000.0, w=W))
        assert push - base == pytest.approx(A * W * 1000.0 / (2 * IZ * 20.0), rel=1e-12)


def test_divisions_guarded_at_zero_speed():
    vy, r, vx, delta = (ca.SX.sym(n) for n in ("vy", "r", "vx", "delta"))
    af, ar = slip_angles(vy, r, vx, delta, A, B)
    ar2 = rear_slip_angle(af, r, vx, delta, A, B)
    rate = front_slip_angle_rate(3e3, -2e3, vx, r, 0.1, M, IZ, A, B, 100.0, -50.0, W)
    outs = ca.vertcat(af, ar, ar2, rate)
    f = ca.Function("f", [vy, r, vx, delta], [outs, ca.jacobian(outs, ca.vertcat(vy, r, vx))])
    for v in (0.0, 1e-9, -1.0):
        val, jac = f(0.3, 0.2, v, 0.05)
        assert np.all(np.isfinite(np.asarray(val))) and np.all(np.isfinite(np.asarray(jac)))


# ---------------------------------------------------------------------------
# Axle forces of the observer (Eq. 20, 36)
# ---------------------------------------------------------------------------
AXLE_POINTS = [  # (alpha_f, mu, vx, r, delta)
    (-0.03, 0.8, 20.0, 0.25, 0.05),
    (-0.1, 0.5, 15.0, 0.3, 0.1),
    (0.06, 1.0, 25.0, -0.2, -0.04),
    (-0.3, 0.3, 20.0, 0.1, 0.02),  # both axles fully sliding
]


@pytest.mark.parametrize(("alpha_f", "mu", "vx", "r", "delta"), AXLE_POINTS)
def test_axle_lateral_forces_pure_and_combined_at_zero_kappa(alpha_f, mu, vx, r, delta):
    fyf_t, taf_t = ref_fy_ta(alpha_f, mu, FZ_F)
    alpha_r = alpha_f - WB * r / vx + delta  # below Eq. 19
    fyr_t, _ = ref_fy_ta(alpha_r, mu, FZ_R)
    out = axle_lateral_forces(alpha_f, mu, vx, r, delta, MP, FZ_F, FZ_R)
    Fyf, Fyr, tau = (num(x) for x in out[:3])
    # atol 1e-9 of mu Fz: round-off of O(mu Fz) sums.
    tol = 1e-9 * mu * FZ_F
    assert Fyf == pytest.approx(2 * fyf_t * math.cos(delta), abs=tol)
    assert Fyr == pytest.approx(2 * fyr_t, abs=tol)
    assert tau == pytest.approx(2 * taf_t, abs=tol * L_CONTACT)
    assert all(num(x) == 0.0 for x in (*out[3], *out[4]))
    # Combined branch, zero slip ratios (all four, or only one axle given).
    for kf, kr in (((0.0, 0.0), (0.0, 0.0)), ((0.0, 0.0), None), (None, (0.0, 0.0))):
        oc = axle_lateral_forces(alpha_f, mu, vx, r, delta, MP, FZ_F, FZ_R, kf, kr)
        assert num(oc[0]) == pytest.approx(Fyf, abs=tol)
        assert num(oc[1]) == pytest.approx(Fyr, abs=tol)
        assert num(oc[2]) == pytest.approx(tau, abs=tol * L_CONTACT)
        assert all(num(x) == 0.0 for x in (*oc[3], *oc[4]))


# ---------------------------------------------------------------------------
# The augmented plant of the observer (Eq. 20 / 36)
# ---------------------------------------------------------------------------
PLANT_POINTS = [  # (alpha_f, mu, vx, r, delta, delta_dot)
    (-0.03, 0.8, 20.0, 0.25, 0.05, 0.1),
    (-0.1, 0.5, 15.0, 0.3, 0.1, -0.2),
    (0.02, 1.0, 30.0, -0.05, -0.01, 0.0),
    (-0.3, 0.3, 20.0, 0.1, 0.02, 0.05),  # saturated front and rear
]


def test_plant_hand_computed_point():
    # Point 1 worked by hand (calculator) from Eq. 4, 19, 20, Fz_f = 5096.876 N,
    # Fz_r = 4958.374 N:
    #   alpha_r = -0.03 - 2.904*0.25/20 + 0.05 = -0.0163
    #   theta_f = 33000/(3*0.8*5096.876) = 2.69773, rho_f = theta_f tan(-0.03) = -0.080956
    #   fy_f = 3*0.8*5096.876*0.080956*(1 - 0.080956 + 0.0021846) = 912.29 N
    #   Fyf = 2*912.29*cos(0.05) = 1822.30 N
    #   theta_r = 2.77309, rho_r = -0.045205, fy_r = 514.00 N, Fyr = 1027.99 N
    #   tau_a,tot = 2*0.8*5096.876*0.1*(-0.080956)*0.919044^3 = -51.249 N m
    #   f = (1/41000 + 1.432^2/66880)*1822.30 + (1/41000 - 1.432*1.472/66880)*1027.99
    #       - 0.25 - 0.1 = -0.257007 rad/s
    plant = slip_friction_plant_function()
    f, h = plant(-0.03, 0.8, [20.0, 0.25, 0.05, 0.1], parameter_vector(MP))
    f, h = float(f), np.asarray(h).ravel()
    # The hand numbers carry 5-6 significant figures: rtol 5e-5.
    assert h[0] == pytest.approx(1822.30 + 1027.99, rel=5e-5)
    assert h[1] == pytest.approx(-51.249, rel=5e-5)
    assert f == pytest.approx(-0.257007, rel=5e-5)


@pytest.mark.parametrize(("alpha_f", "mu", "vx", "r", "delta", "delta_dot"), PLANT_POINTS)
def test_slip_friction_plant_matches_numpy(alpha_f, mu, vx, r, delta, delta_dot):
    plant = slip_friction_plant_function()
    p = parameter_vector(MP)
    # p follows ModelParameters.names(); build it by hand to check the order.
    np.testing.assert_array_equal(p, [getattr(MP, n) for n in ModelParameters.names()])
    f, h = plant(alpha_f, mu, [vx, r, delta, delta_dot], p)
    f_ref, h_ref = ref_plant(alpha_f, mu, vx, r, delta, delta_dot)
    # 1e-9 relative, with an absolute floor of 1e-9 of the scale (mu Fz for the
    # force, mu Fz l for the moment, 1 rad/s for f) for values that vanish.
    assert float(f) == pytest.approx(f_ref, rel=1e-9, abs=1e-9)
    h = np.asarray(h).ravel()
    assert h[0] == pytest.approx(h_ref[0], rel=1e-9, abs=1e-9 * mu * FZ_F)
    assert h[1] == pytest.approx(h_ref[1], rel=1e-9, abs=1e-9 * mu * FZ_F * L_CONTACT)
    # Combined plant with zero slip ratios is the same plant.
    plant_c = slip_friction_plant_function(combined=True)
    fc, hc = plant_c(alpha_f, mu, [vx, r, delta, delta_dot, 0.0, 0.0, 0.0, 0.0], p)
    assert float(fc) == pytest.approx(f_ref, rel=1e-9, abs=1e-9)
    np.testing.assert_allclose(np.asarray(hc).ravel(), h_ref, rtol=1e-9,
                               atol=1e-9 * mu * FZ_F)


@pytest.mark.parametrize("kappas", [(0.0, 0.0, 0.05, 0.08), (0.0, 0.0, 0.4, 0.1),
                                    (-0.02, -0.03, -0.05, -0.01)])
def test_combined_plant_matches_numpy(kappas):
    # Eq. 34 per tire + Eq. 36; the yaw term is a w (Fxr - Fxl)/(2 Iz vx) (from
    # differentiating Eq. 17 with Eq. 35; the paper prints w/(2 Iz vx)).
    plant_c = slip_friction_plant_function(combined=True)
    p = parameter_vector(MP)
    for alpha_f, mu, vx, r, delta, ddot in PLANT_POINTS:
        f, h = plant_c(alpha_f, mu, [vx, r, delta, ddot, *kappas], p)
        f_ref, h_ref = ref_plant(alpha_f, mu, vx, r, delta, ddot, kappas)
        assert float(f) == pytest.approx(f_ref, rel=1e-9, abs=1e-9)
        np.testing.assert_allclose(np.asarray(h).ravel(), h_ref, rtol=1e-9,
                                   atol=1e-9 * mu * FZ_F)
