"""``frictionlab batch``: estimate mu over many logs on a Dask cluster (a fleet).

Dask is an optional extra (``pip install "frictionlab[fleet]"``), imported only when the
command runs; this module imports nothing heavy at the top, so that registering the
command costs nothing.  See docs/fleet.md.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

from frictionlab.errors import UserInputError
from frictionlab.fleet.grouping import MAX_LOGS_PER_TASK, MAX_TASK_BYTES
from frictionlab.models.signals import METHOD_SENSORS

FLEET_EXTRA = ('frictionlab batch needs the optional packages dask[distributed] and tqdm: '
               'pip install "frictionlab[fleet]"')


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = sub.add_parser("batch", help="estimate mu over many logs on a Dask cluster (a fleet)",
                       description="Estimate mu over every log (as 'frictionlab estimate' "
                                   "does, one task per log) on a local Dask cluster or an "
                                   "existing dask.distributed scheduler; write a Parquet "
                                   "dataset of the estimates partitioned by log, "
                                   "summary.parquet (one row per log) and report.html. A "
                                   "rerun skips the logs already done. Needs the extra "
                                   "frictionlab[fleet]; see docs/fleet.md.")
    p.add_argument("logs", nargs="+", metavar="LOG",
                   help="log files, folders (searched for .csv, .parquet, .mf4) or glob "
                        "patterns (quote them; ** recurses)")
    p.add_argument("--vehicle", default=None, help="vehicle YAML (default jaguar_s_type)")
    p.add_argument("--gains", default=None, help="gains YAML (default paper_eq22)")
    p.add_argument("--estimator-config", default=None, help="estimator YAML (default: packaged)")
    p.add_argument("--method", choices=sorted(METHOD_SENSORS), default=None,
                   help="as for 'frictionlab estimate' (default integrated; without steering "
                        "torques a log runs the force-only EKF)")
    p.add_argument("--ekf-config", default=None,
                   help="EKF noise YAML for the EKF methods (default: packaged estimator/ekf)")
    p.add_argument("--channel-map", default=None, metavar="MAP.yaml",
                   help="channel map: vendor channel names and units -> canonical columns")
    p.add_argument("--lib", default=None,
                   help="build folder of the method's estimator (default: the cache); it is "
                        "shipped to the workers")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="run folder (new, empty or an earlier batch run's): estimates/, "
                        "summary.parquet, report.html")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="worker processes of the local cluster (default: the CPU count)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="an existing dask.distributed scheduler (tcp://host:8786); its "
                            "workers need frictionlab installed and must see the log paths")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar on stderr (default: only on a terminal)")
    p.add_argument("--logs-per-task", type=int, default=MAX_LOGS_PER_TASK, metavar="N",
                   help=f"most logs in one Dask task (default {MAX_LOGS_PER_TASK}; a task also "
                        f"holds at most {MAX_TASK_BYTES >> 20} MiB of log files: fewer "
                        "scheduler round trips for short logs; 1: one task per log). A "
                        "failed task's logs are retried one per task, so a bad log still "
                        "fails alone")
    p.set_defaults(handler=run)


def _dask():
    """Import the fleet extra, or say which extra to install."""
    try:
        import distributed  # noqa: F401
        import tqdm  # noqa: F401
    except ImportError:
        raise UserInputError(FLEET_EXTRA) from None


def run(args: argparse.Namespace) -> int:
    """Execute ``frictionlab batch``; 0 if any log is ``ok`` or ``skipped``, else 1."""
    _dask()
    from distributed import Client

    from frictionlab.config import load_gains, load_vehicle
    from frictionlab.estimate_job import EstimateConfigs
    from frictionlab.fleet.batch import local_cluster, run_batch
    from frictionlab.fleet.inputs import expand_logs, log_jobs
    from frictionlab.io.channels import load_channel_map
    from frictionlab.io.output_files import (
        check_output_folder,
        prepare_output_folder,
        refuse_output_is_input,
    )
    from frictionlab.settings_files import load_ekf_settings, load_estimator_settings

    if args.workers is not None and args.workers < 1:
        raise UserInputError(f"--workers {args.workers}: must be at least 1")
    if args.logs_per_task < 1:
        raise UserInputError(f"--logs-per-task {args.logs_per_task}: must be at least 1")
    out = Path(args.out)
    refuse_output_is_input(out, (args.channel_map, args.vehicle, args.gains,
                                 args.estimator_config, args.ekf_config, args.lib))
    check_output_folder(out, "fleet")
    jobs = log_jobs(expand_logs(args.logs, exclude=out))
    configs = EstimateConfigs(
        load_vehicle(args.vehicle), load_gains(args.gains),
        load_estimator_settings(args.estimator_config),
        ekf=load_ekf_settings(args.ekf_config) if args.ekf_config else None,
        build_dir=Path(args.lib) if args.lib else None)
    cmap = load_channel_map(args.channel_map) if args.channel_map else None
    prepare_output_folder(out, "fleet")
    # Dask logs every connection at INFO through the root handler of the CLI
    logging.getLogger("distributed").setLevel(
        logging.INFO if getattr(args, "verbose", False) else logging.ERROR)
    facts = [("vehicle", args.vehicle or "jaguar_s_type (packaged)"),
             ("gains", args.gains or "paper_eq22 (packaged)"),
             ("method", args.method or "integrated"),
             ("channel map", args.channel_map or "none (canonical columns)")]
    if args.scheduler:
        try:
            client = Client(args.scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise UserInputError(f"--scheduler {args.scheduler}: cannot connect "
                                 f"({' '.join(str(exc).split())})") from None
        cluster = None
        facts.append(("cluster", f"scheduler {args.scheduler}, "
                                 f"{len(client.scheduler_info()['workers'])} workers"))
    else:
        n = args.workers or os.cpu_count() or 1
        cluster = local_cluster(n)  # one thread per worker, Dask's sampling off
        client = Client(cluster)
        facts.append(("cluster", f"local, {n} worker process(es)"))
    try:
        outcome = run_batch(jobs, out, configs, client, method=args.method, channel_map=cmap,
                            progress=args.progress, facts=facts,
                            max_logs_per_task=args.logs_per_task)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    ok, skipped, failed = (outcome.count(s) for s in ("ok", "skipped", "failed"))
    for r in [r for r in outcome.rows if r["status"] == "failed"][:5]:
        print(f"warning: {r['log']}: {r['message']}", file=sys.stderr)
    if failed > 5:
        print(f"warning: ... {failed - 5} more failed log(s) in {outcome.summary}",
              file=sys.stderr)
    rate = outcome.samples / max(outcome.seconds, 1e-9)
    print(f"batch: {ok} ok, {skipped} skipped, {failed} failed of {len(outcome.rows)} logs in "
          f"{outcome.seconds:.1f} s ({rate:.3g} samples/s); wrote {outcome.summary}, "
          f"{outcome.report}", file=sys.stderr)
    return 0 if ok + skipped else 1
