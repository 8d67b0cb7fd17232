"""``frictionlab codegen``: generate, compile and publish the C estimator."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from frictionlab.config import load_dataclass, load_gains, load_vehicle, resolve_config
from frictionlab.runtime.codegen import BuildInputs, ensure_build
from frictionlab.runtime.settings import EstimatorSettings


def load_estimator_settings(path: str | None) -> EstimatorSettings:
    """Load an estimator file (path or packaged name; default ``estimator/default``)."""
    return load_dataclass(resolve_config(path or "default", "estimator"), EstimatorSettings)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = sub.add_parser("codegen", help="generate and compile the C estimator",
                       description="Generate C code for the integrated estimator (CasADi), "
                                   "compile it into a shared library and write manifest.json. "
                                   "A build whose manifest matches is reused (no compiler "
                                   "needed); a non-empty folder that is not a frictionlab "
                                   "build, or a modified library, is refused.")
    p.add_argument("--vehicle", default=None, help="vehicle YAML (default jaguar_s_type)")
    p.add_argument("--gains", default=None, help="gains YAML (default paper_eq22)")
    p.add_argument("--estimator-config", default=None, help="estimator YAML (default: packaged)")
    p.add_argument("--out", required=True,
                   help="build folder: new, empty, or an earlier frictionlab build")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``frictionlab codegen``."""
    inputs = BuildInputs(load_vehicle(args.vehicle), load_gains(args.gains),
                         load_estimator_settings(args.estimator_config))
    info = ensure_build(inputs, Path(args.out))
    m = info.manifest
    if info.notice:
        print(f"notice: {info.notice}", file=sys.stderr)
    if info.reused:
        print(f"{info.folder}: up to date (build key {m['build_key'][:12]})", file=sys.stderr)
    else:
        t = m["timings_s"]
        print(f"built {info.library} in {t['generate'] + t['compile']:.1f} s (generate "
              f"{t['generate']:.1f} s, compile {t['compile']:.1f} s); RK4 sub-steps "
              f"{m['substeps']['n_sub']} (|lambda|max {m['substeps']['lambda_max']:.0f} 1/s)",
              file=sys.stderr)
    return 0
