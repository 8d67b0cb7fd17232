"""``frictionlab codegen``: generate, compile and publish the C estimator (or the EKF)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from frictionlab.config import load_gains, load_vehicle
from frictionlab.messages import command_messages, notice
from frictionlab.runtime.codegen import BuildInputs, ensure_build
from frictionlab.runtime.step import EKF_KINDS, METHODS, step_kind
from frictionlab.settings_files import load_ekf_settings, load_estimator_settings

__all__ = ["add_parser", "load_estimator_settings", "run"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = sub.add_parser("codegen", help="generate and compile the C estimator",
                       description="Generate C code for the integrated estimator (CasADi; "
                                   "--method ekf: the EKF baseline; --method force: the "
                                   "force-only EKF), compile it into a shared "
                                   "library and write manifest.json. "
                                   "A build whose manifest matches is reused (no compiler "
                                   "needed); a non-empty folder that is not a frictionlab "
                                   "build, or a modified library, is refused.")
    p.add_argument("--vehicle", default=None, help="vehicle YAML (default jaguar_s_type)")
    p.add_argument("--gains", default=None, help="gains YAML (default paper_eq22)")
    p.add_argument("--estimator-config", default=None, help="estimator YAML (default: packaged)")
    p.add_argument("--method", choices=sorted(METHODS), default="integrated",
                   help="the step to build: ekf the EKF, force the force-only EKF; "
                        "integrated, lateral and longitudinal "
                        "all build the integrated estimator (the method is a run-time flag)")
    p.add_argument("--ekf-config", default=None,
                   help="EKF noise YAML for --method ekf/force and for an integrated step "
                        "with lateral_channel: ekf (default: packaged estimator/ekf)")
    p.add_argument("--out", required=True,
                   help="build folder: new, empty, or an earlier frictionlab build")
    p.set_defaults(handler=run)


@command_messages
def run(args: argparse.Namespace) -> int:
    """Execute ``frictionlab codegen``."""
    kind = step_kind(args.method)
    # the integrated step reads it too with lateral_channel: ekf (StepInputs drops it
    # where no EKF is built)
    ekf = (load_ekf_settings(args.ekf_config)
           if kind in EKF_KINDS or args.ekf_config is not None else None)
    gains = load_gains(args.gains) if kind == "integrated" else None
    inputs = BuildInputs(load_vehicle(args.vehicle), gains,
                         load_estimator_settings(args.estimator_config), kind, ekf)
    info = ensure_build(inputs, Path(args.out))
    m = info.manifest
    if info.notice:
        notice(info.notice)
    if info.reused:
        print(f"{info.folder}: up to date (build key {m['build_key'][:12]})", file=sys.stderr)
    else:
        t = m["timings_s"]
        print(f"built {info.library} ({m.get('kind', kind)}) in "
              f"{t['generate'] + t['compile']:.1f} s (generate "
              f"{t['generate']:.1f} s, compile {t['compile']:.1f} s); RK4 sub-steps "
              f"{m['substeps']['n_sub']} (|lambda|max {m['substeps']['lambda_max']:.0f} 1/s)",
              file=sys.stderr)
    return 0
