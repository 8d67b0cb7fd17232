"""``frictionlab evaluate``: metrics of an estimate against a log's ``mu_ref`` and, or only,
its sideslip reference ``vy_ref``."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from frictionlab.config import load_vehicle
from frictionlab.errors import UserInputError
from frictionlab.estimates import read_estimate
from frictionlab.evaluation import evaluate, sideslip_scores
from frictionlab.io.ingest import load_measurements
from frictionlab.io.output_files import (
    refuse_foreign_file,
    refuse_output_is_input,
    sign_json,
    signed_json,
    write_text_atomic,
)
from frictionlab.logs import check_log_path, read_log
from frictionlab.messages import command_messages, warning
from frictionlab.runtime.modes import MODES

METRICS_KIND = "evaluation"
"""Signature kind of the ``--json`` metrics (``"written_by"`` key)."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = sub.add_parser("evaluate", help="steady-state error, delay and modes of an estimate",
                       description="Per surface patch of the log's mu_ref: steady-state error "
                                   "(mean |mu_hat - mu| over the last half), tracking delay "
                                   "after each change (|mu_hat - mu| < 0.1 for 1 s), mode "
                                   "occupancy, valid fraction, slip-angle RMSE (vy_ref).")
    p.add_argument("estimate", help="estimate CSV (t, mu_hat, alpha_f_hat, mode, mu_lower)")
    p.add_argument("--log", required=True, help="the log the estimate was made from")
    p.add_argument("--channel-map", default=None, metavar="MAP.yaml",
                   help="channel map: vendor channel names and units -> canonical columns")
    p.add_argument("--vehicle", default=None,
                   help="vehicle YAML (its CG position gives the slip angle of vy_ref, Eq. 2; "
                        "without it the slip-angle score is skipped, with a warning)")
    p.add_argument("--json", default=None,
                   help="write the metrics as JSON; an existing file is replaced only if "
                        "frictionlab evaluate wrote it and it is unchanged (else refused, "
                        "see --overwrite)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing --json file even if frictionlab did not write it")
    p.set_defaults(handler=run)


@command_messages
def run(args: argparse.Namespace) -> int:
    """Execute ``frictionlab evaluate``."""
    refuse_output_is_input(args.json, (args.estimate, args.log, args.channel_map, args.vehicle),
                           option="--json")
    refuse_foreign_file(args.json, signed_json(METRICS_KIND), option="--json",
                        overwrite=args.overwrite)
    check_log_path(args.estimate)  # a regular file within the log size limit (not a FIFO)
    est = read_estimate(args.estimate)
    log = (read_log(args.log, require=("any",)) if args.channel_map is None
           else load_measurements(args.log, args.channel_map, require=("any",)).log)
    if "mu_ref" not in log:
        if "vy_ref" not in log:
            raise UserInputError(f"{args.log}: no mu_ref and no vy_ref column, nothing to "
                                 "evaluate against")
        return _sideslip_only(args, est, log)
    veh = load_vehicle(args.vehicle) if args.vehicle is not None else None
    if veh is None and "vy_ref" in log:
        warning("no --vehicle: the slip-angle score (Eq. 2 needs the CG position) is "
                "skipped; no default vehicle is assumed")
    try:
        ev = evaluate(est.t, est.mu_hat, est.mode_names, log, veh.a if veh else 0.0,
                      est.alpha_f_hat if veh else None, MODES)
    except ValueError as exc:
        raise UserInputError(f"{args.estimate} vs {args.log}: {exc}") from None
    print(f"{'patch':>5s} {'t [s]':>13s} {'mu':>6s} {'steady err':>10s} {'delay [s]':>9s}")
    for i, p in enumerate(ev.patches):
        d = "-" if p.delay is None else ("never" if p.delay == float("inf") else f"{p.delay:.2f}")
        print(f"{i:5d} {p.t_start:6.1f}-{p.t_end:6.1f} {p.mu:6.3f} {p.steady_state_error:10.3f}"
              f" {d:>9s}")
    delay = "-" if ev.mean_delay is None else f"{ev.mean_delay:.2f} s"
    print(f"mean steady-state error {ev.mean_steady_state_error:.3f}, mean delay {delay}"
          f" ({ev.untracked} change(s) never tracked), valid {100 * ev.valid_fraction:.0f} %")
    print("modes: " + ", ".join(f"{m} {100 * v:.0f} %" for m, v in ev.mode_occupancy.items()))
    if ev.alpha_f_rmse is not None:
        print(f"slip-angle RMSE {math.degrees(ev.alpha_f_rmse):.3f} deg")
    if est.beta_hat is not None and "vy_ref" in log:
        sc = sideslip_scores(log, beta_hat=est.beta_hat)
        if sc.beta_rmse is not None:
            print(f"sideslip RMSE {math.degrees(sc.beta_rmse):.3f} deg")
    _write_metrics(args.json, ev.as_dict())
    return 0


def _sideslip_only(args: argparse.Namespace, est, log) -> int:
    """A log with ``vy_ref`` but no ``mu_ref`` (a real log): score beta and, with
    ``--vehicle``, alpha_f."""
    veh = load_vehicle(args.vehicle) if args.vehicle is not None else None
    if veh is None:
        warning("no --vehicle: the slip-angle score (Eq. 2 needs the CG position) is "
                "skipped; the body sideslip needs no geometry")
    try:
        sc = sideslip_scores(log, est.alpha_f_hat, est.beta_hat, veh.a if veh else None)
    except ValueError as exc:
        raise UserInputError(f"{args.estimate} vs {args.log}: {exc}") from None

    def deg(x):
        return "-" if x is None else f"{math.degrees(x):.3f} deg"

    print(f"no mu_ref in {args.log}: sideslip scores only ({sc.samples} samples at vx > 3 m/s)")
    print(f"sideslip RMSE {deg(sc.beta_rmse)} (|ay| > 1 m/s^2: {deg(sc.beta_rmse_cornering)})")
    print(f"slip-angle RMSE {deg(sc.alpha_f_rmse)} (|ay| > 1 m/s^2: "
          f"{deg(sc.alpha_f_rmse_cornering)})")
    _write_metrics(args.json, sc.as_dict())
    return 0


def _write_metrics(json_path: str | None, metrics: dict) -> None:
    """The signed ``--json`` file, written atomically (nothing without ``--json``)."""
    if not json_path:
        return
    path = Path(json_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(sign_json(metrics, METRICS_KIND), indent=2))
    print(f"wrote {path}", file=sys.stderr)

