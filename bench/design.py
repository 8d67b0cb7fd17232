"""Benchmark of the RS evaluation (Eq. 14) and of the default design run; prints JSON.

RS evaluations per second = points x error samples x uncertainty members per second,
for the vectorised CasADi path (mapped point Function) and a straightforward NumPy
loop over the same samples calling the per-sample CasADi Function.
"""

from __future__ import annotations

import dataclasses
import json
import time

import numpy as np

from frictionlab.config import load_dataclass, load_vehicle, resolve_config
from frictionlab.design.observer import build_observer
from frictionlab.design.pipeline import run_design
from frictionlab.design.region import RegionEvaluator, sample_margin_function
from frictionlab.design.settings import DesignSettings
from frictionlab.models.functions import parameter_vector
from frictionlab.settings_files import load_paper_gains

PAPER = np.array([52.4, 2.5e-9, 2.8e-6, 1.8e-8, 1.9e-4])  # Eq. 22


def main() -> None:
    veh = load_vehicle()
    p = parameter_vector(veh)
    settings = load_dataclass(resolve_config("default", "design"), DesignSettings)
    obs = build_observer(settings.l1_form)
    region = RegionEvaluator.build(obs, veh, settings, settings.validation_grid,
                                   settings.validation_annulus, p)
    region.evaluate(PAPER)
    t0 = time.perf_counter()
    region.evaluate(PAPER)
    vec_rate = region.n_evaluations / (time.perf_counter() - t0)

    one = sample_margin_function(obs, region.reading)
    n_pts = 20
    t0 = time.perf_counter()
    count = 0
    for j in range(n_pts):
        for k in range(region.samples.shape[1]):
            for q in range(region.members.shape[1]):
                one(region.points.z[:, j], region.points.u[:, j], region.samples[:, k], p,
                    PAPER, region.members[:, q], region.c)
                count += 1
    loop_rate = count / (time.perf_counter() - t0)

    t0 = time.perf_counter()
    result = run_design(veh, dataclasses.replace(settings),
                        paper_gains=load_paper_gains(settings))
    wall = time.perf_counter() - t0
    print(json.dumps({
        "rs_evaluations_per_s_casadi_map": round(vec_rate),
        "rs_evaluations_per_s_numpy_loop": round(loop_rate),
        "validation_evaluations": region.n_evaluations,
        "default_design_wall_time_s": round(wall, 1),
        "rs_fraction": result.rs_fraction,
        "rs_fraction_paper_gains": result.rs_fraction_paper_gains,
        "rs_fraction_unit_gains": result.rs_fraction_unit_gains,
        "activation_alpha_bar": [result.gains.metrics["activation_alpha_bar_min"],
                                 result.gains.metrics["activation_alpha_bar_max"]],
        "search": {r.start: {"status": r.status, "iterations": r.iterations,
                             "kkt": r.kkt, "last_step": r.last_step,
                             "wall_time_s": round(r.wall_time, 1)} for r in result.starts},
    }, indent=2))


if __name__ == "__main__":
    main()
