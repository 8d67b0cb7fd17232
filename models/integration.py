"""Explicit Runge-Kutta integration of symbolic right-hand sides (one helper for all).

The estimator step, the EKF prediction, the steering output-error fit, the joint
validation and the design's closed-loop check all integrate CasADi expressions over a
sample interval with classic RK4, unrolled into the expression graph (so the result is
differentiable and can be exported to C).  RK4 is stable for ``|lambda h| < 2.78`` on
the negative real axis; the caller chooses the sub-step count for its fastest pole
(:mod:`frictionlab.runtime.stability`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from frictionlab.errors import UserInputError


def rk4(rhs: Callable[..., Any], z, dt, n_sub: int = 1, *, timed: bool = False):
    """State after ``dt`` of ``z' = rhs(z)`` by ``n_sub`` classic RK4 sub-steps.

    Parameters
    ----------
    rhs : callable
        ``rhs(z)`` -> time derivative of ``z`` (same shape; SX, MX, DM or numpy); with
        ``timed``, ``rhs(z, c)`` where ``c`` (a Python float in [0, 1]) is the stage's
        position in the interval as a fraction of ``dt`` -- for time-varying inputs
        (``t0 + c dt``) or inputs sampled at the start, midpoint and end (``c`` = 0,
        1/2, 1 with one sub-step).  Inputs held over the interval are captured by the
        closure.
    z : state at the start of the interval
    dt : interval [s] (number or symbol)
    n_sub : sub-steps (>= 1), each of length ``dt / n_sub``
    timed : pass the stage position ``c`` to ``rhs``

    Returns
    -------
    State at the end of the interval (fourth-order accurate: local error O(h^5)).
    """
    n = int(n_sub)
    if n < 1:
        raise UserInputError(f"RK4 needs at least one sub-step, got n_sub = {n_sub}")
    h = dt / n
    f = rhs if timed else (lambda x, _c: rhs(x))
    for i in range(n):
        c0, cm, c1 = i / n, (i + 0.5) / n, (i + 1) / n
        k1 = f(z, c0)
        k2 = f(z + 0.5 * h * k1, cm)
        k3 = f(z + 0.5 * h * k2, cm)
        k4 = f(z + h * k3, c1)
        z = z + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return z


__all__ = ["rk4"]
