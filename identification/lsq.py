"""Nonlinear least squares with IPOPT (exact CasADi derivatives) and honest covariances.

A problem is ``min 1/2 ||r(x)||^2`` (optionally with equality constraints ``g(x) = 0``,
e.g. multiple-shooting continuity) over scaled decision variables ``x`` of order one.
:class:`LeastSquaresProblem` builds the SX functions and the IPOPT solver once, with a
Gauss-Newton Hessian ``J^T J`` (as CasADi's ``sysid.py`` example); :meth:`solve
<LeastSquaresProblem.solve>` can then be called repeatedly (new weights as parameters).

Covariance (Notes of :func:`covariance`): Gauss-Newton ``sigma^2 (J^T J)^-1`` with
``sigma^2`` from the residuals, made robust to correlated residuals (filtered signals)
with the Newey-West / Bartlett sandwich ``(J^T J)^-1 S (J^T J)^-1``,
``S = sum_k w_k sum_t (g_t g_{t+k}^T + g_{t+k} g_t^T)``, ``g_t = J_t r_t``, over lags up to a
bandwidth chosen from the residual autocorrelation, never across segment boundaries.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from frictionlab.errors import FrictionlabFailure, UserInputError

log = logging.getLogger(__name__)

MIN_CLUSTERS = 6
"""Fewest segments for the cluster-robust covariance."""

SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

STALL_STATUSES = ("Search_Direction_Becomes_Too_Small", "Maximum_Iterations_Exceeded")
"""IPOPT stops that still count as converged when the point is stationary
(:func:`stationary`): a fit warm-started at its optimum (the errors-in-variables stage)
can have a step below machine precision before the tight ``tol`` is met."""

STATIONARITY_TOL = 1e-8
"""Relative first-order optimality of a least-squares stop accepted by :func:`stationary`:
``max |J^T r|`` over the free variables, relative to ``max |J| * max |r|``."""


def stationary(J: np.ndarray, r: np.ndarray, x: np.ndarray, lbx: np.ndarray,  # noqa: N803
               ubx: np.ndarray, tol: float = STATIONARITY_TOL) -> bool:
    """True if ``x`` is a first-order stationary point of ``0.5 |r|^2`` within bounds.

    The gradient ``J^T r`` must vanish (relative to ``max|J| max|r|``, to ``tol``) in every
    variable not held at a bound in the direction the gradient pushes it.
    """
    if not (np.all(np.isfinite(J)) and np.all(np.isfinite(r)) and np.all(np.isfinite(x))):
        return False
    grad = J.T @ r
    lo_ok, hi_ok = np.isfinite(lbx), np.isfinite(ubx)
    lo = np.where(lo_ok, lbx, 0.0)
    hi = np.where(hi_ok, ubx, 0.0)
    at_lower = lo_ok & (x <= lo + 1e-12 * (1.0 + np.abs(lo))) & (grad > 0.0)
    at_upper = hi_ok & (x >= hi - 1e-12 * (1.0 + np.abs(hi))) & (grad < 0.0)
    free = ~(at_lower | at_upper)
    scale = max(float(np.max(np.abs(J), initial=0.0)) * float(np.max(np.abs(r), initial=0.0)),
                1e-300)
    return bool(np.max(np.abs(grad[free]), initial=0.0) <= tol * scale)


HESSIANS = ("gauss-newton", "exact", "limited-memory")
"""Hessian choices of :class:`LeastSquaresProblem`."""


@dataclass(frozen=True)
class LSSolution:
    """Solution of :meth:`LeastSquaresProblem.solve`.

    Attributes
    ----------
    x : optimal decision variables (scaled)
    residuals : residual vector at ``x``
    status, iterations, success : IPOPT return status, iteration count, converged
    wall_time : time of the IPOPT call [s] (the solver was built before, see
        :attr:`LeastSquaresProblem.build_time`)
    n_eval : evaluations of the objective (``n_call_nlp_f``)
    n_jac : evaluations of the objective gradient (each needs the residual Jacobian)
    build_time : time spent building the functions and the solver [s]
    """

    x: np.ndarray
    residuals: np.ndarray
    status: str
    iterations: int
    success: bool
    wall_time: float
    n_eval: int
    n_jac: int = 0
    build_time: float = 0.0


def _to_sx(x, residual, g, p):
    """SX copies of MX expressions (``expand``): SX evaluates scalar graphs fastest."""
    if isinstance(x, ca.SX) and isinstance(residual, ca.SX) and (g is None or isinstance(
            g, ca.SX | ca.DM)) and (p is None or isinstance(p, ca.SX)):
        return x, residual, g, p
    ins = [x] + ([p] if p is not None else [])
    outs = [residual] + ([g] if g is not None else [])
    f = ca.Function("lsq_expand", ins, outs).expand()
    xs = ca.SX.sym("x", x.numel())
    ps = ca.SX.sym("p", p.numel()) if p is not None else None
    res = f(*([xs] + ([ps] if ps is not None else [])))
    res = list(res) if isinstance(res, tuple | list) else [res]
    return xs, res[0], (res[1] if g is not None else None), ps


class LeastSquaresProblem:
    """``min 1/2 ||r(x, p)||^2 / N`` s.t. ``lbg <= g(x, p) <= ubg``, built once, solved often.

    The residual and constraints are SX expressions (MX input is expanded to SX).  The
    IPOPT solver, the residual Function and its exact sparse Jacobian are built in the
    constructor (:attr:`build_time`); :meth:`solve` only runs IPOPT, so the same
    problem can be re-solved with new parameters ``p`` (e.g. residual weights) or
    initial guesses without rebuilding.

    Parameters
    ----------
    x : decision variables (scaled to order one)
    residual : residual vector ``r(x, p)``
    g : optional constraints ``g(x, p)`` (e.g. multiple-shooting continuity)
    p : optional parameters (symbols) of ``r`` and ``g``
    hessian : ``'gauss-newton'`` (default): the Hessian of the Lagrangian is
        ``sigma J^T J / N`` with ``J = dr/dx`` (``casadi.jacobian``), passed to IPOPT as
        ``hess_lag``; the curvature of the residuals and of the constraints is ignored
        (generalised Gauss-Newton, exact at a zero-residual, feasible optimum).
        ``'exact'``: CasADi's exact Hessian of the Lagrangian.  ``'limited-memory'``:
        IPOPT's L-BFGS (``hessian_approximation``).
    max_iter : IPOPT iteration limit
    tol : IPOPT ``tol`` (scaled NLP error)
    verbose : IPOPT output
    name : solver name (in messages)
    jit : compile the functions with the system C compiler (``jit``, ``shell``)
    ipopt_options : extra IPOPT options (without the ``ipopt.`` prefix)
    expand : convert MX input to one SX graph (fast evaluation, but building the
        derivatives of a long simulation graph is slow); ``False`` keeps MX, where
        ``map``/``mapaccum`` calls of small SX Functions keep the derivatives compact

    Notes
    -----
    Gradient ``J^T r / N``; the objective is divided by ``N`` so that IPOPT's
    tolerances do not depend on the number of samples (the optimum is the same).
    """

    def __init__(self, x, residual, g=None, p=None, hessian: str = "gauss-newton",
                 max_iter: int = 200, tol: float = 1e-10, verbose: bool = False,
                 name: str = "lsq", jit: bool = False, expand: bool = True,
                 ipopt_options: dict | None = None):
        if hessian not in HESSIANS:
            raise UserInputError(f"hessian must be one of {HESSIANS}, got {hessian!r}")
        t0 = time.perf_counter()
        if expand:
            x, residual, g, p = _to_sx(x, residual, g, p)
        sym = type(x)
        self.name = name
        self.n_x = x.numel()
        self.n_r = residual.numel()
        self.n_g = 0 if g is None else g.numel()
        self.n_p = 0 if p is None else p.numel()
        self.hessian = hessian
        psym = p if p is not None else sym.sym("p", 0)
        jopts = {"jit": True, "compiler": "shell",
                 "jit_options": {"flags": ["-O1"], "verbose": False}} if jit else {}
        scale = 1.0 / max(self.n_r, 1)
        nlp = {"x": x, "p": psym, "f": 0.5 * scale * ca.sumsqr(residual)}
        if g is not None:
            nlp["g"] = g
        J = ca.jacobian(residual, x)  # noqa: N806
        self._r = ca.Function(f"{name}_r", [x, psym], [residual], jopts)
        self._J = ca.Function(f"{name}_J", [x, psym], [J], jopts)
        self._g = ca.Function(f"{name}_g", [x, psym], [g]) if g is not None else None
        self._G = (ca.Function(f"{name}_G", [x, psym], [ca.jacobian(g, x)])
                   if g is not None else None)
        opts = {"ipopt.print_level": 5 if verbose else 0, "print_time": bool(verbose),
                "ipopt.max_iter": int(max_iter), "ipopt.tol": float(tol),
                "ipopt.acceptable_tol": 1e3 * float(tol), "ipopt.sb": "yes",
                "ipopt.mu_strategy": "adaptive", **jopts}
        opts.update({f"ipopt.{k}": v for k, v in (ipopt_options or {}).items()})
        if hessian == "gauss-newton":
            sigma = sym.sym("sigma")
            lam_g = sym.sym("lam_g", self.n_g)
            H = ca.triu(ca.mtimes(J.T, J)) * scale  # noqa: N806
            opts["hess_lag"] = ca.Function(
                "nlp_hess_l", [x, psym, sigma, lam_g], [sigma * H],
                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"], jopts)
        elif hessian == "limited-memory":
            opts["ipopt.hessian_approximation"] = "limited-memory"
        self._solver = ca.nlpsol(name, "ipopt", nlp, opts)
        self.build_time = time.perf_counter() - t0

    def residuals(self, xs, p=None) -> np.ndarray:
        """Residual vector at ``xs``."""
        return np.asarray(self._r(np.asarray(xs, float), self._p(p))).ravel()

    def residual_function(self) -> ca.Function:
        """``r(x, p)`` as a CasADi Function (what the benchmark hands to scipy)."""
        return self._r

    def constraint_function(self) -> ca.Function | None:
        """``g(x, p)`` as a CasADi Function (None without constraints)."""
        return self._g

    def jacobian(self, xs, p=None) -> np.ndarray:
        """Dense exact Jacobian ``dr/dx`` at ``xs``."""
        return np.asarray(ca.DM(self._J(np.asarray(xs, float), self._p(p))).full())

    def constraint_jacobian(self, xs, p=None) -> np.ndarray:
        """Dense exact Jacobian ``dg/dx`` at ``xs`` (no constraints: a 0-row matrix)."""
        if self._G is None:
            return np.zeros((0, self.n_x))
        return np.asarray(ca.DM(self._G(np.asarray(xs, float), self._p(p))).full())

    def _p(self, p):
        return np.zeros(0) if p is None else np.asarray(p, float).ravel()

    def solve(self, x0, lbx=None, ubx=None, lbg=None, ubg=None, p=None,
              raise_on_failure: bool = True) -> LSSolution:
        """Run IPOPT from ``x0``.

        Raises
        ------
        FrictionlabFailure
            If IPOPT does not converge and ``raise_on_failure`` (status and a hint).
        """
        n = self.n_x
        lbx = -np.inf * np.ones(n) if lbx is None else np.broadcast_to(
            np.asarray(lbx, float), (n,))
        ubx = np.inf * np.ones(n) if ubx is None else np.broadcast_to(
            np.asarray(ubx, float), (n,))
        args = {"x0": np.asarray(x0, float), "lbx": lbx, "ubx": ubx, "p": self._p(p)}
        if self.n_g:
            args["lbg"] = 0.0 if lbg is None else lbg
            args["ubg"] = 0.0 if ubg is None else ubg
        t0 = time.perf_counter()
        sol = self._solver(**args)
        wall = time.perf_counter() - t0
        st = self._solver.stats()
        status = str(st.get("return_status", "unknown"))
        iters = int(st.get("iter_count", -1))
        n_eval = int(st.get("n_call_nlp_f", iters + 1))
        n_jac = int(st.get("n_call_nlp_grad_f", 0))
        xs = np.asarray(sol["x"]).ravel()
        res = self.residuals(xs, p)
        success = status in SUCCESS_STATUSES and bool(np.all(np.isfinite(xs)))
        if not success and status in STALL_STATUSES and not self.n_g and stationary(
                self.jacobian(xs, p), res, xs, np.asarray(lbx, float), np.asarray(ubx, float)):
            log.debug("%s: %s at a stationary point: accepted", self.name, status)
            success = True
        log.debug("%s: %s after %d iterations, cost %.6g", self.name, status, iters,
                  0.5 * res @ res)
        if not success and raise_on_failure:
            raise FrictionlabFailure(
                f"{self.name}: IPOPT did not converge (status {status}, {iters} iterations); "
                "hint: check that the log segments excite the parameters, raise max_iter in "
                "the identification config, or start from a closer base vehicle")
        return LSSolution(xs, res, status, iters, success, wall, n_eval, n_jac,
                          self.build_time)


def solve_least_squares(x: ca.SX | ca.MX, residual: ca.SX | ca.MX, x0, lbx=None, ubx=None,
                        g=None, lbg=None, ubg=None, max_iter: int = 200, verbose: bool = False,
                        name: str = "lsq", raise_on_failure: bool = True,
                        hessian: str = "gauss-newton") -> LSSolution:
    """Build a :class:`LeastSquaresProblem` and solve it once (see there)."""
    prob = LeastSquaresProblem(x, residual, g=g, hessian=hessian, max_iter=max_iter,
                               verbose=verbose, name=name)
    return prob.solve(x0, lbx, ubx, lbg, ubg, raise_on_failure=raise_on_failure)


def jacobian(x: ca.SX | ca.MX, residual: ca.SX | ca.MX, xs: np.ndarray) -> np.ndarray:
    """Dense exact Jacobian ``d residual / d x`` at ``xs``."""
    jf = ca.Function("J", [x], [ca.jacobian(residual, x)])
    return np.asarray(jf(xs))


def _bandwidth(r: np.ndarray, groups: list[tuple[int, int]], max_lag: int) -> int:
    """Lag where the residual autocorrelation (pooled over groups) first drops below 0.05."""
    if max_lag <= 0:
        return 0
    acf = np.zeros(max_lag + 1)
    cnt = 0.0
    for a, b in groups:
        e = r[a:b] - np.mean(r[a:b])
        den = float(e @ e)
        if b - a <= max_lag + 2 or den <= 0.0:
            continue
        for k in range(max_lag + 1):
            acf[k] += float(e[: b - a - k] @ e[k:]) / den
        cnt += 1.0
    if cnt == 0.0:
        return 0
    acf /= cnt
    below = np.flatnonzero(np.abs(acf) < 0.05)
    first = int(below[0]) if below.size else max_lag
    # Bartlett weights need a bandwidth beyond the correlation length.
    return int(min(max_lag, max(2 * first, 1)))


def covariance(J: np.ndarray, r: np.ndarray, groups: list[tuple[int, int]] | None = None,  # noqa: N803
               max_lag: int = 0, n_params: int | None = None,
               clusters: np.ndarray | None = None) -> tuple[np.ndarray, dict]:
    """Covariance of the decision variables at a least-squares optimum.

    Parameters
    ----------
    J : (N, p) Jacobian of the residuals
    r : (N,) residuals at the optimum
    groups : contiguous index ranges (segments x residual groups) within which the
        residuals may be correlated; default one range
    max_lag : largest lag of the Newey-West correction [samples]; 0 = plain Gauss-Newton
    clusters : optional (N,) segment label of every residual.  With at least
        :data:`MIN_CLUSTERS` labels the cluster-robust sandwich
        ``S = G/(G-1) sum_c (sum_{t in c} g_t)(sum_{t in c} g_t)^T`` is computed too: it
        allows any correlation inside a segment (e.g. a per-segment systematic misfit
        from unmodelled effects), which a lag window cannot see.

    Returns
    -------
    cov, info : the (p, p) covariance and ``{"sigma2", "bandwidth", "gn_cov"}``
    """
    N, p = J.shape  # noqa: N806
    p_eff = p if n_params is None else n_params
    groups = groups or [(0, N)]
    JtJ = J.T @ J  # noqa: N806
    JtJ_inv = np.linalg.pinv(JtJ)  # noqa: N806
    sigma2 = float(r @ r) / max(N - p_eff, 1)
    gn = sigma2 * JtJ_inv
    L = _bandwidth(r, groups, max_lag)  # noqa: N806
    G = J * r[:, None]  # noqa: N806
    S = np.zeros((p, p))  # noqa: N806
    for a, b in groups:
        Gs = G[a:b]  # noqa: N806
        S += Gs.T @ Gs
        for k in range(1, min(L, b - a - 1) + 1):
            w = 1.0 - k / (L + 1.0)
            C = Gs[:-k].T @ Gs[k:]  # noqa: N806
            S += w * (C + C.T)
    S *= N / max(N - p_eff, 1)
    hac = JtJ_inv @ S @ JtJ_inv
    n_clusters = 0
    if clusters is not None:
        labels = np.unique(clusters)
        n_clusters = len(labels)
        if n_clusters >= MIN_CLUSTERS:
            Sc = np.zeros((p, p))  # noqa: N806
            for c in labels:
                gsum = G[clusters == c].sum(axis=0)
                Sc += np.outer(gsum, gsum)
            Sc *= n_clusters / (n_clusters - 1.0)
            clu = JtJ_inv @ Sc @ JtJ_inv
            # The larger of the two (per parameter): both estimate the same variance.
            d = np.sqrt(np.maximum(np.diag(clu), np.diag(hac))
                        / np.maximum(np.diag(hac), 1e-300))
            hac = hac * np.outer(d, d)
    # Never report less than plain Gauss-Newton (a negative correlation must not shrink it).
    d = np.sqrt(np.maximum(np.diag(hac), np.diag(gn)) / np.maximum(np.diag(hac), 1e-300))
    cov = hac * np.outer(d, d)
    return cov, {"sigma2": sigma2, "bandwidth": L, "gn_std": np.sqrt(np.diag(gn)),
                 "n_clusters": n_clusters}
