"""RK4 sub-step count of the estimator from the fastest pole of its continuous part.

The observer error dynamics ``A - L C`` (Eq. 9) are evaluated with CasADi
Jacobians on a grid of operating points (normalised slip angles, mu, speed) for
the gains in use; the state-variable and low-pass filters add their own poles.
``n_sub = ceil(|lambda|_max dt / margin)`` keeps every ``|lambda dt_sub|`` inside
RK4's stability region (|lambda dt| < 2.78 on the real axis).

The sub-steps are unrolled in the generated step (C code and CasADi graph), so their
number is capped at :data:`MAX_SUBSTEPS`: a gain or filter far too fast for the sample
rate (``k4: 1.0e+6``, ``filter_bandwidth: 1e+6``) is refused with a
:class:`~frictionlab.errors.UserInputError` naming it, instead of unrolling 10^5-10^8
sub-steps and never finishing the code generation.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from frictionlab.errors import UserInputError
from frictionlab.models.brush import slip_angle_at_saturation
from frictionlab.models.lateral_plant import WheelInputs, lateral_model, wheel_loads
from frictionlab.models.observer_gain import observer_gain_matrix
from frictionlab.models.parameters import ObserverGains, VehicleParameters
from frictionlab.runtime.settings import EstimatorSettings

MAX_SUBSTEPS = 64
"""Most RK4 sub-steps per sample: the packaged configs need 1-4 at 100 Hz (``eq22_x10``
gains: 3-4); beyond 64 the configs are refused (see :func:`substep_count`)."""

_GAIN_NAMES = ("p1", "k1", "k2", "k3", "k4")


def substep_count(lam: float, source: str, remedy: str, settings: EstimatorSettings) -> int:
    """RK4 sub-steps per sample, ``max(1, ceil(lam dt / rk4_margin))``, at most the cap.

    Parameters
    ----------
    lam : float
        Largest pole magnitude [1/s].
    source : str
        What gives that pole, for the message (``"k4 = 1e+06"``).
    remedy : str
        What to change (``"lower k4"``, ``"lower filter_bandwidth"``).
    settings : EstimatorSettings
        ``rate`` and ``rk4_margin``.

    Raises
    ------
    UserInputError
        If the pole is not finite, or more than :data:`MAX_SUBSTEPS` sub-steps would be
        needed (the message names `source`, the rate, the margin and the remedy).
    """
    if not (math.isfinite(lam) and lam >= 0.0):
        raise UserInputError(f"the fastest pole of the estimator ({source}) is not finite "
                             f"(|lambda_max| = {lam!r} 1/s): check the vehicle, gains and "
                             "estimator settings")
    need = lam / settings.rate / settings.rk4_margin
    if need > MAX_SUBSTEPS:
        raise UserInputError(
            f"{source} gives |lambda_max| = {lam:.3g} 1/s; at rate {settings.rate:g} Hz and "
            f"rk4_margin {settings.rk4_margin:g} that needs {math.ceil(min(need, 1e18)):.4g} "
            f"RK4 sub-steps per sample, more than the cap {MAX_SUBSTEPS}: {remedy}, or "
            "raise rate or rk4_margin")
    return max(1, math.ceil(need))


def _fastest_gain(veh: VehicleParameters, gains: ObserverGains, settings: EstimatorSettings,
                  lam_obs: float) -> tuple[str, str]:
    """``(source, remedy)`` of the observer's fastest pole: the gain whose halving lowers it
    most, or the vehicle's own dynamics if no gain matters."""
    best, drop = None, 0.0
    for name in _GAIN_NAMES:
        half = dataclasses.replace(gains, **{name: 0.5 * getattr(gains, name)})
        with np.errstate(all="ignore"):
            lam = float(np.max(observer_poles(veh, half, settings)))
        if math.isfinite(lam) and lam_obs - lam > drop:
            best, drop = name, lam_obs - lam
    if best is None or drop < 0.1 * lam_obs:
        return ("the observer's own dynamics (Eq. 9: tire.cp, tire.l, mass, a, b of the "
                "vehicle)", "lower the gains")
    return f"{best} = {getattr(gains, best):g}", f"lower {best}"


@dataclass(frozen=True)
class SubStepChoice:
    """The RK4 sub-step decision, recorded in the build manifest.

    Attributes
    ----------
    lambda_max : largest |eigenvalue| over the grid and the filters [1/s]
    lambda_observer : largest |eigenvalue| of A - L C over the grid [1/s]
    n_sub : sub-steps per sample at the nominal rate
    dt_nominal : 1 / rate [s]
    dt_max : largest sample interval for which the choice stays stable [s]
    grid_points : operating points evaluated
    """

    lambda_max: float
    lambda_observer: float
    n_sub: int
    dt_nominal: float
    dt_max: float
    grid_points: int


def operating_grid(veh: VehicleParameters, settings: EstimatorSettings, speeds,
                   n_alpha: int = 15, n_mu: int = 8) -> np.ndarray:
    """Operating points ``(alpha_f, mu, vx, r)`` (4, n) where the estimators' poles are
    evaluated: ``n_mu`` frictions over ``[max(mu_min, 0.1), mu_max]``, front and rear
    slip angles over 95 % of their saturation angles (Eq. 23) in ``n_alpha`` steps each,
    every speed [m/s], and the yaw rate that makes the two slip angles consistent
    (Eq. 3 with ``delta = 0``)."""
    pts = []
    for mu in np.linspace(max(settings.mu_min, 0.1), settings.mu_max, n_mu):
        sl_f = float(slip_angle_at_saturation(mu, veh.Fz_front, veh.tire.cp, veh.tire.l))
        sl_r = float(slip_angle_at_saturation(mu, veh.Fz_rear, veh.tire.cp, veh.tire.l))
        for af in np.linspace(-0.95, 0.95, n_alpha) * sl_f:
            for ar in np.linspace(-0.95, 0.95, n_alpha) * sl_r:
                for v in speeds:
                    pts.append((af, mu, v, (af - ar) * v / veh.wheelbase))
    return np.asarray(pts).T


def observer_poles(veh: VehicleParameters, gains: ObserverGains, settings: EstimatorSettings,
                   n_alpha: int = 15, n_mu: int = 8, speeds=(5.0, 10.0, 20.0, 40.0)) -> np.ndarray:
    """|eigenvalues| of ``A - L C`` (Eq. 9) on a grid of operating points [1/s]."""
    x, th, vx, r = (ca.SX.sym(n) for n in ("x", "th", "vx", "r"))
    loads = wheel_loads(veh, 0.0, 0.0, False)
    f, h = lateral_model(x, th, vx, r, 0.0, 0.0, WheelInputs((0.0,) * 4, loads), veh)
    z = ca.vertcat(x, th)
    C = ca.jacobian(h, z)  # noqa: N806
    A = ca.vertcat(ca.jacobian(f, z), ca.DM.zeros(1, 2))  # noqa: N806
    fx = ca.jacobian(f, x)
    L = observer_gain_matrix(gains.l1_form, gains.k1, gains.k2, gains.k3, gains.k4,  # noqa: N806
                             C, fx)
    M = A - ca.mtimes(L, C)  # noqa: N806
    fn = ca.Function("closed_loop", [x, th, vx, r], [ca.reshape(M, 4, 1)])
    P = operating_grid(veh, settings, speeds, n_alpha, n_mu)  # noqa: N806
    m = np.asarray(fn.map(P.shape[1])(P[0:1], P[1:2], P[2:3], P[3:4]))
    mats = m.T.reshape(-1, 2, 2, order="F")
    return np.abs(np.linalg.eigvals(mats)).ravel()


def choose_substeps(veh: VehicleParameters, gains: ObserverGains,
                    settings: EstimatorSettings) -> SubStepChoice:
    """Sub-steps per sample so that ``|lambda_max| dt_sub <= settings.rk4_margin``.

    Raises
    ------
    UserInputError
        More than :data:`MAX_SUBSTEPS` would be needed, naming the gain or filter
        setting that gives the fastest pole (see :func:`substep_count`).
    """
    with np.errstate(all="ignore"):
        lam_obs = float(np.max(observer_poles(veh, gains, settings)))
    filters = {name: 2.0 * math.pi * getattr(settings, name)
               for name in ("filter_bandwidth", "moment_filter", "slip_filter")}
    lam = max([lam_obs, *filters.values()])
    dt = 1.0 / settings.rate
    if lam_obs >= max(filters.values()) or not math.isfinite(lam_obs):
        source, remedy = ("the observer", "lower the gains")
        if lam_obs / settings.rate / settings.rk4_margin > MAX_SUBSTEPS:
            source, remedy = _fastest_gain(veh, gains, settings, lam_obs)
    else:
        knob = max(filters, key=filters.__getitem__)
        source, remedy = f"{knob} = {getattr(settings, knob):g} Hz", f"lower {knob}"
    n_sub = substep_count(lam if math.isfinite(lam_obs) else lam_obs, source, remedy,
                          settings)
    n_grid = 8 * 15 * 15 * 4
    return SubStepChoice(lam, lam_obs, n_sub, dt, n_sub * settings.rk4_margin / lam, n_grid)
