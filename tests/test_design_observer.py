"""Observer Jacobians and gain family (design/observer.py; Eqs. 9, 10, 16, 20)."""

from __future__ import annotations

import numpy as np
import pytest

from frictionlab.config import load_vehicle
from frictionlab.design.observer import build_observer
from frictionlab.errors import UserInputError
from frictionlab.models.functions import parameter_vector

PAPER = np.array([52.4, 2.5e-9, 2.8e-6, 1.8e-8, 1.9e-4])
POINTS = [([-0.03, 0.9], [20.0, 0.1, 0.02, 0.01]), ([0.05, 0.5], [15.0, -0.2, -0.03, 0.0]),
          ([-0.01, 0.3], [25.0, 0.02, 0.0, -0.1])]


@pytest.fixture(scope="module")
def p():
    return parameter_vector(load_vehicle())


@pytest.mark.parametrize("z,u", POINTS)
def test_jacobians_match_central_differences(p, z, u):
    obs = build_observer("plain")
    A, C = (np.asarray(m) for m in obs.jacobians(z, u, p))
    h = np.array([1e-6, 1e-6])
    num_a, num_c = np.zeros((2, 2)), np.zeros((2, 2))
    for j in range(2):
        dz = np.zeros(2)
        dz[j] = h[j]
        fp, hp = (np.asarray(v).ravel() for v in obs.plant(np.add(z, dz), u, p))
        fm, hm = (np.asarray(v).ravel() for v in obs.plant(np.subtract(z, dz), u, p))
        num_a[:, j], num_c[:, j] = (fp - fm) / (2 * h[j]), (hp - hm) / (2 * h[j])
    # tolerance: central differences, h = 1e-6, smooth branch: relative 1e-5 of the scale
    np.testing.assert_allclose(A, num_a, rtol=1e-5, atol=1e-5 * np.abs(A).max())
    np.testing.assert_allclose(C, num_c, rtol=1e-5, atol=1e-5 * np.abs(C).max())


def _hand_reference(z, u, veh):
    """Hand-written Eq. 4/19/20 partials at one point (test-only reference)."""
    af, mu = z
    vx, r, delta, _ = u
    m, Iz, a, b = veh.mass, veh.yaw_inertia, veh.a, veh.b  # noqa: N806
    cp, ll = veh.tire.cp, veh.tire.l

    def tire(alpha, Fz):  # noqa: N803
        th = 2 * cp * ll**2 / (3 * mu * Fz)
        rho = th * np.tan(alpha)
        s = np.sign(rho)
        drho_da = th / np.cos(alpha) ** 2
        drho_dmu = -rho / mu
        fy = -3 * mu * Fz * rho * (1 - abs(rho) + rho**2 / 3)
        dfy_drho = -3 * mu * Fz * (1 - 2 * abs(rho) + rho**2)
        ta = mu * Fz * ll * rho * (1 - abs(rho)) ** 3
        dta_drho = mu * Fz * ll * ((1 - abs(rho)) ** 3 - 3 * abs(rho) * (1 - abs(rho)) ** 2)
        del s
        return (dfy_drho * drho_da, dfy_drho * drho_dmu + fy / mu,
                dta_drho * drho_da, dta_drho * drho_dmu + ta / mu)

    Fzf, Fzr = veh.Fz_front, veh.Fz_rear  # noqa: N806
    ar = af - (a + b) * r / vx + delta
    ff_a, ff_mu, tf_a, tf_mu = tire(af, Fzf)
    fr_a, fr_mu, _, _ = tire(ar, Fzr)
    h1x = 2 * ff_a * np.cos(delta) + 2 * fr_a
    h1t = 2 * ff_mu * np.cos(delta) + 2 * fr_mu
    h2x, h2t = 2 * tf_a, 2 * tf_mu
    cf, cr = 1 / (m * vx) + a**2 / (Iz * vx), 1 / (m * vx) - a * b / (Iz * vx)
    fx = cf * 2 * ff_a * np.cos(delta) + cr * 2 * fr_a
    return h1x, h1t, h2x, h2t, fx


@pytest.mark.parametrize("form", ["plain", "ratio", "split", "product"])
def test_gain_reduces_to_paper_expressions(p, form):
    veh = load_vehicle()
    z, u = POINTS[0]
    h1x, h1t, h2x, h2t, fx = _hand_reference(z, u, veh)
    k1, k2, k3, k4 = PAPER[1:]
    l1 = {"plain": k1 * h1x, "ratio": k1 * (h1x + fx / h1x), "split": k1 * h1x + fx / h1x,
          "product": k1 * (h1x - fx * h1x)}[form]
    expected = np.array([[l1, k2 * h2x], [k3 * h1t, k4 * h2t]])
    L = np.asarray(build_observer(form).gain(z, u, p, PAPER))  # noqa: N806
    # tolerance: relative 1e-6 (the guard changes fx/h1x by < 1e-10 here)
    np.testing.assert_allclose(L, expected, rtol=1e-6)


def test_unknown_l1_form_is_user_error():
    with pytest.raises(UserInputError, match="unknown l1_form 'quotient'"):
        build_observer("quotient")


def test_split_guard_is_finite_when_both_axles_saturate(p):
    obs = build_observer("split")
    L = np.asarray(obs.gain([-0.6, 0.4], [20.0, 0.0, 0.0, 0.0], p, PAPER))  # noqa: N806
    assert np.all(np.isfinite(L))
