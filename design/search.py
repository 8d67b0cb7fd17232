"""Gain search of Eq. 15: maximise the RS size over ``(p1, k1..k4)`` by SQP, multi-start.

The decision variables are ``w = log10(g)``, ``g = (p1, k1, k2, k3, k4)`` (the gains
span 1e-9 ... 1e2), boxed in ``[log10_lower, log10_upper]`` (``p1``: in
``p1_log10_range``).  The objective is the
smooth surrogate of :meth:`RegionEvaluator.symbolic_surrogate` (mean over the grid of
a product of logistic functions of the normalised Lyapunov margin); the exact
indicator (Eq. 14) is reported beside it.  Solver: CasADi ``sqpmethod`` (QP ``qrqp``,
limited-memory BFGS Hessian) or IPOPT (same Hessian approximation) as a cross-check.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from frictionlab.design.region import RegionEvaluator, fastest_pole
from frictionlab.design.settings import SearchSettings
from frictionlab.errors import FrictionlabFailure

LOG = logging.getLogger(__name__)

ProgressCallback = Callable[["SearchProgress"], None]
"""Called once per SQP iteration with a :class:`SearchProgress`."""

ITERATION_LIMIT = ("Maximum_Iterations_Exceeded", "Maximum_IterationsExceeded")
"""Return statuses of sqpmethod / IPOPT that mean "stopped at max_iter"."""

_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level",
            "Search_Direction_Becomes_Too_Small", *ITERATION_LIMIT)

IMPROVEMENT_TOL = 1e-9
"""An iterate beats its start if its exact RS fraction is larger by more than this (the
rounding of a weighted mean) [-]."""

COLLAPSE_RATIO = 0.5
"""A search *collapsed* if its final exact RS fraction is below this share of its best
iterate's: sqpmethod takes a step that fails the line search anyway (docs/design.md)."""


@dataclass(frozen=True)
class SearchProgress:
    """One iteration of one start.

    Attributes
    ----------
    start : str
        Name of the start (``paper``, ``unit``, ``random-3``).
    iteration : int
    surrogate : float
        Smooth RS fraction (the maximised objective) [-].
    rs_fraction : float
        Exact RS fraction (Eq. 14) on the optimisation grid [-].
    gains : tuple of float
        ``(p1, k1, k2, k3, k4)``.
    """

    start: str
    iteration: int
    surrogate: float
    rs_fraction: float
    gains: tuple[float, ...]

    def line(self) -> str:
        """The progress line ``design`` prints (standalone and in ``run``)."""
        return (f"[{self.start}] iter {self.iteration:3d}  surrogate {self.surrogate:.5f}  "
                f"RS fraction {self.rs_fraction:.5f}")


@dataclass(frozen=True)
class StartResult:
    """Outcome of one start of the search.

    Attributes
    ----------
    start : str
    initial_gains, gains : tuple of float
        ``(p1, k1..k4)`` before and after.
    surrogate_initial, surrogate : float
        Smooth objective before and after [-].
    rs_fraction_initial, rs_fraction : float
        Exact RS fraction on the optimisation grid before and after [-].
    best_gains, best_rs_fraction
        The iterate (start included) with the largest exact RS fraction on the
        optimisation grid, and that fraction: the surrogate and the indicator do
        not rank gains identically, so the indicator has the last word.
    status : str
        Solver return status.
    iterations : int
    kkt : float
        Infinity norm of the projected gradient of the surrogate (w.r.t. log10 gains,
        bound-active components dropped) at the final iterate: first-order
        stationarity of the box-constrained problem [-].
    last_step : float
        Infinity norm of the last iterate change in log10 gains [-].
    wall_time : float
        [s].
    settling : float
        Settling time [s] of the selected gains (the slower of the two runs of
        :func:`~frictionlab.design.simulate.settling_times`); ``nan`` without a check.
    k4_factor : float
        Factor the settling repair applied to ``k4`` of the selected iterate (1: none).
    rejection : str
        Why no iterate of this start qualified (``""`` if one did); then
        ``best_rs_fraction`` is ``-2`` and ``best_gains`` the start.
    rs_fraction_best_iterate : float
        Largest exact RS fraction on the optimisation grid of the iterates the solver
        produced (the start excluded; the final iterate included) [-].
    """

    start: str
    initial_gains: tuple[float, ...]
    gains: tuple[float, ...]
    surrogate_initial: float
    surrogate: float
    rs_fraction_initial: float
    rs_fraction: float
    status: str
    iterations: int
    best_gains: tuple[float, ...]
    best_rs_fraction: float
    kkt: float = float("nan")
    last_step: float = float("nan")
    wall_time: float = float("nan")
    settling: float = float("nan")
    k4_factor: float = 1.0
    rejection: str = ""
    rs_fraction_best_iterate: float = float("nan")

    @property
    def hit_iteration_limit(self) -> bool:
        """The solver stopped at ``max_iter``."""
        return self.status in ITERATION_LIMIT

    @property
    def collapsed(self) -> bool:
        """The final iterate lost most of the best iterate's RS (:data:`COLLAPSE_RATIO`)."""
        return self.rs_fraction < COLLAPSE_RATIO * self.rs_fraction_best_iterate

    @property
    def improved(self) -> bool:
        """Some iterate beat the start on the exact RS fraction (optimisation grid)."""
        return self.rs_fraction_best_iterate > self.rs_fraction_initial + IMPROVEMENT_TOL

    def stall_note(self, max_iter: int) -> str:
        """``""`` if the search from this start improved on it, else the sentence
        saying that it did not (and how it stopped)."""
        if self.improved:
            return ""
        how = (f"stopped at its iteration limit (max_iter = {max_iter})" if
               self.hit_iteration_limit else f"stopped ({self.status})")
        return (f"the SQP from start '{self.start}' {how} after {self.iterations} "
                f"iteration(s) without beating its start: best exact RS fraction "
                f"{self.rs_fraction_best_iterate:.4f} vs the start's "
                f"{self.rs_fraction_initial:.4f} on the optimisation grid")


class _IterationCallback(ca.Callback):
    """nlpsol ``iteration_callback``: reports every iterate through ``report``."""

    def __init__(self, n_x: int, n_g: int, report: Callable[[np.ndarray, float], None]):
        ca.Callback.__init__(self)
        self._nx, self._ng, self._report = n_x, n_g, report
        self.construct("gain_search_iteration", {})

    def get_n_in(self):  # noqa: D102
        return ca.nlpsol_n_out()

    def get_n_out(self):  # noqa: D102
        return 1

    def get_name_in(self, i):  # noqa: D102
        return ca.nlpsol_out(i)

    def get_name_out(self, i):  # noqa: D102
        return "ret"

    def get_sparsity_in(self, i):  # noqa: D102
        name = ca.nlpsol_out(i)
        if name in ("f",):
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self._nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self._ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):  # noqa: D102
        self._report(np.asarray(arg[0]).ravel(), float(arg[1]))
        return [0]


def search_gains(region: RegionEvaluator, settings: SearchSettings,
                 starts: dict[str, np.ndarray],
                 progress: ProgressCallback | None = None,
                 observer=None,
                 settling: Callable[[np.ndarray], float] | None = None
                 ) -> list[StartResult]:
    """Run the multi-start SQP of Eq. 15 on ``region``.

    Parameters
    ----------
    region : RegionEvaluator
        Optimisation grid, error samples and uncertainty set.
    settings : SearchSettings
    starts : dict of str to ndarray
        Named start gains ``(p1, k1..k4)`` (> 0); clipped into the log box.
    progress : callable, optional
        Called with a :class:`SearchProgress` after every iteration.
    observer : ObserverFunctions, optional
        If given, an iterate is eligible as ``best_gains`` only if its fastest pole of
        ``A - LC`` on the grid is ``<= settings.max_pole``.
    settling : callable, optional
        ``gains -> settling time [s]``; if given, the selected gains must also settle
        within ``settings.max_settling`` (see :func:`_select`).

    Returns
    -------
    list of StartResult
        One per start, in the order given.

    Raises
    ------
    FrictionlabFailure
        The solver fails (status other than converged / iteration limit).
    """
    w = ca.MX.sym("log10_gains", 5)
    gains = 10.0**w
    surrogate = region.symbolic_surrogate(gains, settings.temperature)
    sur_fn = ca.Function("surrogate", [w], [surrogate, ca.gradient(surrogate, w)])
    nlp = {"x": w, "f": -surrogate}
    lo = np.array([settings.p1_log10_range[0]] + [settings.log10_lower] * 4)
    hi = np.array([settings.p1_log10_range[1]] + [settings.log10_upper] * 4)
    results: list[StartResult] = []

    def _pole_ok(g: np.ndarray) -> bool:
        if observer is None:
            return True
        return fastest_pole(observer, region.points, region.p, g) <= settings.max_pole
    for name, g0 in starts.items():
        t_start = time.perf_counter()
        w0 = np.clip(np.log10(np.asarray(g0, float)), lo, hi)
        state: dict = {"it": 0, "x": [w0], "cands": [(region.fraction(10.0**w0), 10.0**w0)],
                       "iterates": []}

        def report(x: np.ndarray, f: float, name: str = name, state: dict = state) -> None:
            g = 10.0**x
            state["x"].append(np.array(x))
            frac = region.fraction(g)
            state["cands"].append((frac, g))
            if state["it"] > 0:  # the solvers report their start as iteration 0
                state["iterates"].append(frac)
            item = SearchProgress(start=name, iteration=state["it"], surrogate=-f,
                                  rs_fraction=frac, gains=tuple(float(v) for v in g))
            LOG.debug("start %s it %d surrogate %.5f rs %.5f", name, state["it"], -f, frac)
            state["it"] += 1
            if progress is not None:
                progress(item)

        cb = _IterationCallback(5, 0, report)
        opts = _solver_options(settings, cb)
        solver = ca.nlpsol(f"gain_search_{settings.solver}", settings.solver, nlp, opts)
        try:
            sol = solver(x0=w0, lbx=lo, ubx=hi)
        except RuntimeError as exc:
            raise FrictionlabFailure(f"gain search ({settings.solver}) from start "
                                     f"'{name}' failed: {exc}") from None
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        w_opt = np.asarray(sol["x"]).ravel()
        if not np.all(np.isfinite(w_opt)):
            raise FrictionlabFailure(f"gain search ({settings.solver}) from start '{name}' "
                                     f"returned non-finite gains (status {status})")
        if not stats.get("success", False) and status not in _SUCCESS:
            LOG.warning("gain search from '%s': solver status %s; keeping the iterate",
                        name, status)
        g_init, g_opt = 10.0**w0, 10.0**w_opt
        final_frac = region.fraction(g_opt)
        state["cands"].append((final_frac, g_opt))
        state["iterates"].append(final_frac)
        best_frac, best_g, t_settle, k4_factor, rejection = _select(
            region, settings, state["cands"], _pole_ok, settling, hi[4])
        kkt = projected_gradient_norm(np.asarray(sur_fn(w_opt)[1]).ravel(), w_opt, lo, hi)
        xs = state["x"]
        last_step = float(np.max(np.abs(xs[-1] - xs[-2]))) if len(xs) > 1 else 0.0
        LOG.info("start %s: %s after %d iterations, KKT %.2e, last step %.2e", name, status,
                 int(stats.get("iter_count", state["it"])), kkt, last_step)
        results.append(StartResult(
            start=name, initial_gains=tuple(float(v) for v in g_init),
            gains=tuple(float(v) for v in g_opt),
            surrogate_initial=float(sur_fn(w0)[0]), surrogate=float(-sol["f"]),
            rs_fraction_initial=region.fraction(g_init), rs_fraction=final_frac,
            status=status, iterations=int(stats.get("iter_count", state["it"])),
            best_gains=tuple(float(v) for v in best_g),
            best_rs_fraction=float(best_frac), kkt=kkt, last_step=last_step,
            wall_time=time.perf_counter() - t_start, settling=float(t_settle),
            k4_factor=float(k4_factor), rejection=rejection,
            rs_fraction_best_iterate=float(max(state["iterates"]))))
    return results


def _select(region: RegionEvaluator, settings: SearchSettings,
            cands: list[tuple[float, np.ndarray]], pole_ok: Callable[[np.ndarray], bool],
            settling: Callable[[np.ndarray], float] | None, log10_k4_max: float
            ) -> tuple[float, np.ndarray, float, float, str]:
    """The selected iterate of one start.

    Returns ``(rs_fraction, gains, settling [s], k4 factor, rejection)``; ``rejection``
    is ``""`` or the sentence saying why no iterate qualified.

    Largest exact RS fraction on the optimisation grid among the iterates (start
    included) whose fastest pole is ``<= max_pole`` and, if ``settling`` is given, that
    settle within ``max_settling``.  The settling check is a closed-loop simulation
    (~0.3 s), so it is run only on the ``settling_candidates`` best pole-admissible
    iterates; one that fails is *repaired* by raising ``k4`` (the gain of the friction
    correction, which sets the recovery rate from a large friction error) by the
    smallest factor, found by bisection in log10 over ``(0, settling_k4_decades]``,
    that makes it settle (then its RS fraction and pole are re-evaluated).  If no
    candidate qualifies the start is returned with fraction ``-2`` and the reason.
    """
    order = sorted(range(len(cands)), key=lambda i: -cands[i][0])  # stable: earliest first
    admissible = []
    for i in order:
        if pole_ok(cands[i][1]):
            admissible.append(cands[i])
            if settling is None or len(admissible) >= settings.settling_candidates:
                break
    if not admissible:
        return (-2.0, cands[0][1], float("nan"), 1.0,
                f"none of its {len(cands)} iterates has the fastest pole of A - LC within "
                f"max_pole = {settings.max_pole:g} 1/s")
    if settling is None:
        return admissible[0][0], admissible[0][1], float("nan"), 1.0, ""
    limit = settings.max_settling
    chosen: tuple[float, np.ndarray, float, float, str] | None = None
    fastest = float("inf")
    for frac, g in admissible:
        if chosen is not None and chosen[0] >= frac:
            break  # a repaired candidate already beats every remaining one
        t = settling(g)
        fastest = min(fastest, t)
        if t < limit:
            return frac, g, t, 1.0, ""  # the best remaining candidate settles as it is
        lo_d, hi_d = 0.0, min(settings.settling_k4_decades, log10_k4_max - np.log10(g[4]))
        if hi_d <= 0.0:
            continue

        def with_k4(dec: float, g: np.ndarray = g) -> np.ndarray:
            out = np.array(g, float)
            out[4] *= 10.0**dec
            return out

        t_hi = settling(with_k4(hi_d))
        fastest = min(fastest, t_hi)
        if not t_hi < limit:
            LOG.info("settling repair: k4 x 10^%.2f still %.2f s; candidate dropped",
                     hi_d, t_hi)
            continue
        while hi_d - lo_d > settings.settling_k4_tol:
            mid = 0.5 * (lo_d + hi_d)
            t_mid = settling(with_k4(mid))
            if t_mid < limit:
                hi_d, t_hi = mid, t_mid
            else:
                lo_d = mid
        g_rep = with_k4(hi_d)
        if not pole_ok(g_rep):
            continue
        f_rep = region.fraction(g_rep)
        LOG.info("settling repair: RS %.4f -> %.4f with k4 x %.3f (settling %.2f s)",
                 frac, f_rep, 10.0**hi_d, t_hi)
        if chosen is None or f_rep > chosen[0]:
            chosen = (f_rep, g_rep, t_hi, 10.0**hi_d, "")
    if chosen is None:
        LOG.info("no candidate settles within %.1f s", limit)
        return (-2.0, cands[0][1], float("nan"), 1.0,
                f"none of its {len(admissible)} best pole-admissible iterates settles within "
                f"max_settling = {limit:g} s, even with k4 raised up to "
                f"x{10.0**settings.settling_k4_decades:g} (fastest {fastest:.2f} s)")
    return chosen


def projected_gradient_norm(grad: np.ndarray, w: np.ndarray, lo: np.ndarray,
                            hi: np.ndarray, tol: float = 1e-9) -> float:
    """First-order optimality of ``max f`` on the box: infinity norm of the gradient
    components that could still increase ``f`` (those pushing into an active bound
    are dropped)."""
    g = np.array(grad, float)
    g[(w <= lo + tol) & (g < 0)] = 0.0
    g[(w >= hi - tol) & (g > 0)] = 0.0
    return float(np.max(np.abs(g))) if g.size else 0.0


def _solver_options(settings: SearchSettings, callback: ca.Callback) -> dict:
    base = {"iteration_callback": callback, "print_time": False}
    if settings.solver == "ipopt":
        base.update({"ipopt.max_iter": settings.max_iter, "ipopt.print_level": 0,
                     "ipopt.hessian_approximation": "limited-memory",
                     "ipopt.tol": settings.tol_du,
                     "ipopt.sb": "yes"})
        return base
    base.update({"max_iter": settings.max_iter, "qpsol": "qrqp",
                 "qpsol_options": {"print_iter": False, "print_header": False,
                                   "error_on_fail": False},
                 "hessian_approximation": "limited-memory", "print_header": False,
                 "print_iteration": False, "print_status": False,
                 "tol_du": settings.tol_du, "tol_pr": 1e-9,
                 "min_step_size": settings.tol_step, "error_on_fail": False,
                 "max_iter_ls": settings.max_iter_ls, "merit_memory": settings.merit_memory})
    return base


def random_starts(settings: SearchSettings) -> dict[str, np.ndarray]:
    """``n_random_starts`` gain vectors, log-uniform in the box (seeded)."""
    rng = np.random.default_rng(settings.seed)
    return {f"random-{i}": 10.0**rng.uniform(settings.log10_lower, settings.log10_upper, 5)
            for i in range(settings.n_random_starts)}
