"""Steering identification: J_eff, b_eff, k (and tau_f) of Eq. 5 from transient steering.

1. Equation error: ``J ddelta + b delta_dot + k delta + tau_f tanh(delta_dot/w) =
   tau_s + tau_m + tau_a_tot`` at every sample, derivatives from a zero-phase
   Savitzky-Golay filter (``delta_dot`` channel when present).  Linear in the
   parameters but biased by the noise on the differentiated regressors (errors in
   variables); used as the initial guess.
2. Output error: the steering dynamics are simulated (RK4 on the sample grid, inputs
   linear between samples) from the measured torques and compared with the measured
   delta; multiple shooting (states at every ``shooting_interval`` are decision
   variables, continuity as equality constraints), IPOPT with exact derivatives.
   This is the result.

The aligning moment ``tau_a_tot`` comes from ``tau_a_ref`` when the log has it, else from
the Brush model with the (identified) tire parameters and the slip angles from ``vy_ref``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from frictionlab.errors import UserInputError
from frictionlab.identification.common import make_estimate, rms
from frictionlab.identification.lsq import (
    LeastSquaresProblem,
    covariance,
    solve_least_squares,
)
from frictionlab.identification.preprocess import (
    lowpass,
    sample_time,
    savgol_derivative,
    wheel_kinematics,
    wheel_loads,
    white_noise_std,
)
from frictionlab.identification.results import FitResult
from frictionlab.identification.segments import Segment
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.io.record import Log
from frictionlab.models.brush import brush_combined_slip
from frictionlab.models.casadi_ops import smooth_sign
from frictionlab.models.integration import rk4
from frictionlab.models.parameters import VehicleParameters
from frictionlab.models.steering import steering_acceleration

log = logging.getLogger(__name__)

PARAM_NAMES = ("steering.J_eff", "steering.b_eff", "steering.k", "steering.coulomb_friction")
PARAM_UNITS = ("kg m^2", "N m s/rad", "N m/rad", "N m")


@dataclass(frozen=True)
class SteeringSegment:
    """Signals of one transient segment."""

    t: np.ndarray
    delta: np.ndarray
    delta_dot: np.ndarray
    delta_ddot: np.ndarray
    tau_in: np.ndarray
    dt: float
    tau_source: str


def aligning_moment(lg: Log, veh: VehicleParameters, settings: IdentificationSettings,
                    mu: float | None = None) -> tuple[np.ndarray, str]:
    """Front-axle aligning moment [N m]: ``tau_a_ref`` or the Brush model (Eq. 4)."""
    if lg.has("tau_a_ref"):
        return np.asarray(lg["tau_a_ref"]), "tau_a_ref"
    if not lg.has("vy_ref"):
        raise UserInputError(f"{lg.source or 'log'}: steering identification needs the "
                             "aligning moment: a 'tau_a_ref' column, or 'vy_ref' to compute it "
                             "from the Brush tire model")
    dt = sample_time(lg.t, lg.source)
    fs = settings.filters

    def lp(n):
        return lowpass(np.asarray(lg[n]), dt, 10.0, fs.lowpass_order)

    vx, vy, r, delta = lp("vx"), lp("vy_ref"), lp("r"), np.asarray(lg["delta"])
    ay = lp("ay")
    ax = lp("ax") if "ax" in lg else np.zeros_like(vx)
    if mu is None:
        mu = float(np.mean(lg["mu_ref"])) if "mu_ref" in lg else settings.tire.mu_default
    loads = wheel_loads(veh, ax, ay, settings.tire.load_transfer)
    kin = wheel_kinematics(veh, vx, vy, r, delta)
    tau = np.zeros_like(vx)
    for w in ("fl", "fr"):
        _, _, ta = brush_combined_slip(0.0, ca.DM(kin[w][0]), mu, ca.DM(loads[w]),
                                       veh.tire.cp, veh.tire.l)
        tau += np.asarray(ta).ravel()
    return tau, "brush model (vy_ref, identified tire)"


def steering_segments(logs: list[Log], segments: list[Segment], veh: VehicleParameters,
                      settings: IdentificationSettings,
                      mu: float | None = None) -> list[SteeringSegment]:
    """Signals of the transient segments."""
    fs = settings.filters
    out = []
    cache: dict[int, tuple[np.ndarray, str]] = {}
    for seg in segments:
        lg = logs[seg.log_index]
        if not lg.has("tau_s", "tau_m", "delta"):
            raise UserInputError(f"{lg.source or 'log'}: steering identification needs the "
                                 "steering torques 'tau_s' and 'tau_m'")
        dt = sample_time(lg.t, lg.source)
        if seg.log_index not in cache:
            cache[seg.log_index] = aligning_moment(lg, veh, settings, mu)
        tau_a, src = cache[seg.log_index]
        d = np.asarray(lg["delta"])
        if "delta_dot" in lg:
            dd = savgol_derivative(np.asarray(lg["delta_dot"]), dt, fs.savgol_window,
                                   fs.savgol_order, 0)
            ddd = savgol_derivative(np.asarray(lg["delta_dot"]), dt, fs.savgol_window,
                                    fs.savgol_order, 1)
        else:
            dd = savgol_derivative(d, dt, fs.savgol_window, fs.savgol_order, 1)
            ddd = savgol_derivative(d, dt, fs.savgol_window, fs.savgol_order, 2)
        sl = slice(seg.start, seg.stop)
        tau_in = np.asarray(lg["tau_s"]) + np.asarray(lg["tau_m"]) + tau_a
        out.append(SteeringSegment(np.asarray(lg.t)[sl], d[sl], dd[sl], ddd[sl], tau_in[sl],
                                   dt, src))
    return out


def _param_expr(x, p0, coulomb):
    J = p0[0] * ca.exp(x[0])  # noqa: N806
    b = p0[1] * ca.exp(x[1])
    k = p0[2] * ca.exp(x[2])
    tf = x[3] * p0[3] if coulomb else 0.0
    return J, b, k, tf


def _values_and_cov(xs, cov, p0, coulomb):
    vals = [p0[0] * np.exp(xs[0]), p0[1] * np.exp(xs[1]), p0[2] * np.exp(xs[2])]
    grads = [vals[0], vals[1], vals[2]]
    if coulomb:
        vals.append(xs[3] * p0[3])
        grads.append(p0[3])
    stds = [abs(g) * np.sqrt(max(cov[i, i], 0.0)) for i, g in enumerate(grads)]
    return vals, stds


def fit_equation_error(segs: list[SteeringSegment], veh: VehicleParameters,
                       settings: IdentificationSettings, verbose: bool = False) -> FitResult:
    """Equation-error least squares of Eq. 5 (IPOPT; initial guess of the output error)."""
    st = settings.steering
    z = settings.uncertainty.confidence_z
    p0 = _p0(veh)
    nx = 4 if st.coulomb else 3
    x = ca.SX.sym("x", nx)
    J, b, k, tf = _param_expr(x, p0, st.coulomb)  # noqa: N806
    res = []
    ranges = []
    n0 = 0
    for s in segs:
        fric = tf * smooth_sign(ca.DM(s.delta_dot), st.coulomb_width)
        r = (J * ca.DM(s.delta_ddot) + b * ca.DM(s.delta_dot) + k * ca.DM(s.delta) + fric
             - ca.DM(s.tau_in))
        res.append(r / 10.0)
        ranges.append((n0, n0 + len(s.t)))
        n0 += len(s.t)
    res = ca.vertcat(*res)
    sol = solve_least_squares(x, res, np.r_[np.zeros(3), [1.0] * (nx - 3)], [-3.0] * 3 +
                              [0.0] * (nx - 3), [3.0] * 3 + [50.0] * (nx - 3),
                              max_iter=st.max_iter, verbose=verbose, name="steering_eq_error")
    Jm = np.asarray(ca.Function("J", [x], [ca.jacobian(res, x)])(sol.x))  # noqa: N806  (3-4 columns)
    dt = segs[0].dt
    cov, _ = covariance(Jm, sol.residuals, ranges,
                        max_lag=int(round(settings.uncertainty.max_lag / dt)))
    vals, stds = _values_and_cov(sol.x, cov, p0, st.coulomb)
    rr = rms(sol.residuals) * 10.0
    n = n0
    ests = tuple(make_estimate(PARAM_NAMES[i], vals[i], stds[i], PARAM_UNITS[i], z, n,
                               len(segs), rr, sol) for i in range(nx))
    return FitResult("steering_equation_error", ests, sol.success, sol.status, sol.iterations,
                     sol.wall_time, {"tau_balance": rr}, n, len(segs),
                     ("equation error of Eq. 5 with Savitzky-Golay derivatives (biased by "
                      "regressor noise; initial guess only)",), {})


def _p0(veh: VehicleParameters) -> np.ndarray:
    s = veh.steering
    return np.array([s.J_eff, s.b_eff, s.k, 1.0])


def input_midpoints(u: np.ndarray) -> np.ndarray:
    """Values of a sampled input halfway between its samples (``len(u) - 1`` of them).

    Four-point cubic interpolation ``(-u[k-1] + 9 u[k] + 9 u[k+1] - u[k+2]) / 16``, exact
    to O(dt^4) like the RK4 step that uses it; the first and last interval, which lack a
    neighbour, use the three-point quadratic.  (The linear mean ``(u[k] + u[k+1]) / 2``
    errs by O(dt^2): on 100 Hz data that alone biased b_eff by -0.31 % and tau_f by
    +2.2 % on a noise-free log; -1.2 % and +8 % at 50 Hz.)
    """
    u = np.asarray(u, dtype=float)
    if u.size < 4:
        return 0.5 * (u[:-1] + u[1:])
    mid = np.empty(u.size - 1)
    mid[1:-1] = (-u[:-3] + 9.0 * u[1:-2] + 9.0 * u[2:-1] - u[3:]) / 16.0
    mid[0] = (3.0 * u[0] + 6.0 * u[1] - u[2]) / 8.0
    mid[-1] = (3.0 * u[-1] + 6.0 * u[-2] - u[-3]) / 8.0
    return mid


def _rk4_step(coulomb_width: float):
    """One RK4 step of Eq. 5 ``(x, u0, u_mid, u1, p, h) -> x_next`` with the input's
    start, midpoint (:func:`input_midpoints`) and end values."""
    xk = ca.SX.sym("x", 2)
    u0, um, u1 = ca.SX.sym("u0"), ca.SX.sym("um"), ca.SX.sym("u1")
    prm = ca.SX.sym("p", 4)
    h = ca.SX.sym("h")

    def f(x, u):
        acc = steering_acceleration(x[0], x[1], u, 0.0, 0.0, prm[0], prm[1], prm[2],
                                    tau_f=prm[3], coulomb_width=coulomb_width)
        return ca.vertcat(x[1], acc)

    inputs = {0.0: u0, 0.5: um, 1.0: u1}  # the input at the stage's place in the interval
    xn = rk4(lambda x, c: f(x, inputs[c]), xk, h, 1, timed=True)
    return ca.Function("steer_rk4", [xk, u0, um, u1, prm, h], [xn])


def simulate_steering(params: np.ndarray, x0: np.ndarray, tau_in: np.ndarray, dt: float,
                      coulomb_width: float) -> np.ndarray:
    """Simulate delta [rad] of Eq. 5 from ``tau_in = tau_s + tau_m + tau_a_tot`` [N m]."""
    step = _rk4_step(coulomb_width)
    n = len(tau_in)
    sim = step.mapaccum("sim", n - 1)
    X = sim(x0, tau_in[:-1][None, :], input_midpoints(tau_in)[None, :],  # noqa: N806
            tau_in[1:][None, :], np.asarray(params, float), dt)
    return np.concatenate([[x0[0]], np.asarray(X)[0]])


@dataclass(frozen=True)
class OutputErrorProblem:
    """The multiple-shooting NLP of :func:`fit_output_error`, built once.

    ``w = (x_p, S_1, ..., S_n)``: the scaled parameters ``x_p`` (``ln J/J0, ln b/b0,
    ln k/k0[, tau_f / 1 N m]``) and the shooting states ``S`` (delta, delta_dot at every
    interval start) of each segment.
    """

    problem: LeastSquaresProblem
    w0: np.ndarray
    lbw: np.ndarray
    ubw: np.ndarray
    ranges: tuple
    n_params: int
    samples_per_interval: int


def output_error_problem(segs: list[SteeringSegment], veh: VehicleParameters,
                         settings: IdentificationSettings, initial: FitResult | None = None,
                         verbose: bool = False, hessian: str = "gauss-newton",
                         ) -> OutputErrorProblem:
    """Build the multiple-shooting output-error problem (SX, Gauss-Newton IPOPT)."""
    st = settings.steering
    p0 = _p0(veh)
    nx = 4 if st.coulomb else 3
    xp0 = np.zeros(4)
    if initial is not None:
        vals = [e.value for e in initial.estimates]
        xp0[:3] = np.log(np.maximum(np.asarray(vals[:3]), 1e-6) / p0[:3])
        if st.coulomb and len(vals) > 3:
            xp0[3] = max(vals[3], 0.0) / p0[3]
    xp = ca.MX.sym("xp", nx)
    J, b, k, tf = _param_expr(xp, p0, st.coulomb)  # noqa: N806
    prm = ca.vertcat(J, b, k, tf)
    step = _rk4_step(st.coulomb_width)
    dt = segs[0].dt
    m = max(int(round(st.shooting_interval / dt)), 1)
    # one shooting interval: m steps, returns the m states after x0
    acc = step.mapaccum("interval", m).expand()
    dec = [xp]
    x0_guess = [xp0[:nx]]
    lbw = [[-3.0] * 3 + [0.0] * (nx - 3)]
    ubw = [[3.0] * 3 + [50.0] * (nx - 3)]
    res, gs = [], []
    ranges = []
    n0 = 0
    for s in segs:
        n = len(s.t)
        n_int = (n - 1) // m
        if n_int < 1:
            continue
        ns = n_int * m + 1
        S = ca.MX.sym("S", 2, n_int + 1)  # noqa: N806
        dec.append(ca.vec(S))
        guess = np.vstack([s.delta[: ns: m], s.delta_dot[: ns: m]])
        x0_guess.append(guess.ravel(order="F"))
        lbw.append([-np.inf] * guess.size)
        ubw.append([np.inf] * guess.size)
        # inputs in interval order: row of n_int blocks of m steps each
        U0 = ca.DM(s.tau_in[: ns - 1].reshape(1, -1))  # noqa: N806
        UM = ca.DM(input_midpoints(s.tau_in[:ns]).reshape(1, -1))  # noqa: N806
        U1 = ca.DM(s.tau_in[1:ns].reshape(1, -1))  # noqa: N806
        mapped = acc.map(n_int)
        Xall = mapped(S[:, :-1], U0, UM, U1, ca.repmat(prm, 1, n_int), dt)  # noqa: N806
        # Xall: 2 x (m*n_int); column j*m + i = state after step i+1 of interval j
        ends = Xall[:, m - 1::m]
        gs.append(ca.vec(ends - S[:, 1:]))
        pred = ca.horzcat(S[0, 0], Xall[0, :])
        res.append((pred.T - ca.DM(s.delta[:ns])) / 1e-3)
        ranges.append((n0, n0 + ns))
        n0 += ns
    if not res:
        raise UserInputError("transient segments too short for the output-error fit")
    w = ca.vertcat(*dec)
    prob = LeastSquaresProblem(w, ca.vertcat(*res), g=ca.vertcat(*gs), hessian=hessian,
                               max_iter=st.max_iter, verbose=verbose,
                               name="steering_out_error", expand=False)
    return OutputErrorProblem(prob, np.concatenate(x0_guess), np.concatenate(lbw),
                              np.concatenate(ubw), tuple(ranges), nx, m)


def input_noise_std(segs: list[SteeringSegment]) -> float:
    """White-noise sd of the input torque ``tau_s + tau_m + tau_a`` [N m], pooled over
    segments (:func:`frictionlab.identification.preprocess.white_noise_std`)."""
    n = np.array([len(s.tau_in) for s in segs], float)
    var = np.array([white_noise_std(s.tau_in) ** 2 for s in segs])
    return float(np.sqrt(np.sum(n * var) / max(np.sum(n), 1.0)))


def _simex(segs: list[SteeringSegment], veh: VehicleParameters,
           settings: IdentificationSettings, xs: np.ndarray, cov: np.ndarray,
           p0: np.ndarray) -> tuple[np.ndarray, np.ndarray, str | None]:
    """Simulation-extrapolation (SIMEX) correction of the input-noise bias.

    An output-error fit driven by a noisy input is biased (the fit trades the model's
    response to the input noise against the data, attenuation).  The bias is, to first
    order, proportional to the input-noise variance: refitting with the measured input
    plus extra white noise of the same variance (``lambda = 1``, ``B`` replicates) moves
    the estimate by the bias once more, and the linear extrapolation to
    ``lambda = -1`` is ``2 x_hat - mean(x_b)`` (Cook & Stefanski 1994).  The Monte-Carlo
    variance of that mean, ``cov(x_b) / B``, is added to the covariance.

    Returns the corrected scaled parameters, covariance and a note (None if the log's
    input has no measurable white noise).
    """
    st = settings.steering
    sd = input_noise_std(segs)
    if sd <= 0.0:
        return xs, cov, None
    nx = len(xs)
    rng = np.random.default_rng(20140222)  # fixed: the same log gives the same result
    start = _start_from(xs, p0, st.coulomb)
    reps = []
    for _ in range(st.simex_replicates):
        noisy = [replace(s, tau_in=s.tau_in + sd * rng.standard_normal(s.tau_in.size))
                 for s in segs]
        oe = output_error_problem(noisy, veh, settings, start)
        w0 = oe.w0.copy()
        w0[:nx] = xs
        sol = oe.problem.solve(w0, oe.lbw, oe.ubw, 0.0, 0.0, raise_on_failure=False)
        if sol.success:
            reps.append(sol.x[:nx])
    if len(reps) < 2:
        return xs, cov, ("SIMEX input-noise correction skipped: fewer than 2 of "
                         f"{st.simex_replicates} refits converged")
    reps = np.asarray(reps)
    # the corrected values stay inside the fit's own bounds (tau_f >= 0)
    shift = np.clip(2.0 * xs - reps.mean(axis=0), oe.lbw[:nx], oe.ubw[:nx]) - xs
    mc = np.cov(reps.T) / len(reps)
    new_cov = cov + mc
    z = shift / np.sqrt(np.maximum(np.diag(cov), 1e-300))
    names = [n.split(".")[1] for n in PARAM_NAMES[:nx]]
    moved = ", ".join(f"{n} {zi:+.2f} sd" for n, zi in zip(names, z, strict=True))
    note = (f"SIMEX input-noise correction (input white noise {sd:.3g} N m, "
            f"{len(reps)} refits at twice the noise variance): moved {moved}; Monte-Carlo "
            f"variance added")
    return xs + shift, new_cov, note


def _start_from(xs: np.ndarray, p0: np.ndarray, coulomb: bool) -> FitResult:
    """A minimal :class:`FitResult` holding the values of ``xs`` (an initial guess)."""
    vals, _ = _values_and_cov(xs, np.zeros((len(xs), len(xs))), p0, coulomb)
    ests = tuple(make_estimate(PARAM_NAMES[i], vals[i], 0.0, PARAM_UNITS[i], 1.96, 0, 0, None,
                               None) for i in range(len(vals)))
    return FitResult("start", ests, True, "start", 0, 0.0, {}, 0, 0, (), {})


def fit_output_error(segs: list[SteeringSegment], veh: VehicleParameters,
                     settings: IdentificationSettings, initial: FitResult | None = None,
                     verbose: bool = False, raise_on_failure: bool = True) -> FitResult:
    """Output-error fit of Eq. 5 by multiple shooting (IPOPT, exact derivatives)."""
    st = settings.steering
    z = settings.uncertainty.confidence_z
    p0 = _p0(veh)
    oe = output_error_problem(segs, veh, settings, initial, verbose)
    nx, m, ranges = oe.n_params, oe.samples_per_interval, list(oe.ranges)
    dt = segs[0].dt
    n0 = ranges[-1][1]
    sol = oe.problem.solve(oe.w0, oe.lbw, oe.ubw, 0.0, 0.0,
                           raise_on_failure=raise_on_failure)
    xs = sol.x[:nx]
    # Covariance from the single-shooting sensitivities at the optimum (same optimum).
    Jw = oe.problem.jacobian(sol.x)  # noqa: N806
    Gm = oe.problem.constraint_jacobian(sol.x)  # noqa: N806
    # eliminate the shooting states through the continuity constraints: null-space of G
    # spanned by (d w / d [p, s0_per_segment]) -> reduced Jacobian.
    from scipy.linalg import null_space
    Z = null_space(Gm)  # noqa: N806
    Jred = Jw @ Z  # noqa: N806
    cov_red, info = covariance(Jred, sol.residuals, ranges,
                               max_lag=int(round(settings.uncertainty.max_lag / dt)))
    cov_w = Z @ cov_red @ Z.T
    cov = cov_w[:nx, :nx]
    simex_note = None
    if st.simex_replicates > 0:
        xs, cov, simex_note = _simex(segs, veh, settings, xs, cov, p0)
    vals, stds = _values_and_cov(xs, cov, p0, st.coulomb)
    rr = rms(sol.residuals) * 1e-3
    n = n0
    ests = tuple(make_estimate(PARAM_NAMES[i], vals[i], stds[i], PARAM_UNITS[i], z, n,
                               len(segs), rr, sol) for i in range(nx))
    # plot data: simulated vs measured delta and the moment balance on the first segment
    s = segs[0]
    full = np.r_[vals, [0.0] * (4 - nx)]
    sim = simulate_steering(full, np.array([s.delta[0], s.delta_dot[0]]), s.tau_in, dt,
                            st.coulomb_width)
    lhs = (full[0] * s.delta_ddot + full[1] * s.delta_dot + full[2] * s.delta
           + full[3] * np.tanh(s.delta_dot / st.coulomb_width))
    plot = {"t": s.t, "delta_meas": s.delta, "delta_sim": sim, "tau_in": s.tau_in,
            "tau_model": lhs}
    notes = (f"output error by multiple shooting ({m} samples per interval), aligning moment "
             f"from {segs[0].tau_source}",
             f"standard errors: Newey-West bandwidth {info['bandwidth']} samples",
             *([simex_note] if simex_note else []))
    return FitResult("steering_output_error", ests, sol.success, sol.status, sol.iterations,
                     sol.wall_time, {"delta": rr}, n, len(segs), notes, plot)
