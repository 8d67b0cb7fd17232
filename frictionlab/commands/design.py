"""``frictionlab design``: observer gain design of Eq. 15 (Sec. 2.2.1), writes GAINS.yaml."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from frictionlab.config import load_dataclass, load_vehicle, resolve_config, save_yaml
from frictionlab.design.operating_range import operating_range
from frictionlab.design.pipeline import run_design
from frictionlab.design.search import SearchProgress
from frictionlab.design.settings import DesignSettings
from frictionlab.errors import UserInputError
from frictionlab.io.ingest import load_measurements
from frictionlab.io.output_files import (
    check_output_folder,
    prepare_output_folder,
    refuse_foreign_file,
    refuse_output_is_input,
    signed_text,
    write_signed_text,
)
from frictionlab.messages import command_messages, notice, warning
from frictionlab.settings_files import load_paper_gains

DEFAULT_CONFIG = "default"
"""Packaged design configuration ``configs/design/default.yaml``."""

GAINS_KIND = "gains"
"""Signature kind of the gains YAML this command writes (an existing ``--out`` is
replaced only if it is such a file, unchanged, or with ``--overwrite``)."""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``design`` subcommand."""
    parser = subparsers.add_parser(
        "design", help="design observer gains (Eq. 15: maximise the robust stability region)",
        description="Maximise the robust stability region RS(d, eps1, eps2) of Eq. 14 over "
                    "(p1, k1..k4) by SQP and write the gains (configs/gains format).")
    parser.add_argument("--vehicle", required=True, help="vehicle YAML or packaged name")
    parser.add_argument("--config", default=DEFAULT_CONFIG,
                        help="design settings YAML or packaged name (default: default)")
    parser.add_argument("--out", required=True,
                        help="GAINS.yaml to write; an existing file is replaced only if "
                             "frictionlab design wrote it and it is unchanged (else refused, "
                             "see --overwrite)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing --out file even if frictionlab did not "
                             "write it")
    parser.add_argument("--log", nargs="+", default=None, metavar="LOG",
                        help="the vehicle's logs: the grids' speeds span their vx range and "
                             "mu_max rises to the friction they show (docs/design.md, 'Grid "
                             "from the logs'); without: the config's grids")
    parser.add_argument("--channel-map", default=None, metavar="MAP.yaml",
                        help="channel map of the --log files")
    parser.add_argument("--plot", default=None, metavar="DIR",
                        help="write the Fig. 7 plots into DIR: a new or empty folder, or an "
                             "earlier --plot folder of frictionlab")
    parser.set_defaults(handler=run)
    return parser


def _print_progress(item: SearchProgress) -> None:
    print(item.line(), flush=True)


@command_messages
def run(args: argparse.Namespace) -> int:
    """Run the design; returns the exit code.

    0 also when the design falls back to Eq. 22, keeps a compromise, or an SQP stops
    without beating its start: each is a ``warning:`` on stderr and in the gains file
    (``metrics.outcome``, ``design.search_notes``; docs/design.md, "Exit code").
    """
    logs = tuple(args.log or ())
    refuse_output_is_input(args.out, (args.vehicle, args.config, args.channel_map, *logs))
    refuse_foreign_file(args.out, signed_text(GAINS_KIND), overwrite=args.overwrite)
    if args.plot:
        check_output_folder(args.plot, "plots", option="--plot")
    vehicle = load_vehicle(args.vehicle)
    settings = load_dataclass(resolve_config(args.config, "design"), DesignSettings)
    out = Path(args.out)
    if not out.parent.exists():
        raise UserInputError(f"--out: directory {out.parent} does not exist")
    paper_gains = load_paper_gains(settings)
    rng = None
    if logs:
        rng = operating_range([load_measurements(name, args.channel_map,
                                                 require=("any",)).log for name in logs],
                              settings.operating_range, mu_floor=settings.mu_max)
        print(rng.line(), file=sys.stderr)
        if rng.without_ax:
            notice(f"{', '.join(rng.without_ax)}: no ax column, the friction level is read "
                   "from ay alone")
    else:
        notice(f"the design grid is the config's (vx {min(settings.validation_grid.vx):g}-"
               f"{max(settings.validation_grid.vx):g} m/s, mu <= {settings.mu_max:g}); "
               "--log LOG spans the vehicle's own range")
    result = run_design(vehicle, settings, progress=_print_progress, paper_gains=paper_gains,
                        operating_range=rng)
    settings = result.settings or settings
    refuse_foreign_file(out, signed_text(GAINS_KIND), overwrite=args.overwrite)  # again
    write_signed_text(out, GAINS_KIND, lambda tmp: save_yaml(result.gains, tmp,
                                                             header=result.header()))
    print(f"RS fraction (validation grid): designed {result.rs_fraction:.5f}, "
          f"paper Eq. 22 {result.rs_fraction_paper_gains:.5f}, "
          f"unit {result.rs_fraction_unit_gains:.5f}; wall time {result.wall_time:.1f} s")
    if result.outcome == "fallback":
        warning(f"the design FELL BACK to the Eq. 22 gains ({settings.search.paper_gains}); "
                f"{out} holds those, not designed gains. Why: {result.fallback_reason}")
    elif result.outcome == "compromise":
        warning(f"the designed gains do not beat Eq. 22 on both RS and settling: "
                f"{result.fallback_reason}")
    elif result.notes:  # else they lead the reason above
        for note in result.notes:
            warning(note)
    for text in result.notices:
        notice(text)
    if args.plot:
        from frictionlab.design.plots import plot_fig7

        folder = prepare_output_folder(args.plot, "plots", option="--plot")
        files = plot_fig7(vehicle, settings, result.gains, folder, paper_gains=paper_gains)
        for f in files:
            print(f"wrote {f}")
    print(f"wrote {out}", file=sys.stdout)
    return 0
