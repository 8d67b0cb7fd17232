"""Benchmark: the whole chain the product runs, scored against the issue 13 targets.

For each truth tire (``brush``, ``magic_formula``) :func:`frictionlab.pipeline.run_pipeline`
runs identify -> design -> codegen -> estimate with the packaged run settings
(``default``, or ``quick`` with ``--quick``) and the packaged simulator settings with
``truth.tire`` replaced, each into its own fresh run folder (``DIR/<truth>``, or under a
temporary directory removed at the end).  From the evaluations it reports, per truth x
scenario x method: per patch the steady-state error, the tracking delay (null if never
tracked), the excited share; the untracked changes; the front slip-angle RMS [deg]; the
``mu_std`` coverage (null without ``mu_std``).  Then the targets per truth x method
(:func:`targets`):

- steady-state ``|mu_hat - mu| <= 0.05`` on every excited patch (misses listed);
- delay of the changes *into an excited patch*: median <= 1.0 s, max <= 2.0 s over the
  tracked ones, and none untracked;
- front slip-angle RMS where ``|a_y| > 1 m/s^2`` <= 0.3 deg (the worst scenario);
- ``mu_std`` coverage >= 0.9 (the worst scenario; null when no estimate has ``mu_std``).

``met`` is null when a target cannot be assessed (nothing to score).  Prints one JSON
document on stdout, progress on stderr; exit 1 if a pipeline run failed (its error is in
the JSON).  Measured on the 2-core machine: 276 s for both truths (the default design
search is about 1-2 min of each); ``--quick`` about 1 min per truth.

    python bench/estimation.py [--quick] [--truth brush|magic_formula|both] [--out DIR]
                               [--estimator-config NAME_OR_PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import tempfile
import time
import traceback
from collections.abc import Iterable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from frictionlab import __version__
from frictionlab.config import load_vehicle
from frictionlab.evaluation import Evaluation, PatchMetrics, tracked_delays
from frictionlab.pipeline import load_run_settings, run_pipeline
from frictionlab.simulator.api import load_simulator_settings

TRUTHS = ("brush", "magic_formula")
"""The truth tires benchmarked (``truth.tire`` of the simulator settings)."""

SS_ERROR_MAX = 0.05
"""Steady-state |mu_hat - mu| allowed on every excited patch [-]."""

DELAY_MEDIAN_MAX = 1.0
"""Median delay over the tracked changes into an excited patch [s]."""

DELAY_MAX = 2.0
"""Largest delay over the tracked changes into an excited patch [s]."""

ALPHA_RMS_MAX_DEG = 0.3
"""Front slip-angle RMS error where |a_y| > 1 m/s^2 [deg] (the worst scenario)."""

COVERAGE_MIN = 0.9
"""Share of excited samples with |mu_hat - mu| <= 2 mu_std (the worst scenario) [-]."""


def _finite(v: float | None) -> float | None:
    """``v`` as a float, None if it is None or not finite (JSON has no inf/NaN)."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _deg(rad: float | None) -> float | None:
    """Radians to degrees (None stays None)."""
    return None if rad is None else _finite(math.degrees(rad))


def patch_record(p: PatchMetrics) -> dict[str, Any]:
    """One patch as a plain dict.

    Parameters
    ----------
    p : PatchMetrics
        The patch.

    Returns
    -------
    dict
        ``t_start``, ``t_end``, ``mu``, ``steady_state_error``; ``change`` (False for the
        first patch: no surface change leads into it), ``delay`` [s] (None for the first
        patch and if never tracked), ``tracked`` (None for the first patch);
        ``excited_share``, ``excited``.
    """
    change = p.delay is not None
    tracked = bool(np.isfinite(p.delay)) if change else None
    return {"t_start": p.t_start, "t_end": p.t_end, "mu": p.mu,
            "steady_state_error": _finite(p.steady_state_error), "change": change,
            "delay": _finite(p.delay) if tracked else None, "tracked": tracked,
            "excited_share": _finite(p.excited_share), "excited": p.excited}


def excited_change_delays(patches: Iterable[PatchMetrics]) -> tuple[list[float], int]:
    """Delays [s] of the tracked surface changes into an excited patch, and the number of
    such changes never tracked (:func:`frictionlab.evaluation.tracked_delays`)."""
    return tracked_delays(list(patches), excited_only=True)


def targets(evaluations: Mapping[str, Evaluation]) -> dict[str, Any]:
    """The issue 13 targets of one method over its scenarios.

    Parameters
    ----------
    evaluations : mapping of str to Evaluation
        Scenario name -> the method's evaluation on it.

    Returns
    -------
    dict
        ``steady_state`` (``misses``: scenario, patch index, mu, error of every excited
        patch with error above :data:`SS_ERROR_MAX`), ``delay`` (median and max over the
        tracked changes into excited patches, ``untracked`` count), ``alpha_f_cornering``
        (the worst scenario's RMS [deg]), ``mu_std_coverage`` (the worst scenario's,
        None without ``mu_std``); each with ``met`` (None when nothing could be scored)
        and ``all_met`` (True only if every assessable target is met and none is None
        except the coverage).
    """
    misses, n_excited = [], 0
    delays: list[float] = []
    untracked = 0
    alpha: dict[str, float] = {}
    coverage: dict[str, float] = {}
    for name, ev in evaluations.items():
        for i, p in enumerate(ev.patches):
            if not p.excited:
                continue
            n_excited += 1
            err = p.steady_state_error
            if not (np.isfinite(err) and err <= SS_ERROR_MAX):
                misses.append({"scenario": name, "patch": i, "mu": p.mu, "error": _finite(err)})
        d, u = excited_change_delays(ev.patches)
        delays += d
        untracked += u
        if ev.alpha_f_rmse_cornering is not None:
            alpha[name] = math.degrees(ev.alpha_f_rmse_cornering)
        if ev.mu_std_coverage is not None:
            coverage[name] = float(ev.mu_std_coverage)

    median = float(np.median(delays)) if delays else None
    worst = float(np.max(delays)) if delays else None
    n_changes = len(delays) + untracked
    if n_changes == 0:
        delay_met = None
    else:
        delay_met = (untracked == 0 and median is not None and median <= DELAY_MEDIAN_MAX
                     and worst is not None and worst <= DELAY_MAX)
    alpha_worst = max(alpha.values()) if alpha else None
    cov_worst = min(coverage.values()) if coverage else None
    out: dict[str, Any] = {
        "steady_state": {"limit": SS_ERROR_MAX, "excited_patches": n_excited,
                         "misses": misses,
                         "met": None if n_excited == 0 else not misses},
        "delay": {"median_limit_s": DELAY_MEDIAN_MAX, "max_limit_s": DELAY_MAX,
                  "changes_into_excited": n_changes, "tracked": len(delays),
                  "untracked": untracked, "median_s": median, "max_s": worst,
                  "met": delay_met},
        "alpha_f_cornering": {"limit_deg": ALPHA_RMS_MAX_DEG, "max_deg": _finite(alpha_worst),
                              "per_scenario_deg": {k: _finite(v) for k, v in alpha.items()},
                              "met": None if alpha_worst is None
                              else alpha_worst <= ALPHA_RMS_MAX_DEG},
        "mu_std_coverage": {"limit": COVERAGE_MIN, "min": cov_worst,
                            "per_scenario": coverage,
                            "met": None if cov_worst is None else cov_worst >= COVERAGE_MIN},
    }
    required = ("steady_state", "delay", "alpha_f_cornering")
    out["all_met"] = (all(out[k]["met"] is True for k in required)
                      and out["mu_std_coverage"]["met"] is not False)
    return out


def method_summary(evaluations: Mapping[str, Evaluation]) -> dict[str, Any]:
    """Compact figures of one method over its scenarios (the report's table).

    Parameters
    ----------
    evaluations : mapping of str to Evaluation
        Scenario name -> the method's evaluation on it.

    Returns
    -------
    dict
        Mean steady-state error over every patch, max over the excited patches, the
        untracked changes (all, and into excited patches), median and max delay over the
        tracked changes into excited patches, the worst cornering slip-angle RMS [deg].
    """
    errs = [p.steady_state_error for ev in evaluations.values() for p in ev.patches]
    exc = [p.steady_state_error for ev in evaluations.values() for p in ev.patches
           if p.excited]
    t = targets(evaluations)
    return {"mean_ss_error": _finite(np.mean(errs)) if errs else None,
            "max_ss_error_excited": _finite(np.max(exc)) if exc else None,
            "untracked_changes": sum(ev.untracked for ev in evaluations.values()),
            "untracked_into_excited": t["delay"]["untracked"],
            "median_delay_excited_s": t["delay"]["median_s"],
            "max_delay_excited_s": t["delay"]["max_s"],
            "alpha_f_rms_cornering_max_deg": t["alpha_f_cornering"]["max_deg"]}


def evaluation_record(ev: Evaluation) -> dict[str, Any]:
    """One method on one scenario as a plain dict (see the module notes)."""
    return {"patches": [patch_record(p) for p in ev.patches],
            "mean_steady_state_error": _finite(ev.mean_steady_state_error),
            "untracked_changes": ev.untracked,
            "alpha_f_rms_deg": _deg(ev.alpha_f_rmse),
            "alpha_f_rms_cornering_deg": _deg(ev.alpha_f_rmse_cornering),
            "mu_std_coverage": _finite(ev.mu_std_coverage),
            "excited_share": _finite(ev.excited_share),
            "valid_fraction": _finite(ev.valid_fraction)}


def run_truth(tire: str, out_dir: Path, quick: bool,
              estimator_config: str | None = None) -> dict[str, Any]:
    """Run the pipeline for one truth tire into ``out_dir`` and score it.

    Parameters
    ----------
    tire : str
        ``truth.tire`` of the simulator settings.
    out_dir : Path
        The run folder (created by :func:`run_pipeline` under its folder rules).
    quick : bool
        The quick run settings instead of the default ones.
    estimator_config : str or None
        The run's ``estimator_config`` (a packaged name or a path) instead of the run
        settings' own (e.g. a file with ``lateral_channel: ekf``).

    Returns
    -------
    dict
        The truth's record (``error`` set and the rest missing if the run failed).
    """
    settings = load_run_settings(None, quick)
    if estimator_config is not None:
        settings = replace(settings, estimator_config=estimator_config)
    sim = load_simulator_settings()
    sim = replace(sim, truth=replace(sim.truth, tire=tire))

    def progress(stage: str, message: str, seconds: float) -> None:
        print(f"[{tire}] [{stage:>13s}] {seconds:6.1f} s  {message}", file=sys.stderr,
              flush=True)

    t0 = time.perf_counter()
    try:
        res = run_pipeline(load_vehicle(None), sim, out_dir, settings, progress=progress)
    except Exception as exc:  # noqa: BLE001 -- reported in the JSON, the other truth runs
        print(f"[{tire}] FAILED: {type(exc).__name__}: {exc}", file=sys.stderr)
        traceback.print_exc(file=sys.stderr)
        return {"run_folder": str(out_dir), "wall_time_s": time.perf_counter() - t0,
                "error": f"{type(exc).__name__}: {exc}",
                "failed_stage": getattr(exc, "run_stage", None)}
    wall = time.perf_counter() - t0
    by_method: dict[str, dict[str, Evaluation]] = {}
    for (method, scenario), ev in res.evaluations.items():
        by_method.setdefault(method, {})[scenario] = ev
    d = res.design
    return {
        "run_folder": str(out_dir), "wall_time_s": wall, "error": None,
        "truth_model": res.truth_model,
        "stage_times_s": dict(res.timings),
        "design": {k: d.get(k) for k in ("outcome", "rs_fraction", "rs_fraction_paper_gains",
                                         "rs_fraction_unit_gains", "fallback_reason",
                                         "l1_form", "gains")},
        "identification_warnings": list(res.identification_warnings),
        "stiffness_map": stiffness_record(out_dir),
        "evaluations": {sc: {m: evaluation_record(evs[sc]) for m, evs in by_method.items()
                             if sc in evs}
                        for sc in settings.evaluation_scenarios},
        "summary": {m: method_summary(evs) for m, evs in by_method.items()},
        "targets": {m: targets(evs) for m, evs in by_method.items()},
        "pipeline_summary": res.summary,
    }


def stiffness_record(run_dir: Path) -> dict[str, Any]:
    """The identified K(mu) map of a run and its tire curve (``identified.report.json``).

    ``curve`` is the family chosen by fit quality and ``rms_by_curve_N`` the driven-force
    RMS residual [N] of each family tried (docs/identification.md); None if the report
    has no such entry.
    """
    rep = json.loads((run_dir / "identification" / "identified.report.json").read_text())
    curve = rep.get("stiffness_curve") or {}
    return {"points": rep.get("stiffness_map"), "curve": curve.get("chosen"),
            "rms_by_curve_N": curve.get("rms_by_curve_N")}


def _clean(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (valid JSON)."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _finite(obj)
    return obj


def _check_parent(out: Path, tires: Iterable[str]) -> None:
    """Refuse a ``--out`` that holds anything but the truth run folders.

    Raises
    ------
    SystemExit
        With code 2 and a message naming the folder.
    """
    if out.exists() and not out.is_dir():
        raise SystemExit(f"bench/estimation.py: error: --out {out}: is not a folder")
    if out.is_dir():
        foreign = sorted(p.name for p in out.iterdir() if p.name not in TRUTHS)
        if foreign:
            raise SystemExit(f"bench/estimation.py: error: --out {out}: holds "
                             f"{', '.join(foreign[:5])}; give a new folder (only the run "
                             f"folders {', '.join(tires)} may be in it)")


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns the exit code (1 if a pipeline run failed)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the quick run settings (smoke test)")
    ap.add_argument("--truth", choices=(*TRUTHS, "both"), default="both")
    ap.add_argument("--out", default=None,
                    help="a new folder for the run folders DIR/<truth> (default: a temporary "
                         "directory, removed at the end)")
    ap.add_argument("--estimator-config", default=None,
                    help="estimator settings (packaged name or YAML path) instead of the run "
                         "settings' estimator_config, e.g. one with lateral_channel: ekf")
    args = ap.parse_args(argv)
    tires = TRUTHS if args.truth == "both" else (args.truth,)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench-estimation-") as tmp:
        parent = Path(args.out) if args.out else Path(tmp)
        if args.out:
            _check_parent(parent, tires)
        runs = {tire: run_truth(tire, parent / tire, args.quick, args.estimator_config)
                for tire in tires}
    settings = load_run_settings(None, args.quick)
    if args.estimator_config is not None:
        settings = replace(settings, estimator_config=args.estimator_config)
    doc = {
        "benchmark": "estimation", "quick": args.quick,
        "run_settings": "quick" if args.quick else "default",
        "estimator_config": settings.estimator_config,
        "evaluation_scenarios": list(settings.evaluation_scenarios),
        "methods": list(settings.methods),
        "target_definitions": {
            "steady_state": f"|mu_hat - mu| (mean over the last half of the patch) <= "
                            f"{SS_ERROR_MAX} on every excited patch",
            "delay": f"over the changes into an excited patch: median <= {DELAY_MEDIAN_MAX} "
                     f"s and max <= {DELAY_MAX} s of the tracked ones, none untracked",
            "alpha_f_cornering": f"front slip-angle RMS where |ay| > 1 m/s^2 <= "
                                 f"{ALPHA_RMS_MAX_DEG} deg in every scenario",
            "mu_std_coverage": f">= {COVERAGE_MIN} in every scenario (null without mu_std)",
        },
        "truths": runs,
        "wall_time_s": time.perf_counter() - t0,
        "machine": {"platform": platform.platform(), "processor": platform.processor(),
                    "cpu_count": os.cpu_count(), "python": platform.python_version(),
                    "frictionlab_version": __version__, "casadi_version": ca.__version__},
    }
    print(json.dumps(_clean(doc), indent=2, allow_nan=False))
    return 1 if any(r.get("error") for r in runs.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
