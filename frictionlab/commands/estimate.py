"""``frictionlab estimate``: run the estimator over a log and write an estimate file."""

from __future__ import annotations

import argparse
import sys

from frictionlab.config import load_gains, load_vehicle
from frictionlab.estimate_job import EstimateConfigs, estimate_log
from frictionlab.estimates import is_estimate_file, mode_fractions
from frictionlab.io.output_files import refuse_foreign_file, refuse_output_is_input
from frictionlab.messages import command_messages, notice, warning
from frictionlab.runtime.api import METHODS
from frictionlab.settings_files import load_ekf_settings, load_estimator_settings


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = sub.add_parser("estimate", help="estimate mu over a log",
                       description="Run the integrated estimator (Table 3, Fig. 13) over a "
                                   "canonical log and write t, mu_hat, alpha_f_hat, mode, "
                                   "mu_lower.")
    p.add_argument("log", help="log file (.csv, .parquet or .mf4)")
    p.add_argument("--channel-map", default=None, metavar="MAP.yaml",
                   help="channel map: vendor channel names and units -> canonical columns")
    p.add_argument("--vehicle", default=None, help="vehicle YAML (default jaguar_s_type)")
    p.add_argument("--gains", default=None, help="gains YAML (default paper_eq22)")
    p.add_argument("--estimator-config", default=None, help="estimator YAML (default: packaged)")
    p.add_argument("--lib", default=None,
                   help="build folder (default: a cache folder keyed by the manifest hash)")
    p.add_argument("--backend", choices=("c", "casadi"), default="c")
    p.add_argument("--method", choices=sorted(METHODS), default=None,
                   help="integrated (default), lateral or longitudinal: the integrated "
                        "estimator; ekf: the EKF baseline; force: the force-only EKF (m ay "
                        "and Iz r_dot, no steering torques needed). Without the torques "
                        "tau_s, tau_m, integrated and ekf run force (said on stderr). The "
                        "EKFs have their own C builds: give each its own --lib")
    p.add_argument("--ekf-config", default=None,
                   help="EKF noise YAML for --method ekf/force and for an integrated step "
                        "with lateral_channel: ekf (default: packaged estimator/ekf)")
    p.add_argument("--out", required=True,
                   help="estimate file (.csv or .parquet); an existing file is replaced only "
                        "if it is an estimate frictionlab wrote (else refused, see --overwrite)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing --out file even if frictionlab did not write it")
    p.set_defaults(handler=run)


@command_messages
def run(args: argparse.Namespace) -> int:
    """Execute ``frictionlab estimate``."""
    refuse_output_is_input(args.out, (args.log, args.channel_map, args.vehicle, args.gains,
                                      args.estimator_config, args.ekf_config))
    refuse_foreign_file(args.out, is_estimate_file, overwrite=args.overwrite)
    configs = EstimateConfigs(
        load_vehicle(args.vehicle), load_gains(args.gains),
        load_estimator_settings(args.estimator_config),
        ekf=load_ekf_settings(args.ekf_config) if args.ekf_config else None,
        backend=args.backend, build_dir=args.lib)
    # the one code path of estimate and batch (load, pick the method, run, write)
    outcome = estimate_log(
        args.log, args.out, configs, method=args.method, channel_map=args.channel_map,
        notify=notice, before_write=lambda: refuse_foreign_file(  # again: a build may
            args.out, is_estimate_file, overwrite=args.overwrite))  # have taken minutes
    result, method, dt = outcome.result, outcome.method, outcome.run_s
    if outcome.build is not None:
        if outcome.build.notice:
            notice(outcome.build.notice)
        state = "reused" if outcome.build.reused else "built"
        print(f"library {state}: {outcome.build.folder}", file=sys.stderr)
    rejected = result.rejection_counts()
    if rejected:
        listed = ", ".join(f"{n} {c}" for n, c in rejected.items())
        warning(f"the glitch gate replaced {sum(rejected.values())} implausible "
                f"sample value(s) by the channel's last plausible value ({listed}); see the "
                "'rejected' column")
    fractions = mode_fractions(result)
    occ = ", ".join(f"{m} {100 * (f if len(result.t) else 0.0):.0f} %"
                    for m, f in fractions.items())
    print(f"wrote {args.out}: {len(result.t)} samples in {dt * 1e3:.0f} ms "
          f"({outcome.backend} backend, {method}); modes: {occ}", file=sys.stderr)
    return 0
