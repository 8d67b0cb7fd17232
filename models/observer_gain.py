"""The observer gain of Eq. 16, written once for design, the stability check and runtime.

Gain factors ``(k1, k2, k3, k4)`` and the Jacobians at the estimate ``(x_hat,
theta_hat)`` give (Eq. 16)::

    L = [[l1, k2 dh2/dx], [k3 dh1/dtheta, k4 dh2/dtheta]]

with ``l1`` in one of the readings :data:`~frictionlab.models.parameters.L1_FORMS`
(EQUATIONS.md section 4): ``plain`` ``k1 h1x``; ``ratio`` ``k1 (h1x + fx/h1x)``;
``split`` ``k1 h1x + fx/h1x``; ``product`` ``k1 (h1x - fx h1x)``.

Division guard: ``fx / h1x`` is evaluated as ``fx h1x / (h1x^2 + H1X_FLOOR^2)``.  It
equals ``fx / h1x`` to a relative 1e-8 whenever ``|h1x| > 1e4 H1X_FLOOR`` (the
nominal ``|h1x|`` is ~1.3e5 N/rad) and tends to 0 instead of 0/0 when both axles
saturate (``h1x = fx = 0``).
"""

from __future__ import annotations

import casadi as ca

from frictionlab.errors import UserInputError
from frictionlab.models.parameters import L1_FORMS

H1X_FLOOR = 1.0
"""Guard of the divisor ``dh1/dx`` [N/rad] in the ``ratio`` and ``split`` readings."""


def check_l1_form(l1_form: str) -> str:
    """Return ``l1_form`` or raise :class:`UserInputError` naming the known readings."""
    if l1_form not in L1_FORMS:
        raise UserInputError(f"unknown l1_form {l1_form!r}; expected one of {L1_FORMS}")
    return l1_form


def guarded_ratio(num, den, floor: float = H1X_FLOOR):
    """``num / den`` guarded as ``num den / (den^2 + floor^2)`` (see module notes)."""
    return num * den / (den**2 + floor**2)


def l1_expression(l1_form: str, k1, h1x, fx):
    """``l1`` of Eq. 16 in the reading ``l1_form`` [rad/(s N)].

    Parameters
    ----------
    l1_form : str
        One of :data:`L1_FORMS`.
    k1 : gain factor [-]
    h1x : ``dh1/dx`` at ``(x_hat, theta_hat)`` [N/rad]
    fx : ``df/dx`` at ``(x_hat, theta_hat)`` [1/s]
    """
    check_l1_form(l1_form)
    if l1_form == "plain":
        return k1 * h1x
    if l1_form == "ratio":
        return k1 * (h1x + guarded_ratio(fx, h1x))
    if l1_form == "split":
        return k1 * h1x + guarded_ratio(fx, h1x)
    return k1 * (h1x - fx * h1x)  # product


def observer_gain_matrix(l1_form: str, k1, k2, k3, k4, C, fx):  # noqa: N803
    """The 2x2 gain ``L`` of Eq. 16.

    Parameters
    ----------
    l1_form : reading of ``l1`` (:data:`L1_FORMS`)
    k1, k2, k3, k4 : gain factors (numbers or symbols)
    C : 2x2 ``dH/dz`` at the estimate, ``z = (alpha_f, mu)`` (rows: lateral force [N],
        aligning moment [N m])
    fx : ``df/dalpha_f`` at the estimate [1/s]

    Returns
    -------
    SX/MX 2x2 [rad/(s N), rad/(s N m); 1/N, 1/(N m)]
    """
    return ca.blockcat([[l1_expression(l1_form, k1, C[0, 0], fx), k2 * C[1, 0]],
                        [k3 * C[0, 1], k4 * C[1, 1]]])


__all__ = ["H1X_FLOOR", "check_l1_form", "guarded_ratio", "l1_expression",
           "observer_gain_matrix"]
