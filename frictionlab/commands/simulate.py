"""``frictionlab simulate``: run a maneuver on the truth model and write a log."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from frictionlab.config import load_vehicle
from frictionlab.errors import UserInputError
from frictionlab.io.output_files import refuse_foreign_file, refuse_output_is_input
from frictionlab.logs import write_log
from frictionlab.messages import command_messages
from frictionlab.simulator.api import is_simulated_log, load_simulator_settings, simulate
from frictionlab.simulator.scenarios import scenario_descriptions


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = sub.add_parser("simulate", help="simulate a maneuver and write a canonical log",
                       description="Simulate a maneuver on the four-wheel truth model "
                                   "(combined-slip Magic-Formula tires by default, Brush "
                                   "selectable with truth.tire in the simulator config; "
                                   "steering with Coulomb friction and EPS, wheel spin) "
                                   "and write a log.")
    p.add_argument("--vehicle", default=None,
                   help="vehicle YAML (path or packaged name; default jaguar_s_type)")
    p.add_argument("--scenario", help="scenario name (see --list)")
    p.add_argument("--out", help="output log, .csv or .parquet; an existing file is replaced "
                                 "only if it is a log frictionlab simulated (else refused, see "
                                 "--overwrite)")
    p.add_argument("--sim-config", default=None,
                   help="simulator YAML (sensors, driver; default: packaged 'default')")
    p.add_argument("--seed", type=int, default=None, help="override the sensor noise seed")
    p.add_argument("--plot", default=None,
                   help="also write an overview plot (PNG); an existing file is replaced only "
                        "if it is a PNG frictionlab wrote")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing --out or --plot file even if frictionlab did not "
                        "write it")
    p.add_argument("--list", action="store_true", help="list the scenarios and exit")
    p.set_defaults(handler=run)


@command_messages
def run(args: argparse.Namespace) -> int:
    """Execute ``frictionlab simulate``."""
    if args.list:
        for name, text in scenario_descriptions().items():
            print(f"{name:26s} {text}")
        return 0
    if not args.scenario or not args.out:
        raise UserInputError("--scenario and --out are required (or use --list)")
    out = Path(args.out)
    if out.suffix.lower() not in (".csv", ".parquet"):
        raise UserInputError(f"--out {out}: the extension must be .csv or .parquet")
    refuse_output_is_input(out, (args.vehicle, args.sim_config))
    refuse_output_is_input(args.plot, (out, args.vehicle, args.sim_config), option="--plot")
    refuse_foreign_file(out, is_simulated_log, overwrite=args.overwrite)
    if args.plot:
        from frictionlab.plots import is_frictionlab_png

        refuse_foreign_file(args.plot, is_frictionlab_png, option="--plot",
                            overwrite=args.overwrite)
    veh = load_vehicle(args.vehicle)
    settings = load_simulator_settings(args.sim_config)
    if args.seed is not None:
        from dataclasses import replace

        settings = replace(settings, sensors=replace(settings.sensors, seed=args.seed))
    result = simulate(veh, args.scenario, settings)
    write_log(result.log, out)
    n = len(result.log["t"])
    print(f"wrote {out} ({n} samples, {result.log['t'][-1]:.1f} s, scenario {args.scenario})",
          file=sys.stderr)
    if args.plot:
        from frictionlab.plots import plot_log

        plot_log(result.log, veh, args.plot, title=f"{args.scenario} - {veh.name}")
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0
