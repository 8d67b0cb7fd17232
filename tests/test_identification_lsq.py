"""The least-squares layer's convergence test: a stop of IPOPT that is still a solution."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from frictionlab.identification.lsq import LeastSquaresProblem, stationary

RNG = np.random.default_rng(3)
A = RNG.normal(size=(40, 3))
B = A @ np.array([1.0, -2.0, 0.5]) + 0.1 * RNG.normal(size=40)
X_LS = np.linalg.lstsq(A, B, rcond=None)[0]
FREE = (-np.inf * np.ones(3), np.inf * np.ones(3))


def test_the_least_squares_solution_is_stationary():
    assert stationary(A, A @ X_LS - B, X_LS, *FREE)


def test_a_point_off_the_solution_is_not():
    x = X_LS + np.array([1e-4, 0.0, 0.0])
    assert not stationary(A, A @ x - B, x, *FREE)


def test_a_bound_that_holds_the_gradient_back_counts_as_stationary():
    # minimum of the first variable pushed against an upper bound below its optimum
    ub = np.array([X_LS[0] - 0.3, np.inf, np.inf])
    x = np.linalg.lstsq(A[:, 1:], B - A[:, 0] * ub[0], rcond=None)[0]
    x = np.concatenate([[ub[0]], x])
    r = A @ x - B
    assert (A.T @ r)[0] < 0.0  # the gradient wants x0 larger: the bound holds it
    assert stationary(A, r, x, FREE[0], ub)
    assert not stationary(A, r, x, *FREE)  # without the bound it is no solution


def test_non_finite_values_are_never_stationary():
    r = A @ X_LS - B
    r[0] = np.nan
    assert not stationary(A, r, X_LS, *FREE)


def test_a_stall_at_the_optimum_is_accepted_and_one_before_it_is_not():
    x = ca.SX.sym("x", 3)
    prob = LeastSquaresProblem(x, ca.mtimes(ca.DM(A), x) - ca.DM(B), max_iter=1)
    sol = prob.solve(X_LS, raise_on_failure=False)   # starts at the optimum: stationary
    assert sol.success
    far = prob.solve(X_LS + 5.0, raise_on_failure=False)
    assert far.status == "Maximum_Iterations_Exceeded" or far.success
    if far.status == "Maximum_Iterations_Exceeded":
        assert not far.success


@pytest.mark.slow
def test_the_eiv_fit_converges_under_a_rounding_perturbation(monkeypatch):
    """The errors-in-variables stage starts at the previous stage's optimum; a 1e-12
    change of the wheel loads (a different order of the same arithmetic) made IPOPT stop
    with Search_Direction_Becomes_Too_Small there, which used to fail the whole fit."""
    from dataclasses import replace

    from identification_support import vx_noise_only_log

    import frictionlab.identification.preprocess as pre
    import frictionlab.identification.tire as tire
    from frictionlab.config import load_dataclass, load_vehicle, resolve_config
    from frictionlab.identification.api import identify
    from frictionlab.identification.settings import IdentificationSettings

    original = pre.wheel_loads
    monkeypatch.setattr(tire, "wheel_loads", lambda *a: {
        k: v * (1.0 + 1e-12) for k, v in original(*a).items()})
    truth = load_vehicle("test_truth")
    lg = vx_noise_only_log("steady_state", seed=2)
    s = load_dataclass(resolve_config("default", "identification"), IdentificationSettings)
    s = replace(s, tire=replace(s.tire, load_lag=0.08))
    res = identify([lg], load_vehicle("jaguar_s_type"), s, only="tire")
    p = res.parameter("tire.l")
    assert abs(p.value - truth.tire.l) < 2.0 * p.std_error
