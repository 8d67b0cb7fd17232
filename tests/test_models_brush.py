"""Physics tests of the Brush tire model (models/brush.py; Eqs. 4, 23, 25, 34).

Every expected value below comes from an independent source: a number printed
in the paper, a closed form written again here with NumPy from
/work/shared/paper/EQUATIONS.md, or a central finite difference.  Table 1
values are used directly (no YAML configuration).

Sign convention under test (ISO 8855): ``fy`` has the opposite sign of
``alpha``, ``tau_a`` the sign of ``alpha``.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from frictionlab.models.brush import (
    brush_aligning_moment,
    brush_combined_slip,
    brush_lateral_force,
    mu_from_peak_aligning_moment,
    pneumatic_trail,
    slip_angle_at_saturation,
)
from frictionlab.models.functions import (
    brush_combined_slip_function,
    brush_pure_slip_function,
    saturation_angle_function,
)

# --- Table 1 (Jaguar S-type) and the static loads of EQUATIONS.md section 1 ---
M, A, B = 2050.0, 1.432, 1.472
CP, L = 1.65e6, 0.1
G = 9.81
FZ_F = M * G * B / (2.0 * (A + B))  # 5096.9 N per front tire
FZ_R = M * G * A / (2.0 * (A + B))  # 4958.4 N per rear tire
C_ALPHA = 2.0 * CP * L**2  # 33000 N/rad, cornering stiffness of one tire (Eq. 4)

MUS = (0.2, 0.5, 1.0)
LOADS = (FZ_F, FZ_R, 3000.0)

# ---------------------------------------------------------------------------
# Symbolic building blocks (SX) and numeric Functions
# ---------------------------------------------------------------------------
_k, _al, _mu, _fz = (ca.SX.sym(n) for n in ("kappa", "alpha", "mu", "Fz"))
_ck = ca.SX.sym("C_kappa")

_fy = brush_lateral_force(_al, _mu, _fz, CP, L)
_ta = brush_aligning_moment(_al, _mu, _fz, CP, L)
PURE = ca.Function("pure", [_al, _mu, _fz], [_fy, _ta])
PURE_JAC = ca.Function("pure_jac", [_al, _mu, _fz],
                       [ca.jacobian(ca.vertcat(_fy, _ta), ca.vertcat(_al, _mu, _fz))])

_fx_c, _fy_c, _ta_c = brush_combined_slip(_k, _al, _mu, _fz, CP, L)
_out_c = ca.vertcat(_fx_c, _fy_c, _ta_c)
COMB = ca.Function("comb", [_k, _al, _mu, _fz], [_out_c])
COMB_JAC = ca.Function("comb_jac", [_k, _al, _mu, _fz],
                       [ca.jacobian(_out_c, ca.vertcat(_k, _al, _mu, _fz))])

_out_ck = ca.vertcat(*brush_combined_slip(_k, _al, _mu, _fz, CP, L, C_kappa=_ck))
COMB_CK = ca.Function("comb_ck", [_k, _al, _mu, _fz, _ck], [_out_ck])
COMB_CK_JAC = ca.Function("comb_ck_jac", [_k, _al, _mu, _fz, _ck],
                          [ca.jacobian(_out_ck, ca.vertcat(_k, _al, _mu, _fz))])

TRAIL = ca.Function("trail", [_k, _al, _mu, _fz], [pneumatic_trail(_k, _al, _mu, _fz, CP, L)])


def pure(alpha, mu, fz):
    """(fy, tau_a) as NumPy arrays for an array of alpha (row-vector evaluation)."""
    a = np.atleast_1d(np.asarray(alpha, dtype=float)).reshape(1, -1)
    fy, ta = PURE(a, mu, fz)
    return np.asarray(fy).ravel(), np.asarray(ta).ravel()


def comb(kappa, alpha, mu, fz, c_kappa=None):
    """(Fx, Fy, tau_a) rows for broadcast arrays kappa, alpha."""
    k, a = np.broadcast_arrays(np.asarray(kappa, float), np.asarray(alpha, float))
    k, a = k.reshape(1, -1), a.reshape(1, -1)
    out = COMB(k, a, mu, fz) if c_kappa is None else COMB_CK(k, a, mu, fz, c_kappa)
    return np.asarray(out)


# ---------------------------------------------------------------------------
# Independent NumPy re-implementations of EQUATIONS.md section 2 and 8
# ---------------------------------------------------------------------------
def ref_pure(alpha, mu, fz):
    """Eq. 4 written piecewise, exactly as in EQUATIONS.md section 2."""
    alpha = np.asarray(alpha, float)
    theta = 2.0 * CP * L**2 / (3.0 * mu * fz)
    rho = theta * np.tan(alpha)
    inside = np.abs(alpha) < math.atan(1.0 / theta)
    fy = np.where(inside, -3.0 * mu * fz * rho * (1.0 - np.abs(rho) + rho**2 / 3.0),
                  -mu * fz * np.sign(alpha))
    ta = np.where(inside, mu * fz * L * rho * (1.0 - np.abs(rho)) ** 3, 0.0)
    return fy, ta


def ref_combined(kappa, alpha, mu, fz):
    """Isotropic Eq. 34 as printed: F = mu Fz (1 - psi^3), Fx = F sx/s, |Mz| = t |Fy|."""
    kappa, alpha = np.broadcast_arrays(np.asarray(kappa, float), np.asarray(alpha, float))
    sx = kappa / (1.0 + kappa)
    sy = np.tan(alpha) / (1.0 + kappa)
    s = np.hypot(sx, sy)
    theta = 2.0 * CP * L**2 / (3.0 * mu * fz)
    psi = 1.0 - theta * s
    sliding = s >= 1.0 / theta
    F = np.where(sliding, mu * fz, mu * fz * (1.0 - psi**3))
    with np.errstate(invalid="ignore", divide="ignore"):
        fx = np.where(s > 0, sx / s * F, 0.0)
        fy = np.where(s > 0, -sy / s * F, 0.0)
    t = np.where(sliding, 0.0, L * psi**3 / (3.0 - 3.0 * theta * s + (theta * s) ** 2))
    mz = t * np.abs(fy) * np.sign(alpha)
    return fx, fy, mz


def theta_of(mu, fz):
    return 2.0 * CP * L**2 / (3.0 * mu * fz)


# ---------------------------------------------------------------------------
# Pure slip (Eq. 4)
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("fz", LOADS)
def test_cornering_stiffness_is_2_cp_l2(mu, fz):
    # -dfy/dalpha at alpha = 0 from CasADi's exact derivative.  rtol 1e-12: the
    # expression 3 mu Fz theta sec^2(0) is a handful of flops (a few ulp).
    jac = np.asarray(PURE_JAC(0.0, mu, fz))
    assert -jac[0, 0] == pytest.approx(C_ALPHA, rel=1e-12)
    # ... and the combined model at zero slip (both derivatives through the
    # SLIP_NORM_FLOOR of 1e-20 on u^2, i.e. u = 1e-10 -> relative error 1e-10).
    jc = np.asarray(COMB_JAC(0.0, 0.0, mu, fz))
    assert -jc[1, 1] == pytest.approx(C_ALPHA, rel=1e-9)


def test_pure_slip_matches_equation_4_over_a_grid():
    # Whole curve against the piecewise Eq. 4 written above, both signs, into
    # full sliding.  atol 1e-9 mu Fz: double round-off on O(mu Fz) sums.
    for mu in MUS:
        for fz in LOADS:
            alpha = np.linspace(-1.4, 1.4, 2801)
            fy, ta = pure(alpha, mu, fz)
            fy_ref, ta_ref = ref_pure(alpha, mu, fz)
            np.testing.assert_allclose(fy, fy_ref, rtol=0, atol=1e-9 * mu * fz)
            np.testing.assert_allclose(ta, ta_ref, rtol=0, atol=1e-9 * mu * fz * L)
    # Convention: left turn (alpha < 0) -> fy > 0 and tau_a < 0.
    fy, ta = pure(-0.05, 1.0, FZ_F)
    assert fy[0] > 0.0 and ta[0] < 0.0


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("fz", LOADS)
def test_continuity_at_alpha_sl_and_saturated_branch(mu, fz):
    # alpha_sl written independently (Eq. 23).
    a_sl = math.atan(3.0 * mu * fz / (2.0 * CP * L**2))
    eps = 1e-7  # rad; below alpha_sl |fy| = mu Fz (1 - (1-rho)^3) with 1-rho ~ 3e-7,
    # so the cubic remainder is ~1e-20 relative: the tolerances are round-off.
    for sgn in (1.0, -1.0):
        fy, ta = pure(sgn * np.array([a_sl - eps, a_sl, a_sl + eps]), mu, fz)
        np.testing.assert_allclose(np.abs(fy), mu * fz, rtol=1e-12)
        np.testing.assert_allclose(fy, -sgn * mu * fz, rtol=1e-12)
        np.testing.assert_allclose(ta, 0.0, atol=1e-12 * mu * fz * L)
        # The brush curve is C1 at alpha_sl: dfy/dalpha and dtau/dalpha -> 0 on
        # both sides (fy' = -3 mu Fz theta sec^2 (1-|rho|)^2 ~ 1e-9 N/rad here).
        for a in (a_sl - eps, a_sl + eps):
            jac = np.asarray(PURE_JAC(sgn * a, mu, fz))
            assert abs(jac[0, 0]) < 1e-6 * C_ALPHA
            assert abs(jac[1, 0]) < 1e-6 * C_ALPHA * L
    # A little below saturation the force is strictly below the limit (so the
    # check above is not a property of every alpha).
    fy, _ = pure(0.9 * a_sl, mu, fz)
    assert abs(fy[0]) < (1.0 - 1e-4) * mu * fz
    # Saturated branch: exactly -mu Fz sgn(alpha), tau_a = 0 (rtol 1e-14: the
    # clipped polynomial is 3 * (1 - 1 + 1/3), a couple of ulp).
    beyond = np.array([1.001, 1.2, 1.5]) * a_sl
    beyond = beyond[beyond < 1.5]
    for sgn in (1.0, -1.0):
        fy, ta = pure(sgn * beyond, mu, fz)
        np.testing.assert_allclose(fy, -sgn * mu * fz, rtol=1e-14)
        np.testing.assert_array_equal(ta, 0.0)


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("fz", LOADS)
def test_aligning_moment_peak_and_eq25_inversion(mu, fz):
    peak = 27.0 / 256.0 * mu * fz * L
    theta = theta_of(mu, fz)
    a_sl = math.atan(1.0 / theta)
    # Fine grid: N = 40001 points on [-a_sl, a_sl].  Near the peak
    # tau = peak - 1.125 mu Fz l drho^2, and the nearest node is within
    # drho <= theta sec^2(alpha) * a_sl / N <= 1.2 / N in rho, so the grid max is
    # below the peak by <= 1.125 * 1.44 / N^2 * (256/27) ~ 1e-8 relative: rtol 2e-8.
    alpha = np.linspace(-a_sl, a_sl, 40001)
    _, ta = pure(alpha, mu, fz)
    assert ta.max() == pytest.approx(peak, rel=2e-8)
    assert ta.min() == pytest.approx(-peak, rel=2e-8)
    assert ta.max() <= peak * (1.0 + 1e-13)  # the closed-form peak is the maximum
    # Exactly at |rho| = 1/4, tan(alpha) = 1/(4 theta): rtol 1e-13 (round-off only).
    a_pk = math.atan(1.0 / (4.0 * theta))
    _, ta_pk = pure(np.array([a_pk, -a_pk]), mu, fz)
    np.testing.assert_allclose(ta_pk, [peak, -peak], rtol=1e-13)
    # The peak is a stationary point: dtau/dalpha = 0 there.  Scale of the
    # derivative elsewhere is mu Fz l theta (> 50 N m/rad): atol 1e-9 of it.
    jac = np.asarray(PURE_JAC(a_pk, mu, fz))
    assert abs(jac[1, 0]) < 1e-9 * mu * fz * L * theta
    # Eq. 25 inverts the peak (a product and a division: rtol 1e-14).
    mu_back = float(mu_from_peak_aligning_moment(peak, fz, L))
    assert mu_back == pytest.approx(mu, rel=1e-14)
    # ... and recovers mu from the grid maximum to the grid's 2e-8.
    assert float(mu_from_peak_aligning_moment(ta.max(), fz, L)) == pytest.approx(mu, rel=2e-8)


def test_mu_from_peak_aligning_moment_table1_number():
    # A hand-computed number: front tire at mu = 0.8 has the peak
    # Fz = 2050 * 9.81 * 1.472 / (2 * 2.904) = 5096.876 N, so the peak is
    # 27/256 * 0.8 * 5096.876 * 0.1 = 43.0049 N m (4 decimals: abs 1e-4), and
    # 256 * 43.0049 / (27 * 509.6876) = 0.8 to the 4e-7 of that rounding.
    assert FZ_F == pytest.approx(5096.876, abs=1e-3)
    assert 27.0 / 256.0 * 0.8 * FZ_F * L == pytest.approx(43.0049, abs=1e-4)
    assert float(mu_from_peak_aligning_moment(43.0049, FZ_F, L)) == pytest.approx(0.8, abs=1e-6)


@pytest.mark.parametrize(("fz", "deg"), [(FZ_F, 24.9), (FZ_R, 24.3)], ids=["front", "rear"])
def test_alpha_sl_table1(fz, deg):
    # Paper (Sec. 3 / Fig. 7): alpha_f,sl = 24.9 deg, alpha_r,sl = 24.3 deg at
    # mu = 1.  The paper rounds to 0.1 deg, hence tolerance 0.05 deg.
    a_sl = float(slip_angle_at_saturation(1.0, fz, CP, L))
    assert math.degrees(a_sl) == pytest.approx(deg, abs=0.05)
    f = saturation_angle_function()
    assert math.degrees(float(f(1.0, fz, CP, L))) == pytest.approx(deg, abs=0.05)
    # Eq. 23 in closed form, other mu (rtol 1e-14: atan of a ratio).
    for mu in MUS:
        assert float(slip_angle_at_saturation(mu, fz, CP, L)) == pytest.approx(
            math.atan(3.0 * mu * fz / C_ALPHA), rel=1e-14)


# ---------------------------------------------------------------------------
# Symmetry
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("mu", (0.3, 1.0))
def test_odd_symmetry_in_alpha(mu):
    # Odd symmetry holds bit-for-bit in exact arithmetic; sin/cos of -x are
    # exactly -sin x / cos x in IEEE, so atol 1e-12 of the scale is generous.
    alpha = np.linspace(0.0, 1.4, 701)
    fy_p, ta_p = pure(alpha, mu, FZ_F)
    fy_n, ta_n = pure(-alpha, mu, FZ_F)
    np.testing.assert_allclose(fy_n, -fy_p, rtol=0, atol=1e-12 * mu * FZ_F)
    np.testing.assert_allclose(ta_n, -ta_p, rtol=0, atol=1e-12 * mu * FZ_F * L)
    for ck in (None, 1.6e5, 0.5 * C_ALPHA):
        for kappa in (-0.5, -0.05, 0.0, 0.01, 0.3, 1.0):
            op = comb(kappa, alpha, mu, FZ_F, ck)
            on = comb(kappa, -alpha, mu, FZ_F, ck)
            np.testing.assert_allclose(on[0], op[0], rtol=0, atol=1e-12 * mu * FZ_F)  # Fx even
            np.testing.assert_allclose(on[1], -op[1], rtol=0, atol=1e-12 * mu * FZ_F)  # Fy odd
            np.testing.assert_allclose(on[2], -op[2], rtol=0, atol=1e-12 * mu * FZ_F * L)


# ---------------------------------------------------------------------------
# Combined slip (Eq. 34)
# ---------------------------------------------------------------------------
ALPHA_GRID = np.concatenate([np.linspace(-1.2, 1.2, 481), [0.0, 0.4345, -0.4345]])


@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("fz", (FZ_F, FZ_R))
def test_combined_reduces_to_pure_at_zero_kappa(mu, fz):
    # The grid reaches |alpha| = 1.2 rad, far into full sliding for every mu.
    fy, ta = pure(ALPHA_GRID, mu, fz)
    out = comb(0.0, ALPHA_GRID, mu, fz)
    # Fx = force_per_u * sx with sx = 0 exactly -> exactly 0.
    np.testing.assert_array_equal(out[0], 0.0)
    # Same polynomial written two ways: round-off, atol 1e-9 of the scale.
    np.testing.assert_allclose(out[1], fy, rtol=0, atol=1e-9 * mu * fz)
    np.testing.assert_allclose(out[2], ta, rtol=0, atol=1e-9 * mu * fz * L)
    # With a longitudinal stiffness given, only Fy and tau_a must reduce.
    for ck in (1.8e4, 1.6e5, 2.0 * C_ALPHA):
        out = comb(0.0, ALPHA_GRID, mu, fz, ck)
        np.testing.assert_allclose(out[1], fy, rtol=0, atol=1e-9 * mu * fz)
        np.testing.assert_allclose(out[2], ta, rtol=0, atol=1e-9 * mu * fz * L)


def test_combined_matches_equation_34_as_printed():
    # Isotropic model against the NumPy Eq. 34 above, on a (kappa, alpha) grid
    # that covers both branches.  atol 1e-9 mu Fz: the model writes F/sigma
    # without a division, so results agree to round-off, not bit-for-bit.
    kk, aa = np.meshgrid(np.linspace(-0.6, 1.5, 43), np.linspace(-1.2, 1.2, 49))
    for mu, fz in ((1.0, FZ_F), (0.4, FZ_R)):
        out = comb(kk.ravel(), aa.ravel(), mu, fz)
        fx, fy, mz = ref_combined(kk.ravel(), aa.ravel(), mu, fz)
        np.testing.assert_allclose(out[0], fx, rtol=0, atol=1e-9 * mu * fz)
        np.testing.assert_allclose(out[1], fy, rtol=0, atol=1e-9 * mu * fz)
        np.testing.assert_allclose(out[2], mz, rtol=0, atol=1e-9 * mu * fz * L)


@pytest.mark.parametrize("ck", (None, 1.8e4, 1.6e5), ids=["isotropic", "ice", "concrete"])
@pytest.mark.parametrize("mu", (0.2, 1.0))
def test_friction_circle(ck, mu):
    # sqrt(Fx^2 + Fy^2) <= mu Fz everywhere; 1e-12 relative slack for round-off.
    kk, aa = np.meshgrid(np.linspace(-0.9, 3.0, 79), np.linspace(-1.4, 1.4, 57))
    out = comb(kk.ravel(), aa.ravel(), mu, FZ_F, ck)
    mag = np.hypot(out[0], out[1])
    assert np.all(mag <= mu * FZ_F * (1.0 + 1e-12))
    # The bound is attained (saturated points exist on this grid), so the test
    # would catch a force that exceeds the circle anywhere in sliding.
    assert mag.max() == pytest.approx(mu * FZ_F, rel=1e-12)


@pytest.mark.parametrize("ck", (None, 1.8e4, 6.6e4, 1.6e5))
@pytest.mark.parametrize("mu", (0.2, 1.0))
def test_longitudinal_slip_stiffness(ck, mu):
    # dFx/dkappa at kappa = alpha = 0: 2 cp l^2 (isotropic) or C_kappa.
    # rtol 1e-9: the slip norm is floored at u^2 = 1e-20, i.e. u = 1e-10, which
    # enters as 3 - 3u (relative 1e-10).
    if ck is None:
        jac = np.asarray(COMB_JAC(0.0, 0.0, mu, FZ_F))
        expected = C_ALPHA
    else:
        jac = np.asarray(COMB_CK_JAC(0.0, 0.0, mu, FZ_F, ck))
        expected = ck
    assert jac[0, 0] == pytest.approx(expected, rel=1e-9)
    # Small finite slip kappa = 1e-4: Fx/kappa = K (1 - u + u^2/3) / (1 + kappa)
    # with u = theta_x kappa / (1 + kappa) <= 52 * 1e-4 = 5.2e-3 (theta_x largest
    # for C_kappa = 1.6e5 at mu = 0.2), so within 1 %.
    out = comb(1e-4, 0.0, mu, FZ_F, ck)
    assert out[0, 0] / 1e-4 == pytest.approx(expected, rel=0.01)


def test_trail_times_lateral_force_is_aligning_moment():
    # Eq. 34: |tau_a| = t(sigma) |Fy| below saturation.  Points with u < 0.95
    # selected with the independent u = theta sigma.  rtol 1e-12 (round-off).
    kk, aa = np.meshgrid(np.linspace(-0.4, 1.0, 29), np.linspace(-0.5, 0.5, 41))
    k, a = kk.ravel(), aa.ravel()
    for mu, fz in ((1.0, FZ_F), (0.5, FZ_R)):
        theta = theta_of(mu, fz)
        u = theta * np.hypot(k / (1 + k), np.tan(a) / (1 + k))
        keep = (u < 0.95) & (np.abs(a) > 1e-3)
        assert keep.sum() > 100
        out = comb(k[keep], a[keep], mu, fz)
        t = np.asarray(TRAIL(k[keep].reshape(1, -1), a[keep].reshape(1, -1), mu, fz)).ravel()
        np.testing.assert_allclose(t * np.abs(out[1]), np.abs(out[2]), rtol=1e-12)
        # Independent closed form of t: l (1-u)^3 / (3 - 3u + u^2).
        uk = u[keep]
        np.testing.assert_allclose(t, L * (1 - uk) ** 3 / (3 - 3 * uk + uk**2), rtol=1e-12)
    # Classic brush result: the trail at zero slip is l/3 (one third of the half
    # length behind the centre).  rtol 1e-9 for the 1e-10 slip floor.
    assert float(TRAIL(0.0, 0.0, 1.0, FZ_F)) == pytest.approx(L / 3.0, rel=1e-9)
    # ... and zero in full sliding.
    assert float(TRAIL(0.0, 1.0, 1.0, FZ_F)) == 0.0


@pytest.mark.parametrize(("kappa", "alpha"), [(0.0, 0.0), (-0.5, 0.0)])
@pytest.mark.parametrize("ck", (None, 6.6e4))
def test_finite_at_zero_and_braking_slip(kappa, alpha, ck):
    mu, fz = 0.8, FZ_F
    if ck is None:
        out = np.asarray(COMB(kappa, alpha, mu, fz)).ravel()
        jac = np.asarray(COMB_JAC(kappa, alpha, mu, fz))
    else:
        out = np.asarray(COMB_CK(kappa, alpha, mu, fz, ck)).ravel()
        jac = np.asarray(COMB_CK_JAC(kappa, alpha, mu, fz, ck))
    assert np.all(np.isfinite(out)) and np.all(np.isfinite(jac))
    if kappa == 0.0:
        np.testing.assert_array_equal(out, 0.0)
    else:
        # kappa = -0.5: sigma_x = -1, theta_x sigma_x <= -1 -> full sliding in
        # braking, Fx = -mu Fz, Fy = tau_a = 0 (pure longitudinal).  For
        # C_kappa = 6.6e4: theta_x = 2 * theta_y = 4.3, also sliding.
        assert out[0] == pytest.approx(-mu * fz, rel=1e-12)
        assert out[1] == 0.0 and out[2] == 0.0
    # Pure slip and the trail at alpha = 0 are finite and differentiable too.
    assert np.all(np.isfinite(np.asarray(PURE_JAC(0.0, mu, fz))))
    tr = pneumatic_trail(_k, _al, _mu, _fz, CP, L)
    tj = ca.Function("tj", [_k, _al, _mu, _fz], [ca.jacobian(tr, ca.vertcat(_k, _al, _mu))])
    assert np.all(np.isfinite(np.asarray(tj(kappa, alpha, mu, fz))))


# ---------------------------------------------------------------------------
# Exact derivatives against central finite differences
# ---------------------------------------------------------------------------
# Step h = 1e-6 in alpha [rad], mu [-], kappa [-].  Error of a central
# difference: h^2 |f'''| / 6 + eps |f| / h.  With |f| <= mu Fz ~ 5e3 and
# |f'''| <~ mu Fz theta^3 * 10 ~ 5e5 in these units: ~1e-7 + 1e-6, i.e. below
# 1e-5 absolute.  Tolerance: 1e-7 * (|J| + mu Fz) (~5e-4 at least), a 50x margin
# over the estimate and far below the O(1) error of a wrong derivative.
H = 1e-6

PURE_POINTS = [  # (alpha, mu, Fz) with |rho| in (0.05, 0.95), rho != 0
    (0.03, 1.0, FZ_F), (-0.1, 1.0, FZ_R), (0.25, 0.8, FZ_F), (-0.05, 0.3, 3000.0),
    (0.08, 0.5, FZ_R),
]


@pytest.mark.parametrize(("alpha", "mu", "fz"), PURE_POINTS)
def test_pure_slip_jacobian_vs_finite_differences(alpha, mu, fz):
    rho = theta_of(mu, fz) * math.tan(alpha)
    assert 0.05 < abs(rho) < 0.95  # away from the kinks
    jac = np.asarray(PURE_JAC(alpha, mu, fz))
    x0 = np.array([alpha, mu, fz])
    for j, hj in enumerate((H, H, H * fz)):  # Fz step relative to Fz
        xp, xm = x0.copy(), x0.copy()
        xp[j] += hj
        xm[j] -= hj
        fd = (np.array(pure(xp[0], xp[1], xp[2])) - np.array(pure(xm[0], xm[1], xm[2])))
        fd = fd.ravel() / (2.0 * hj)
        scale = np.array([mu * fz, mu * fz * L]) / (1.0 if j < 2 else fz)
        np.testing.assert_array_less(np.abs(jac[:, j] - fd), 1e-7 * (np.abs(jac[:, j]) + scale))


COMB_POINTS = [  # (kappa, alpha, mu, C_kappa) with u away from 0 and 1
    (0.03, 0.05, 1.0, None), (-0.05, -0.08, 0.7, None), (0.2, 0.15, 1.0, None),
    (0.5, -0.3, 0.4, None),  # saturated side (u ~ 3), smooth there
    (0.01, 0.04, 0.9, 1.6e5), (-0.02, -0.1, 0.5, 6.6e4), (0.4, 0.2, 0.3, 1.8e4),
]


@pytest.mark.parametrize(("kappa", "alpha", "mu", "ck"), COMB_POINTS)
def test_combined_jacobian_vs_finite_differences(kappa, alpha, mu, ck):
    fz = FZ_F
    theta_y = theta_of(mu, fz)
    theta_x = theta_y * (1.0 if ck is None else ck / C_ALPHA)
    u = math.hypot(theta_x * kappa / (1 + kappa), theta_y * math.tan(alpha) / (1 + kappa))
    assert abs(u - 1.0) > 0.05 and u > 0.05  # away from the kinks

    def ev(x):
        if ck is None:
            return np.asarray(COMB(x[0], x[1], x[2], fz)).ravel()
        return np.asarray(COMB_CK(x[0], x[1], x[2], fz, ck)).ravel()

    if ck is None:
        jac = np.asarray(COMB_JAC(kappa, alpha, mu, fz))
    else:
        jac = np.asarray(COMB_CK_JAC(kappa, alpha, mu, fz, ck))
    x0 = np.array([kappa, alpha, mu])
    scale = np.array([mu * fz, mu * fz, mu * fz * L])
    for j in range(3):
        xp, xm = x0.copy(), x0.copy()
        xp[j] += H
        xm[j] -= H
        fd = (ev(xp) - ev(xm)) / (2.0 * H)
        np.testing.assert_array_less(np.abs(jac[:, j] - fd), 1e-7 * (np.abs(jac[:, j]) + scale))
    # Guard against a vacuous comparison: derivatives are not all zero.
    assert np.abs(jac[:, :3]).max() > 100.0


def test_wrapper_functions_agree_with_builders():
    # The named Functions of models/functions.py compute the same expressions;
    # C_kappa <= 0 selects the isotropic model.  rtol 1e-14 (same flops).
    f = brush_pure_slip_function()
    fy, ta = f(-0.07, 0.9, FZ_F, CP, L)
    fy_ref, ta_ref = ref_pure(-0.07, 0.9, FZ_F)
    assert float(fy) == pytest.approx(float(fy_ref), rel=1e-12)
    assert float(ta) == pytest.approx(float(ta_ref), rel=1e-12)
    g = brush_combined_slip_function()
    iso = np.asarray(ca.vertcat(*g(0.1, -0.07, 0.9, FZ_F, CP, L, 0.0))).ravel()
    np.testing.assert_allclose(iso, np.asarray(COMB(0.1, -0.07, 0.9, FZ_F)).ravel(), rtol=1e-14)
    ani = np.asarray(ca.vertcat(*g(0.1, -0.07, 0.9, FZ_F, CP, L, 1.6e5))).ravel()
    np.testing.assert_allclose(ani, np.asarray(COMB_CK(0.1, -0.07, 0.9, FZ_F, 1.6e5)).ravel(),
                               rtol=1e-14)
