"""``frictionlab identify``: fit tire, steering and longitudinal parameters from logs."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from frictionlab.config import load_dataclass, load_vehicle, resolve_config
from frictionlab.errors import UserInputError
from frictionlab.io.ingest import gap_free_log
from frictionlab.io.output_files import (
    check_output_folder,
    prepare_output_folder,
    refuse_output_is_input,
)
from frictionlab.io.record import Log
from frictionlab.messages import command_messages, format_quantity, warning

GROUP_USES = {"tire": ("tire_identification",),
              # without tau_a_ref the steering fit computes the aligning moment from the
              # Brush model (Eq. 4) on vx, vy_ref, r, ay and delta, the tire fit's channels;
              # they are checked for every steering log (stricter than needed with tau_a_ref)
              "steering": ("steering_identification", "tire_identification"),
              "longitudinal": ("longitudinal",)}
"""``--only`` group -> the log uses (:data:`frictionlab.models.signals.REQUIREMENTS`)
whose columns its fits read."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = sub.add_parser("identify", help="identify cp, l, J_eff, b_eff, k and K from logs",
                       description="Identify the Brush tire (cp, l), the steering system "
                                   "(J_eff, b_eff, k, tau_f) and the longitudinal map and "
                                   "resistances from driving logs with IPOPT (Sec. 5.2).")
    p.add_argument("logs", nargs="+", metavar="LOG", help="canonical logs (.csv/.parquet)")
    p.add_argument("--vehicle", required=True, help="base vehicle YAML (path or packaged name)")
    p.add_argument("--out", required=True,
                   help="identified vehicle YAML to write (and ID.report.json beside it); "
                        "existing files are replaced only if frictionlab wrote them and they "
                        "are unchanged (else refused, see --overwrite)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace existing --out files even if frictionlab did not write them")
    p.add_argument("--only", choices=("tire", "steering", "longitudinal"), default=None,
                   help="identify only one group of parameters")
    p.add_argument("--report", default=None, metavar="DIR",
                   help="also write a Markdown report with PNG plots into DIR: a new or "
                        "empty folder, or an earlier --report folder of frictionlab")
    p.add_argument("--channel-map", default=None, metavar="MAP.yaml",
                   help="channel map: vendor channel names and units -> canonical columns")
    p.add_argument("--config", default=None,
                   help="identification settings YAML (default: packaged 'default')")
    p.set_defaults(handler=run)


@command_messages
def run(args: argparse.Namespace) -> int:
    """Execute ``frictionlab identify``."""
    from frictionlab.identification.api import identify
    from frictionlab.identification.report import (
        mu_bound_lines,
        refuse_foreign_outputs,
        write_outputs,
    )
    from frictionlab.identification.settings import IdentificationSettings

    out = Path(args.out)
    if out.suffix.lower() not in (".yaml", ".yml"):
        raise UserInputError(f"--out {out}: the extension must be .yaml")
    if not out.parent.exists():
        raise UserInputError(f"--out {out}: directory {out.parent} does not exist")
    inputs = (*args.logs, args.vehicle, args.config, args.channel_map)
    refuse_output_is_input(out, inputs)
    refuse_output_is_input(out.with_name(out.stem + ".report.json"), inputs)
    refuse_foreign_outputs(out, args.overwrite)
    if args.report is not None:
        check_output_folder(args.report, "report", option="--report")
    veh = load_vehicle(args.vehicle)
    settings = load_dataclass(resolve_config(args.config or "default", "identification"),
                              IdentificationSettings)
    logs = []
    for name in args.logs:
        print(f"reading {name}", file=sys.stderr)
        logs.append(read_identification_log(name, args.channel_map, args.only))

    def say(msg: str) -> None:
        print(msg, file=sys.stderr)

    verbose = logging.getLogger().isEnabledFor(logging.DEBUG)
    res = identify(logs, veh, settings, only=args.only, verbose=verbose, progress=say)
    for p in res.parameters:
        if p.value is None:
            say(f"  {p.name}: not identifiable ({p.note})")
        else:
            say(f"  {p.name} = " + format_quantity(p.value, p.unit, std_error=p.std_error,
                                                   ci=p.ci95))
    for line in mu_bound_lines(res):
        say(f"  {line}")
    for v in res.skipped.values():  # each reason begins with what it skipped
        say(f"  not identified: {v}")
    for w in res.warnings:
        warning(w)
    refuse_foreign_outputs(out, args.overwrite)  # again: the fits may have taken minutes
    if args.report is not None:
        prepare_output_folder(args.report, "report", option="--report")
    for path in write_outputs(res, out, args.report):
        say(f"wrote {path}")
    return 0


def read_identification_log(path: str | Path, channel_map: str | Path | None,
                            only: str | None) -> Log:
    """A gap-free log, refused when a channel a fit would read fails a cross-check.

    Every log may feed some groups and lack the columns of others (a coast-down log
    beside a cornering log), so the log is read leniently (``require="any"``; missing
    columns are reported by the fits); but the uses of the identified groups
    (:data:`GROUP_USES`; all three without ``--only``) whose columns the log has are
    held to the plausibility cross-checks: a dead or unit-wrong channel they need
    (``ay`` in g, ``vx`` in km/h) is an error naming it, as in ``estimate``; the
    checks of the other channels stay warnings.

    Parameters
    ----------
    path : a log file (``.csv``, ``.parquet``, ``.mf4``)
    channel_map : a channel map file or packaged name; None: canonical columns in SI
    only : ``--only``: ``'tire'``, ``'steering'``, ``'longitudinal'`` or None (all)

    Returns
    -------
    Log

    Raises
    ------
    LogError
        As :func:`frictionlab.io.ingest.load_measurements`; a failed cross-check of a
        needed channel; a long gap (the fits must not see held samples, as
        :func:`frictionlab.io.ingest.gap_free_log`).
    """
    groups = (only,) if only is not None else tuple(GROUP_USES)
    uses = tuple(dict.fromkeys(u for g in groups for u in GROUP_USES[g]))
    return gap_free_log(path, channel_map, require=("any",), checked_uses=uses)
