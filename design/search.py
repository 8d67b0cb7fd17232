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

_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Maximum_Iterations_Exceeded",
            "Search_Direction_Becomes_Too_Small", "Maximum_IterationsExceeded")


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
                 observer=None) -> list[StartResult]:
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
    sur_fn = ca.Function("surrogate", [w], [surrogate])
    nlp = {"x": w, "f": -surrogate}
    lo = np.array([settings.p1_log10_range[0]] + [settings.log10_lower] * 4)
    hi = np.array([settings.p1_log10_range[1]] + [settings.log10_upper] * 4)
    results: list[StartResult] = []

    def _pole_ok(g: np.ndarray) -> bool:
        if observer is None:
            return True
        return fastest_pole(observer, region.points, region.p, g) <= settings.max_pole
    for name, g0 in starts.items():
        w0 = np.clip(np.log10(np.asarray(g0, float)), lo, hi)
        state: dict = {"it": 0, "best": (-1.0, 10.0**w0)}
        if not _pole_ok(10.0**w0):
            state["best"] = (-2.0, 10.0**w0)  # ineligible start: any eligible iterate wins

        def report(x: np.ndarray, f: float, name: str = name, state: dict = state) -> None:
            g = 10.0**x
            frac = region.fraction(g)
            if frac > state["best"][0] and _pole_ok(g):
                state["best"] = (frac, g)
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
        if final_frac > state["best"][0] and _pole_ok(g_opt):
            state["best"] = (final_frac, g_opt)
        results.append(StartResult(
            start=name, initial_gains=tuple(float(v) for v in g_init),
            gains=tuple(float(v) for v in g_opt),
            surrogate_initial=float(sur_fn(w0)), surrogate=float(-sol["f"]),
            rs_fraction_initial=region.fraction(g_init), rs_fraction=final_frac,
            status=status, iterations=int(stats.get("iter_count", state["it"])),
            best_gains=tuple(float(v) for v in state["best"][1]),
            best_rs_fraction=float(state["best"][0])))
    return results


def _solver_options(settings: SearchSettings, callback: ca.Callback) -> dict:
    base = {"iteration_callback": callback, "print_time": False}
    if settings.solver == "ipopt":
        base.update({"ipopt.max_iter": settings.max_iter, "ipopt.print_level": 0,
                     "ipopt.hessian_approximation": "limited-memory", "ipopt.tol": 1e-6,
                     "ipopt.sb": "yes"})
        return base
    base.update({"max_iter": settings.max_iter, "qpsol": "qrqp",
                 "qpsol_options": {"print_iter": False, "print_header": False,
                                   "error_on_fail": False},
                 "hessian_approximation": "limited-memory", "print_header": False,
                 "print_iteration": False, "print_status": False, "tol_du": 1e-6,
                 "tol_pr": 1e-9, "error_on_fail": False})
    return base


def random_starts(settings: SearchSettings) -> dict[str, np.ndarray]:
    """``n_random_starts`` gain vectors, log-uniform in the box (seeded)."""
    rng = np.random.default_rng(settings.seed)
    return {f"random-{i}": 10.0**rng.uniform(settings.log10_lower, settings.log10_upper, 5)
            for i in range(settings.n_random_starts)}
