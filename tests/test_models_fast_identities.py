"""The cheaper forms of models/ that the estimator step is generated from equal the
expressions they replace (docs/deploy.md, "Speed of the step").

* :func:`~frictionlab.models.casadi_ops.safe_tan` is one ``tan`` call on the clipped angle
  instead of ``sin / max(cos, TAN_COS_FLOOR)``;
* :func:`~frictionlab.models.brush.brush_combined_slip` takes the slip norm of a wheel
  whose slip ratio (or slip angle) is 0 in the expression as ``|s|`` instead of
  ``sqrt(s^2)``.

The references are the former expressions: ``sin/cos`` written again here, and
the Brush with its shortcut turned off.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from frictionlab.models import brush
from frictionlab.models.brush import brush_combined_slip
from frictionlab.models.casadi_ops import TAN_ANGLE_MAX, TAN_COS_FLOOR, safe_tan

CP, L = 1.65e6, 0.1  # Table 1 tread stiffness [N/m^2] and half contact length [m]
FZ = 5096.9  # static front tire load of the Jaguar S-type [N]

_x = ca.SX.sym("x")
SAFE_TAN = ca.Function("safe_tan", [_x], [safe_tan(_x), ca.jacobian(safe_tan(_x), _x)])
FORMER_TAN = ca.Function("former", [_x], [ca.sin(_x) / ca.fmax(ca.cos(_x), TAN_COS_FLOOR)])


def test_safe_tan_equals_sin_over_cos_below_the_clip():
    # rtol 4e-16 (two ulp): tan and sin/cos are each correctly rounded to within one ulp
    # of the same number.  Angles up to 1.5 rad (tan = 14): every use in the models.
    angles = np.linspace(-1.5, 1.5, 30001)
    new = np.asarray(SAFE_TAN(angles)[0]).ravel()
    old = np.asarray(FORMER_TAN(angles)).ravel()
    np.testing.assert_allclose(new, old, rtol=4e-16, atol=0)
    # and its derivative is sec^2 (CasADi's exact derivative of tan), rtol 1e-15
    d = np.asarray(SAFE_TAN(angles)[1]).ravel()
    np.testing.assert_allclose(d, 1.0 / np.cos(angles) ** 2, rtol=1e-15, atol=0)


def test_safe_tan_saturates_with_the_sign_of_the_angle():
    # At the clip cos = TAN_COS_FLOOR, so tan = 1/TAN_COS_FLOOR to a relative 1e-9 (the
    # sine there is 1 - 5e-13); beyond it the value is held, with the angle's sign.
    assert math.cos(TAN_ANGLE_MAX) == pytest.approx(TAN_COS_FLOOR, rel=1e-9)
    cap = float(SAFE_TAN(TAN_ANGLE_MAX)[0])
    assert cap == pytest.approx(1.0 / TAN_COS_FLOOR, rel=1e-9)
    for angle in (TAN_ANGLE_MAX + 1e-9, math.pi / 2, 2.0, 4.3):
        assert float(SAFE_TAN(angle)[0]) == cap
        assert float(SAFE_TAN(-angle)[0]) == -cap
        assert float(SAFE_TAN(angle)[1]) == 0.0


@pytest.mark.parametrize("pure", ["lateral", "longitudinal"])
def test_pure_slip_norm_without_sqrt_equals_the_sqrt_form(pure, monkeypatch):
    # sqrt(s*s) == |s| exactly in IEEE binary64 (round to nearest, no under/overflow),
    # so the forces and their derivatives are the same numbers: tolerance 0 on the
    # values, rtol 1e-15 on the derivatives (CasADi's derivative of the two forms is
    # written with different operations, sign(s) against s/u).
    k, a, mu, ck = (ca.SX.sym(n) for n in ("k", "a", "mu", "ck"))
    kappa, alpha = (0.0, a) if pure == "lateral" else (k, 0.0)
    args = [a if pure == "lateral" else k, mu, ck]
    grid = np.linspace(-0.6, 0.6, 2401) if pure == "lateral" else np.linspace(-0.5, 1.0, 2401)
    new = ca.vertcat(*brush_combined_slip(kappa, alpha, mu, FZ, CP, L, ck))
    # the former expression: the same function with the shortcut turned off
    monkeypatch.setattr(brush, "_is_structural_zero", lambda x: False)
    old = ca.vertcat(*brush_combined_slip(kappa, alpha, mu, FZ, CP, L, ck))
    assert "sqrt" not in str(new) and "sqrt" in str(old)
    f_new = ca.Function("new", args, [new, ca.jacobian(new, ca.vertcat(*args))])
    f_old = ca.Function("old", args, [old, ca.jacobian(old, ca.vertcat(*args))])
    for mu_v in (0.2, 0.5, 1.0):
        ck_v = 1.3 * 2.0 * CP * L**2
        v_new, j_new = (np.asarray(x) for x in f_new(grid[None, :], mu_v, ck_v))
        v_old, j_old = (np.asarray(x) for x in f_old(grid[None, :], mu_v, ck_v))
        np.testing.assert_array_equal(v_new, v_old)
        np.testing.assert_allclose(j_new, j_old, rtol=1e-15, atol=1e-9)
