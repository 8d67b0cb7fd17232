"""``frictionlab inspect``: what a measurement file holds and what can run on it."""

from __future__ import annotations

import argparse
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

from frictionlab.io.ingest import IngestResult, load_measurements
from frictionlab.logs import log_header
from frictionlab.models.signals import REQUIREMENTS

_WHEELS = ("omega_fl", "omega_fr", "omega_rl", "omega_rr")


@dataclass(frozen=True)
class Inspection:
    """The findings of :func:`inspect_log`.

    Attributes
    ----------
    result : IngestResult
        The ingested log (read with ``require="any"``).
    unused : tuple of str
        Channels of the file that no canonical column reads.
    runnable : dict of str to str
        Estimator / identification -> ``"yes"`` or why not.
    problems : tuple of str
        Data-quality findings (bridged, held, stuck, low speed, ignored columns).
    """

    result: IngestResult
    unused: tuple[str, ...]
    runnable: dict[str, str]
    problems: tuple[str, ...]


def _file_channels(path: Path) -> list[str]:
    if path.suffix.lower() in (".mf4", ".mdf"):
        from frictionlab.io.mdf import channel_names

        return channel_names(path)
    return log_header(path)


def _why_not(log_cols: set[str], needed: tuple[str, ...]) -> str:
    missing = [c for c in needed if c not in log_cols]
    return "yes" if not missing else f"no: missing {', '.join(missing)}"


def inspect_log(path: str | os.PathLike[str], channel_map: str | None = None) -> Inspection:
    """Read a measurement file leniently and report channels, usability and problems.

    Parameters
    ----------
    path : str or Path
        ``.csv``, ``.parquet`` or ``.mf4``.
    channel_map : str or Path, optional
        Channel-map file or packaged name.

    Returns
    -------
    Inspection

    Raises
    ------
    LogError, ConfigError, UserInputError
        As :func:`frictionlab.ingest.load_measurements` (a file that cannot be read
        at all).
    """
    path = Path(path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = load_measurements(path, channel_map, require=("any",))
    problems = [str(w.message) for w in caught]
    used = {s.source for s in res.channel_map.channels.values()} | {"t"}
    unused = tuple(c for c in _file_channels(path) if c not in used)
    cols = set(res.log)
    lat = REQUIREMENTS["lateral"]
    runnable = {
        "estimate --method lateral": _why_not(cols, lat),
        "estimate --method longitudinal": _why_not(cols, (*lat, *_WHEELS)),
        "estimate --method integrated": (
            _why_not(cols, lat) if _why_not(cols, lat) != "yes" or cols.issuperset(_WHEELS)
            else "yes, lateral estimators only (no wheel speeds)"),
        "identify (tire)": _why_not(cols, REQUIREMENTS["tire_identification"]),
        "identify (steering)": _why_not(cols, REQUIREMENTS["steering_identification"]),
    }
    return Inspection(res, unused, runnable, tuple(problems))


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = sub.add_parser("inspect", help="channels, rates, ranges and problems of a log",
                       description="Print the channels of a measurement file (CSV, Parquet, "
                                   "MDF4) as canonical columns, their rates and ranges, what "
                                   "each estimator can run on, and the problems found.")
    p.add_argument("log", help="log file (.csv, .parquet or .mf4)")
    p.add_argument("--channel-map", default=None, metavar="MAP.yaml",
                   help="channel map: vendor channel names and units -> canonical columns")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``frictionlab inspect`` (report on stdout)."""
    ins = inspect_log(args.log, args.channel_map)
    res = ins.result
    log = res.log
    base = (f"resampled to {res.rate:g} Hz" if res.rate is not None
            else "the file's time stamps")
    print(f"{args.log}: {log.n_samples} samples, t = {log.t[0]:g}..{log.t[-1]:g} s "
          f"({log.duration:g} s), time base: {base}; channel map: {res.channel_map.name}")
    print(f"{'column':10s} {'source':28s} {'rate Hz':>8s} {'min':>11s} {'max':>11s} "
          f"{'missing':>7s} {'bridged':>7s} {'held':>6s}")
    for c in res.channels:
        print(f"{c.column:10s} {c.conversion[:28]:28s} {c.rate:8.3g} {c.minimum:11.4g} "
              f"{c.maximum:11.4g} {c.n_missing:7d} {c.n_bridged:7d} {c.n_held:6d}")
    if ins.unused:
        shown = ", ".join(ins.unused[:20]) + (" ..." if len(ins.unused) > 20 else "")
        print(f"unused channels: {shown}")
    print("can run:")
    for what, ok in ins.runnable.items():
        print(f"  {what:32s} {ok}")
    print(f"quality: {res.quality.summary()}")
    if ins.problems:
        print("problems:")
        for p in ins.problems:
            print(f"  - {p}")
    else:
        print("problems: none found")
    return 0
