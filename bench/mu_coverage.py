"""Benchmark: coverage of the tire fit's mu interval under model error, over seeds.

The cases of ``tests/test_identification_intervals.py`` (``CASES``): tire-only logs
without torques or ``mu_ref`` (the fit gives cp l^2 and mu, as on the real track log),

* ``mf_steady_state`` / ``brush_steady_state``: the packaged ``steady_state`` maneuver on
  the RWD ``test_truth`` car (up to 0.8 mu g; it spins beyond) with the Magic-Formula or
  the Brush truth tire;
* ``mf_fwd_limit``: the same car driving its front axle, held steer steps pushed past
  the front tire's peak (Magic-Formula truth);
* ``brush_fwd_limit``: that maneuver on a Brush truth with a 4x stiffer tread, so that a
  Brush car reaches its limit (the ``test_truth`` tread saturates only beyond 30 deg);
  ``brush_fwd_limit_true_k`` the same with the truth's K(mu) map in the base file (the
  others take the base file's Table 2 map, 11 % too stiff: a model error of the driven
  axle's combined slip).  The map is not identified in these tire-only runs, so the fit
  scales it by a fitted ``s_K`` (``diagnostics['stiffness']``; truth over base 0.9, and
  1 in the ``_true_k`` case).

For each seed (sensor noise) the reported interval of ``mu_test_surface`` and, for
comparison, the symmetric sandwich interval ``mu +- 1.96 sd`` (HAC / segment-cluster,
what the fit reported before the bound) are scored against the true road mu 0.925; on
the Brush cases ``tire.cp_l2`` too (its true value is known).  The seeds change only the
sensor noise, so a model-error bias repeats in every seed: read the coverage per case.

    python bench/mu_coverage.py [N_SEEDS]      # default 8; about 10 s per seed and case
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_identification_intervals import (  # noqa: E402
    CASES,
    TRUE_MU,
    case_result,
    case_truth,
)


def _score(p, truth: float) -> dict:
    lo, hi = p.ci95
    s_lo, s_hi = p.value - 1.96 * p.std_error, p.value + 1.96 * p.std_error
    return {"value": p.value, "sd": p.std_error, "interval": [lo, hi if np.isfinite(hi) else None],
            "inside": bool(lo <= truth <= hi), "z": (p.value - truth) / p.std_error,
            "sandwich_interval": [s_lo, s_hi], "sandwich_inside": bool(s_lo <= truth <= s_hi)}


def main() -> None:
    n_seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 8
    t0 = time.perf_counter()
    out: dict = {"seeds": n_seeds, "true_mu": TRUE_MU, "cases": {}}
    for name, case in CASES.items():
        truth = case_truth(case)
        rows = []
        for seed in range(1, n_seeds + 1):
            res = case_result(name, seed)
            diag = res.fit("tire").diagnostics
            row = {"seed": seed, "mu": _score(res.parameter("mu_test_surface"), TRUE_MU),
                   "bound": diag["mu_bound"]["value"], "bound_active": diag["mu_bound"]["active"],
                   "mu_unconstrained": diag["mu_bound"]["mu_unconstrained"],
                   "saturation_ratio": diag["saturation"]["ratio"]}
            if case.tire == "brush":
                row["cp_l2"] = _score(res.parameter("tire.cp_l2"), truth.tire.cp * truth.tire.l**2)
                row["cp_l2"]["rel_error"] = row["cp_l2"]["value"] / (truth.tire.cp
                                                                    * truth.tire.l**2) - 1.0
            st = diag.get("stiffness", {})
            row.update(k_map=st.get("k_map"), k_scale=st.get("scale"),
                       k_scale_sd=st.get("scale_sd"), k_plug_in_rel_sd=st.get("plug_in_rel_sd"))
            rows.append(row)
            print(f"{name} seed {seed} done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
        summary = {"truth_tire": case.tire, "drive": case.drive, "maneuver": case.scenario,
                   "true_k_map": case.true_k_map}
        for par in ("mu", "cp_l2"):
            got = [r[par] for r in rows if par in r]
            if not got:
                continue
            z = np.array([g["z"] for g in got])
            summary[par] = {
                "n": len(got), "covered": sum(g["inside"] for g in got),
                "sandwich_covered": sum(g["sandwich_inside"] for g in got),
                "mean_value": float(np.mean([g["value"] for g in got])),
                "mean_sd": float(np.mean([g["sd"] for g in got])),
                "mean_z": float(z.mean()), "rms_z": float(np.sqrt(np.mean(z * z))),
                "upper_end_finite": sum(g["interval"][1] is not None for g in got)}
            if par == "cp_l2":
                err = np.array([g["rel_error"] for g in got])
                summary[par].update(rms_rel_error=float(np.sqrt(np.mean(err * err))),
                                    mean_abs_rel_error=float(np.mean(np.abs(err))),
                                    mean_rel_sd=float(np.mean([g["sd"] / (g["value"]
                                                                          / (1.0 + e))
                                                               for g, e in zip(got, err,
                                                                               strict=True)])))
        scales = [r["k_scale"] for r in rows if r["k_scale"] is not None]
        if scales:
            summary["k_scale"] = {"mean": float(np.mean(scales)), "mean_sd": float(np.mean(
                [r["k_scale_sd"] for r in rows if r["k_scale"] is not None]))}
        summary["k_map"] = sorted({str(r["k_map"]) for r in rows})
        summary["mean_bound"] = float(np.mean([r["bound"] for r in rows]))
        summary["bound_active"] = sum(r["bound_active"] for r in rows)
        summary["mean_saturation_ratio"] = float(np.mean([r["saturation_ratio"] for r in rows]))
        out["cases"][name] = {"summary": summary, "runs": rows}
    out["wall_s"] = time.perf_counter() - t0
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
