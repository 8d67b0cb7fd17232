"""The whole-workbench pipeline behind ``frictionlab run``.

Each stage writes its artefacts into the run folder and reports progress via a
callback; the report (``report.md``) is built from the files written, so that a
run folder is self-describing.  Stages present so far: simulate and plot the
maneuvers.  Later stages (identify, design, codegen, estimate, evaluate) join
here as they land.
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from frictionlab import __version__
from frictionlab.config import save_yaml
from frictionlab.logs import write_log
from frictionlab.models.parameters import GRAVITY, VehicleParameters
from frictionlab.simulator.api import simulate
from frictionlab.simulator.scenarios import scenario_descriptions, scenario_names
from frictionlab.simulator.settings import SimulatorSettings

Progress = Callable[[str, str, float], None]
"""``progress(stage, message, seconds)`` callback."""

QUICK_SCENARIOS = ("steady_state", "daily_driving", "lateral_excitation")


@dataclass(frozen=True)
class RunSummary:
    """What a run produced: folder, per-scenario statistics and stage timings [s]."""

    out_dir: Path
    scenarios: tuple[dict, ...]
    timings: tuple[tuple[str, float], ...]


def _scenario_stats(name: str, log, truth, veh: VehicleParameters) -> dict:
    mu = np.asarray(log["mu_ref"])
    alpha_f = np.asarray(truth["alpha_f"])
    sl = np.arctan(3.0 * mu * veh.Fz_front / veh.tire.cornering_stiffness)
    kappa = np.maximum(np.abs(truth["kappa_rl"]), np.abs(truth["kappa_rr"]))
    return {
        "scenario": name,
        "duration_s": float(log["t"][-1] - log["t"][0]),
        "samples": int(len(log["t"])),
        "surfaces_mu": sorted({round(float(m), 3) for m in mu[np.abs(np.gradient(mu)) < 1e-9]}),
        "max_abs_ay_over_mu_g": float(np.max(np.abs(truth["ay"]) / (mu * GRAVITY))),
        "max_abs_alpha_f_over_alpha_sl": float(np.max(np.abs(alpha_f) / sl)),
        "max_driven_slip": float(np.max(kappa)),
        "speed_range_m_s": [float(np.min(log["vx"])), float(np.max(log["vx"]))],
    }


def run_pipeline(veh: VehicleParameters, sim: SimulatorSettings, out_dir: Path,
                 quick: bool = False, progress: Progress | None = None) -> RunSummary:
    """Run every available stage and write the run folder.

    Parameters
    ----------
    veh : vehicle (the truth of the simulated maneuvers)
    sim : simulator settings
    out_dir : run folder (created; existing files are replaced atomically)
    quick : only the scenarios of :data:`QUICK_SCENARIOS`
    progress : optional callback, called once per finished stage
    """
    report = progress or (lambda stage, msg, sec: None)
    out_dir = Path(out_dir)
    (out_dir / "logs").mkdir(parents=True, exist_ok=True)
    (out_dir / "plots").mkdir(parents=True, exist_ok=True)
    (out_dir / "configs").mkdir(parents=True, exist_ok=True)
    timings: list[tuple[str, float]] = []

    t0 = time.perf_counter()
    save_yaml(veh, out_dir / "configs" / "vehicle.yaml", header="vehicle used by this run")
    save_yaml(sim, out_dir / "configs" / "simulator.yaml", header="simulator settings used")
    names = QUICK_SCENARIOS if quick else scenario_names()
    stats, results = [], {}
    for name in names:
        res = simulate(veh, name, sim)
        write_log(res.log, out_dir / "logs" / f"{name}.csv")
        stats.append(_scenario_stats(name, res.log, res.truth, veh))
        results[name] = res
    dt = time.perf_counter() - t0
    timings.append(("simulate", dt))
    report("simulate", f"{len(names)} scenarios -> {out_dir / 'logs'}", dt)

    t0 = time.perf_counter()
    from frictionlab.plots import plot_log

    for name, res in results.items():
        plot_log(res.log, veh, out_dir / "plots" / f"{name}.png", title=f"{name} - {veh.name}")
    dt = time.perf_counter() - t0
    timings.append(("plot", dt))
    report("plot", f"{len(results)} overview plots -> {out_dir / 'plots'}", dt)

    summary = RunSummary(out_dir, tuple(stats), tuple(timings))
    _write_summary(summary, veh)
    return summary


def _write_summary(summary: RunSummary, veh: VehicleParameters) -> None:
    out = summary.out_dir
    payload = {
        "frictionlab_version": __version__,
        "casadi_version": ca.__version__,
        "python": platform.python_version(),
        "vehicle": veh.name,
        "scenarios": list(summary.scenarios),
        "timings_s": dict(summary.timings),
    }
    tmp = out / ".summary.json.tmp"
    tmp.write_text(json.dumps(payload, indent=2) + "\n")
    tmp.replace(out / "summary.json")
    desc = scenario_descriptions()
    lines = [
        f"# frictionlab run - {veh.name}", "",
        f"frictionlab {__version__}, CasADi {ca.__version__}, Python {platform.python_version()}",
        "", "## Simulated maneuvers", "",
        "| scenario | what | duration [s] | samples | mu | max abs(ay)/(mu g) "
        "| max abs(alpha_f)/alpha_sl | max driven slip |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in summary.scenarios:
        lines.append(
            f"| {s['scenario']} | {desc[s['scenario']]} | {s['duration_s']:.1f} | {s['samples']} "
            f"| {', '.join(str(m) for m in s['surfaces_mu'])} "
            f"| {s['max_abs_ay_over_mu_g']:.2f} | {s['max_abs_alpha_f_over_alpha_sl']:.2f} "
            f"| {s['max_driven_slip']:.3f} |")
    lines += ["", "## Plots", ""]
    lines += [f"![{s['scenario']}](plots/{s['scenario']}.png)" for s in summary.scenarios]
    lines += ["", "## Stage timings", "", "| stage | seconds |", "|---|---|"]
    lines += [f"| {k} | {v:.2f} |" for k, v in summary.timings]
    tmp = out / ".report.md.tmp"
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(out / "report.md")
