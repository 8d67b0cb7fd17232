"""``frictionlab run``: the whole pipeline on the embedded default vehicle."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from frictionlab.config import load_vehicle
from frictionlab.pipeline import run_pipeline
from frictionlab.simulator.api import load_simulator_settings


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = sub.add_parser("run", help="run the whole pipeline and write a report",
                       description="Run every stage of the workbench on a vehicle "
                                   "(default: the paper's Jaguar S-type, Table 1) and "
                                   "write logs, plots, a summary and report.md.")
    p.add_argument("--vehicle", default=None, help="vehicle YAML (default jaguar_s_type)")
    p.add_argument("--sim-config", default=None, help="simulator YAML (default: packaged)")
    p.add_argument("--out", default="frictionlab-out", help="run folder (default frictionlab-out)")
    p.add_argument("--quick", action="store_true", help="a short run (fewer scenarios)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``frictionlab run``."""
    veh = load_vehicle(args.vehicle)
    sim = load_simulator_settings(args.sim_config)
    start = time.perf_counter()

    def progress(stage: str, message: str, seconds: float) -> None:
        print(f"[{stage:>9s}] {message} ({seconds:.1f} s)", file=sys.stderr, flush=True)

    summary = run_pipeline(veh, sim, Path(args.out), quick=args.quick, progress=progress)
    print(f"\n{'scenario':26s} {'dur [s]':>8s} {'max|ay|/mu g':>13s} {'max|af|/a_sl':>13s}"
          f" {'max slip':>9s}")
    for s in summary.scenarios:
        print(f"{s['scenario']:26s} {s['duration_s']:8.1f} {s['max_abs_ay_over_mu_g']:13.2f}"
              f" {s['max_abs_alpha_f_over_alpha_sl']:13.2f} {s['max_driven_slip']:9.3f}")
    print(f"\nreport: {Path(args.out) / 'report.md'}  (total {time.perf_counter() - start:.1f} s)")
    return 0
