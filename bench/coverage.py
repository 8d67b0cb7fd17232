"""Benchmark: coverage of the identification's 95 % intervals over sensor-noise seeds.

The recovery tests check one seed; an honest interval must also cover the truth in about
95 % of repeated experiments.  For each seed, the five identification scenarios of
``tests/test_identification_recovery.py`` are simulated on the ``test_truth`` vehicle
with the default sensor noise of that seed, identified from the Jaguar base file, and
every parameter with a known true value is scored: relative error, z-score
``(estimate - truth) / std_error`` and whether the interval contains the truth.

With ``N`` seeds a correct 95 % interval misses ``Binomial(N, 0.05)`` times: for
``N = 8`` that is 0 (66 %), 1 (28 %) or 2 (5 %) misses; 3 or more happen with 0.6 %
probability.  A mean z far from 0 (compared with ``1/sqrt(N)``) is a bias.  Prints JSON.

    python bench/coverage.py [N_SEEDS]     # default 8, about 1 min per seed
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from identification_support import BASE, TRUTH, truth_log  # noqa: E402
from test_identification_recovery import SCENARIOS, settings_for_truth  # noqa: E402

from frictionlab.config import load_vehicle  # noqa: E402
from frictionlab.identification.api import identify  # noqa: E402


def true_values() -> dict[str, float]:
    """True values of the identified parameters (``configs/vehicles/test_truth.yaml``)."""
    t = load_vehicle(TRUTH)
    out = {"tire.cp": t.tire.cp, "tire.l": t.tire.l, "tire.cp_l2": t.tire.cp * t.tire.l**2,
           "steering.J_eff": t.steering.J_eff, "steering.b_eff": t.steering.b_eff,
           "steering.k": t.steering.k, "steering.coulomb_friction": t.steering.coulomb_friction,
           "longitudinal.drag_area": t.longitudinal.drag_area,
           "longitudinal.rolling_resistance": t.longitudinal.rolling_resistance}
    for p in t.longitudinal.stiffness_map:
        out[f"longitudinal.K[mu={p.mu:.3f}]"] = p.K
    return out


def main() -> None:
    n_seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 8
    truth = true_values()
    base = load_vehicle(BASE)
    rows: dict[str, list[dict]] = {k: [] for k in truth}
    t0 = time.perf_counter()
    for seed in range(1, n_seeds + 1):
        res = identify([truth_log(sc, seed) for sc in SCENARIOS], base, settings_for_truth())
        # every estimate is scored: a log-wise K point can appear once per log
        for p in res.parameters:
            tv = truth.get(p.name)
            if tv is None or p.value is None or not p.std_error:
                continue
            lo, hi = p.ci95
            rows[p.name].append({"seed": seed,
                                 "rel_err_percent": 100.0 * (p.value / tv - 1.0),
                               "z": (p.value - tv) / p.std_error,
                               "inside": bool(lo <= tv <= hi)})
        print(f"seed {seed} done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    summary = {}
    for name, r in rows.items():
        if not r:
            continue
        z = np.array([x["z"] for x in r])
        summary[name] = {"n": len(r), "misses": sum(not x["inside"] for x in r),
                         "mean_z": float(z.mean()), "rms_z": float(np.sqrt(np.mean(z * z))),
                         "max_abs_z": float(np.max(np.abs(z))),
                         "mean_abs_rel_err_percent": float(np.mean(
                             [abs(x["rel_err_percent"]) for x in r])),
                         "z": [round(float(v), 2) for v in z]}
    total = sum(s["n"] for s in summary.values())
    misses = sum(s["misses"] for s in summary.values())
    print(json.dumps({"seeds": n_seeds, "wall_s": time.perf_counter() - t0,
                      "intervals": total, "misses": misses,
                      "expected_misses_at_95": 0.05 * total,
                      "parameters": summary, "per_seed": rows}, indent=2))


if __name__ == "__main__":
    main()
