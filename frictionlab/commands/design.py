"""``frictionlab design``: observer gain design of Eq. 15 (Sec. 2.2.1), writes GAINS.yaml."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from frictionlab.config import load_dataclass, load_vehicle, resolve_config, save_yaml
from frictionlab.design.pipeline import run_design
from frictionlab.design.search import SearchProgress
from frictionlab.design.settings import DesignSettings
from frictionlab.errors import UserInputError

DEFAULT_CONFIG = "default"
"""Packaged design configuration ``configs/design/default.yaml``."""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``design`` subcommand."""
    parser = subparsers.add_parser(
        "design", help="design observer gains (Eq. 15: maximise the robust stability region)",
        description="Maximise the robust stability region RS(d, eps1, eps2) of Eq. 14 over "
                    "(p1, k1..k4) by SQP and write the gains (configs/gains format).")
    parser.add_argument("--vehicle", required=True, help="vehicle YAML or packaged name")
    parser.add_argument("--config", default=DEFAULT_CONFIG,
                        help="design settings YAML or packaged name (default: default)")
    parser.add_argument("--out", required=True, help="GAINS.yaml to write")
    parser.add_argument("--plot", default=None, metavar="DIR",
                        help="write the Fig. 7 plots into DIR")
    parser.set_defaults(handler=run)
    return parser


def _print_progress(item: SearchProgress) -> None:
    print(f"[{item.start}] iter {item.iteration:3d}  surrogate {item.surrogate:.5f}  "
          f"RS fraction {item.rs_fraction:.5f}", flush=True)


def run(args: argparse.Namespace) -> int:
    """Run the design; returns the exit code."""
    vehicle = load_vehicle(args.vehicle)
    settings = load_dataclass(resolve_config(args.config, "design"), DesignSettings)
    out = Path(args.out)
    if not out.parent.exists():
        raise UserInputError(f"--out: directory {out.parent} does not exist")
    result = run_design(vehicle, settings, progress=_print_progress)
    save_yaml(result.gains, out, header="Observer gains designed by `frictionlab design` "
              "(Eqs. 14-16); metrics on the validation grid.")
    print(f"RS fraction (validation grid): designed {result.rs_fraction:.5f}, "
          f"paper Eq. 22 {result.rs_fraction_paper_gains:.5f}, "
          f"unit {result.rs_fraction_unit_gains:.5f}; wall time {result.wall_time:.1f} s")
    if args.plot:
        from frictionlab.design.plots import plot_fig7

        files = plot_fig7(vehicle, settings, result.gains, Path(args.plot))
        for f in files:
            print(f"wrote {f}")
    print(f"wrote {out}", file=sys.stdout)
    return 0
