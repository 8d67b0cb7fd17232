"""``frictionlab run``: the whole pipeline on the embedded default vehicle."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from frictionlab.config import load_vehicle
from frictionlab.errors import FrictionlabError, FrictionlabFailure
from frictionlab.messages import command_messages
from frictionlab.pipeline import RUN_STATUS, load_run_settings, run_pipeline
from frictionlab.simulator.api import load_simulator_settings


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = sub.add_parser("run", help="run the whole pipeline and write a report",
                       description="Simulate a true vehicle that differs from the base config, "
                                   "identify it, design gains, generate and compile the "
                                   "estimator, evaluate it against the baselines on fresh "
                                   "maneuvers and write report.md / report.html.")
    p.add_argument("--vehicle", default=None, help="base vehicle YAML (default jaguar_s_type)")
    p.add_argument("--sim-config", default=None, help="simulator YAML (default: packaged)")
    p.add_argument("--run-config", default=None,
                   help="run YAML (default: packaged 'default', or 'quick' with --quick)")
    p.add_argument("--out", default="frictionlab-out",
                   help="run folder: new, empty or an earlier run's (default frictionlab-out); "
                        "a non-empty folder frictionlab did not create is refused")
    p.add_argument("--quick", action="store_true", help="fewer maneuvers, coarse design (~1 min)")
    p.set_defaults(handler=run)


@command_messages
def run(args: argparse.Namespace) -> int:
    """Execute ``frictionlab run``."""
    base = load_vehicle(args.vehicle)
    sim = load_simulator_settings(args.sim_config)
    settings = load_run_settings(args.run_config, args.quick)
    start = time.perf_counter()

    def progress(stage: str, message: str, seconds: float) -> None:
        print(f"[{stage:>13s}] {seconds:6.1f} s  {message}", file=sys.stderr, flush=True)

    def design_progress(item) -> None:
        print(f"[{'design':>13s}]          {item.line()}", file=sys.stderr, flush=True)

    try:
        res = run_pipeline(base, sim, Path(args.out), settings, progress=progress,
                           design_progress=design_progress)
    except (FrictionlabError, OSError) as exc:
        stage = getattr(exc, "run_stage", None)
        if stage is None:  # refused before the run started (the folder): the usual message
            raise
        text = str(exc) if not isinstance(exc, OSError) else (
            f"{exc.strerror or exc}" + (f": {exc.filename}" if exc.filename else ""))
        print(f"frictionlab run: error: run failed in stage {stage}: {text} "
              f"(status in {Path(args.out) / RUN_STATUS})", file=sys.stderr)
        return 1 if isinstance(exc, (FrictionlabFailure, OSError)) else 2
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM (frictionlab.cli): say where
        stage = getattr(exc, "run_stage", None)
        if stage is None:
            raise
        print(f"frictionlab run: interrupted in stage {stage} (status in "
              f"{Path(args.out) / RUN_STATUS})", file=sys.stderr)
        return 143 if type(exc).__name__ == "Terminated" else 130
    def secs(v) -> str:
        return f"{'-':>9s}  " if v is None else f"{v:9.2f} s"

    print(f"\n{'method':14s} {'mean err':>9s} {'max err':>8s} {'mean delay':>11s}"
          f" {'max delay':>10s} {'untracked':>10s}   (delays over tracked changes)")
    for m, s in res.summary.items():
        print(f"{m:14s} {s['mean_steady_state_error']:9.3f} {s['max_steady_state_error']:8.3f}"
              f" {secs(s['mean_delay'])} {secs(s['max_delay'])}"
              f" {s['untracked_changes']:>4d} / {s['changes']}")
    print(f"\nreport: {Path(args.out) / 'report.html'} and report.md "
          f"(total {time.perf_counter() - start:.0f} s)")
    return 0
