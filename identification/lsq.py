"""Nonlinear least squares with IPOPT (exact CasADi derivatives) and honest covariances.

A problem is ``min 1/2 ||r(x)||^2`` (optionally with equality constraints ``g(x) = 0``,
e.g. multiple-shooting continuity) over scaled decision variables ``x`` of order one.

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

from frictionlab.errors import FrictionlabFailure

log = logging.getLogger(__name__)

MIN_CLUSTERS = 6
"""Fewest segments for the cluster-robust covariance."""

SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True)
class LSSolution:
    """Solution of :func:`solve_least_squares`."""

    x: np.ndarray
    residuals: np.ndarray
    status: str
    iterations: int
    success: bool
    wall_time: float
    n_eval: int


def solve_least_squares(x: ca.SX | ca.MX, residual: ca.SX | ca.MX, x0, lbx=None, ubx=None,
                        g=None, lbg=None, ubg=None, max_iter: int = 200, verbose: bool = False,
                        name: str = "lsq", raise_on_failure: bool = True) -> LSSolution:
    """Solve ``min 1/2 ||residual(x)||^2`` (s.t. ``lbg <= g(x) <= ubg``) with IPOPT.

    Raises
    ------
    FrictionlabFailure
        If IPOPT does not converge and ``raise_on_failure`` (status and a hint).
    """
    n = x.numel()
    lbx = -np.inf * np.ones(n) if lbx is None else np.asarray(lbx, float)
    ubx = np.inf * np.ones(n) if ubx is None else np.asarray(ubx, float)
    nlp = {"x": x, "f": 0.5 * ca.sumsqr(residual) / max(residual.numel(), 1)}
    if g is not None:
        nlp["g"] = g
    opts = {"ipopt.print_level": 5 if verbose else 0, "print_time": bool(verbose),
            "ipopt.max_iter": int(max_iter), "ipopt.tol": 1e-9,
            "ipopt.acceptable_tol": 1e-7, "ipopt.sb": "yes"}
    solver = ca.nlpsol(name, "ipopt", nlp, opts)
    args = {"x0": np.asarray(x0, float), "lbx": lbx, "ubx": ubx}
    if g is not None:
        args["lbg"] = lbg
        args["ubg"] = ubg
    t0 = time.perf_counter()
    sol = solver(**args)
    wall = time.perf_counter() - t0
    st = solver.stats()
    status = str(st.get("return_status", "unknown"))
    iters = int(st.get("iter_count", -1))
    n_eval = int(st.get("n_call_nlp_f", 0)) if "n_call_nlp_f" in st else iters + 1
    xs = np.asarray(sol["x"]).ravel()
    rf = ca.Function("r", [x], [residual])
    res = np.asarray(rf(xs)).ravel()
    success = status in SUCCESS_STATUSES and bool(np.all(np.isfinite(xs)))
    log.debug("%s: %s after %d iterations, cost %.6g", name, status, iters, 0.5 * res @ res)
    if not success and raise_on_failure:
        raise FrictionlabFailure(
            f"{name}: IPOPT did not converge (status {status}, {iters} iterations); hint: "
            "check that the log segments excite the parameters, raise max_iter in the "
            "identification config, or start from a closer base vehicle")
    return LSSolution(xs, res, status, iters, success, wall, n_eval)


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
