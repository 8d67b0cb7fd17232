"""``frictionlab estimate``: run the estimator over a log and write an estimate file."""

from __future__ import annotations

import argparse
import sys
import time
import warnings

from frictionlab.config import load_gains, load_vehicle
from frictionlab.estimates import is_estimate_file, write_estimate
from frictionlab.io.ingest import load_measurements
from frictionlab.io.output_files import refuse_foreign_file, refuse_output_is_input
from frictionlab.runtime.api import METHODS, create_estimator
from frictionlab.runtime.modes import MODES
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
    p.add_argument("--method", choices=sorted(METHODS), default="integrated",
                   help="integrated (default), lateral or longitudinal: the integrated "
                        "estimator; ekf: the EKF baseline (its own C build: give it its own "
                        "--lib)")
    p.add_argument("--ekf-config", default=None,
                   help="EKF noise YAML for --method ekf (default: packaged estimator/ekf)")
    p.add_argument("--out", required=True,
                   help="estimate file (.csv); an existing file is replaced only if it is "
                        "an estimate frictionlab wrote (else refused, see --overwrite)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing --out file even if frictionlab did not write it")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``frictionlab estimate``."""
    refuse_output_is_input(args.out, (args.log, args.channel_map, args.vehicle, args.gains,
                                      args.estimator_config, args.ekf_config))
    refuse_foreign_file(args.out, is_estimate_file, overwrite=args.overwrite)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ingested = load_measurements(args.log, args.channel_map, require=("lateral",))
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    settings = load_estimator_settings(args.estimator_config)
    ekf = load_ekf_settings(args.ekf_config) if args.method == "ekf" else None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est = create_estimator(load_vehicle(args.vehicle), load_gains(args.gains), settings,
                               backend=args.backend, build_dir=args.lib, method=args.method,
                               ekf_settings=ekf)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    with est:
        t0 = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = est.run(ingested.log, ingested.quality)
        for w in caught:
            print(f"warning: {w.message}", file=sys.stderr)
        dt = time.perf_counter() - t0
        if est.build is not None:
            if est.build.notice:
                print(f"notice: {est.build.notice}", file=sys.stderr)
            state = "reused" if est.build.reused else "built"
            print(f"library {state}: {est.build.folder}", file=sys.stderr)
    refuse_foreign_file(args.out, is_estimate_file, overwrite=args.overwrite)  # again: a
    write_estimate(result, args.out)  # build may have taken minutes
    rejected = result.rejection_counts()
    if rejected:
        listed = ", ".join(f"{n} {c}" for n, c in rejected.items())
        print(f"warning: the glitch gate replaced {sum(rejected.values())} implausible "
              f"sample value(s) by the channel's last plausible value ({listed}); see the "
              "'rejected' column", file=sys.stderr)
    names = result.mode_names
    occ = ", ".join(f"{m} {100 * names.count(m) / max(len(names), 1):.0f} %" for m in MODES)
    print(f"wrote {args.out}: {len(result.t)} samples in {dt * 1e3:.0f} ms "
          f"({est.backend} backend, {args.method}); modes: {occ}", file=sys.stderr)
    return 0
