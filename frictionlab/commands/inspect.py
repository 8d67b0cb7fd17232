"""``frictionlab inspect``: what a measurement file holds and what can run on it."""

from __future__ import annotations

import argparse
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from frictionlab.io.ingest import IngestResult, load_measurements
from frictionlab.io.validation import Finding
from frictionlab.logs import log_header
from frictionlab.models.signals import METHOD_SENSORS, REQUIREMENTS, SensorNeeds


@dataclass(frozen=True)
class MethodStatus:
    """What one estimation method (or identification) can do with a log.

    Attributes
    ----------
    can_run : bool
        Every required column is present and passed the plausibility cross-checks.
    status : str
        ``"can run"``, ``"cannot run: missing tau_s, tau_m"`` or ``"cannot run: 'vx'
        failed 'ay against vx*r' (see problems)"``.
    uses : tuple of str
        Optional columns present, which the method uses.
    without : tuple of (tuple of str, str)
        Optional columns absent, grouped by what they would add (from
        :data:`~frictionlab.models.signals.METHOD_SENSORS`).
    doubtful : tuple of str
        Present columns of the method that a non-fatal cross-check flagged (a warning
        when estimating), e.g. ``"'tau_m': stuck channel"``.
    """

    can_run: bool
    status: str
    uses: tuple[str, ...] = ()
    without: tuple[tuple[tuple[str, ...], str], ...] = ()
    doubtful: tuple[str, ...] = ()


@dataclass(frozen=True)
class Inspection:
    """The findings of :func:`inspect_log`.

    Attributes
    ----------
    result : IngestResult
        The ingested log (read with ``require="any"``: every cross-check is a warning).
    unused : tuple of str
        Channels of the file that no canonical column reads.
    methods : dict of str to MethodStatus
        ``"estimate --method <m>"`` for every method of
        :data:`~frictionlab.models.signals.METHOD_SENSORS`, then ``"identify (tire)"``
        and ``"identify (steering)"``.
    problems : tuple of str
        Data-quality findings (bridged, held, stuck, low speed, ignored columns, rejected
        spikes, failed plausibility cross-checks naming the channel and the check).
    """

    result: IngestResult
    unused: tuple[str, ...]
    methods: dict[str, MethodStatus]
    problems: tuple[str, ...]

    @property
    def runnable(self) -> dict[str, str]:
        """What -> its status line (``"can run"`` or ``"cannot run: ..."``)."""
        return {what: m.status for what, m in self.methods.items()}


def _file_channels(path: Path) -> list[str]:
    if path.suffix.lower() in (".mf4", ".mdf"):
        from frictionlab.io.mdf import channel_names

        return channel_names(path)
    return log_header(path)


def _status(needs: SensorNeeds, cols: set[str], findings: tuple[Finding, ...]
            ) -> MethodStatus:
    missing = [c for c in needs.required if c not in cols]
    failed = [(c, f.check) for f in findings if f.fatal and f.check != "outliers"
              for c in f.columns if c in needs.required]
    doubtful = [f"{c!r}: {f.check}" for f in findings if f.check != "outliers"
                for c in f.columns if c in cols and (c in needs.optional
                                                     or (c in needs.required and not f.fatal))]
    if missing:
        status = f"cannot run: missing {', '.join(missing)}"
    elif failed:
        status = "cannot run: " + "; ".join(f"{c!r} failed {check!r}" for c, check in failed) \
                 + " (see problems)"
    else:
        status = "can run"
    groups: dict[str, list[str]] = {}
    for col, adds in needs.optional.items():
        if col not in cols:
            groups.setdefault(adds, []).append(col)
    return MethodStatus(not (missing or failed), status,
                        tuple(c for c in needs.optional if c in cols),
                        tuple((tuple(c), adds) for adds, c in groups.items()),
                        tuple(dict.fromkeys(doubtful)))


def method_statuses(columns: set[str], findings: tuple[Finding, ...] = ()
                    ) -> dict[str, MethodStatus]:
    """Per estimation method and identification, whether it can run on these columns.

    Parameters
    ----------
    columns : set of str
        Canonical columns of the log.
    findings : tuple of Finding
        Failed plausibility cross-checks (:attr:`IngestResult.findings`): a required
        column that failed a fatal one stops the method, as ``estimate`` would.

    Returns
    -------
    dict of str to MethodStatus
    """
    out = {f"estimate --method {m}": _status(needs, columns, findings)
           for m, needs in METHOD_SENSORS.items()}
    for what, use in (("identify (tire)", "tire_identification"),
                      ("identify (steering)", "steering_identification")):
        out[what] = _status(SensorNeeds(REQUIREMENTS[use], {}), columns, findings)
    return out


def inspect_log(path: str | os.PathLike[str], channel_map: str | None = None,
                wheel_radius: float | None = None, wheelbase: float | None = None
                ) -> Inspection:
    """Read a measurement file leniently and report channels, usability and problems.

    Parameters
    ----------
    path : str or Path
        ``.csv``, ``.parquet`` or ``.mf4``.
    channel_map : str or Path, optional
        Channel-map file or packaged name.
    wheel_radius, wheelbase : float, optional
        The vehicle's rolling radius and wheelbase [m] for the cross-checks (else the
        plausible ranges 0.2-0.5 m and 2-4 m).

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
        res = load_measurements(path, channel_map, require=("any",),
                                wheel_radius=wheel_radius, wheelbase=wheelbase)
    problems = tuple(dict.fromkeys(str(w.message) for w in caught))
    used = {s.source for s in res.channel_map.channels.values()} | {"t"}
    unused = tuple(c for c in _file_channels(path) if c not in used)
    return Inspection(res, unused, method_statuses(set(res.log), res.findings), problems)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    p = sub.add_parser("inspect", help="channels, rates, ranges and problems of a log",
                       description="Print the channels of a measurement file (CSV, Parquet, "
                                   "MDF4) as canonical columns, their rates and ranges, what "
                                   "each estimation method can run on (and what the absent "
                                   "optional channels would add), and the problems found, "
                                   "plausibility cross-checks included.")
    p.add_argument("log", help="log file (.csv, .parquet or .mf4)")
    p.add_argument("--channel-map", default=None, metavar="MAP.yaml",
                   help="channel map: vendor channel names and units -> canonical columns")
    p.add_argument("--vehicle", default=None, metavar="V.yaml",
                   help="vehicle YAML: its wheel radius and wheelbase sharpen the "
                        "cross-checks (default: plausible ranges, no vehicle)")
    p.set_defaults(handler=run)


def _print_methods(methods: Mapping[str, MethodStatus]) -> None:
    print("can run:")
    for what, m in methods.items():
        print(f"  {what:32s} {m.status}")
        if m.uses:
            print(f"      uses also: {', '.join(m.uses)}")
        for cols, adds in m.without:
            print(f"      absent {', '.join(cols)}: would add {adds}")
        for d in m.doubtful:
            print(f"      doubtful: {d} (see problems)")


def run(args: argparse.Namespace) -> int:
    """Execute ``frictionlab inspect`` (report on stdout)."""
    radius = wheelbase = None
    if args.vehicle is not None:
        from frictionlab.config import load_vehicle

        veh = load_vehicle(args.vehicle)
        radius, wheelbase = veh.wheel_radius, veh.wheelbase
    ins = inspect_log(args.log, args.channel_map, radius, wheelbase)
    res = ins.result
    log = res.log
    base = (f"resampled to {res.rate:g} Hz" if res.rate is not None
            else "the file's time stamps")
    print(f"{args.log}: {log.n_samples} samples, t = {log.t[0]:g}..{log.t[-1]:g} s "
          f"({log.duration:g} s), time base: {base}; channel map: {res.channel_map.name}")
    print(f"{'column':10s} {'source':28s} {'rate Hz':>8s} {'min':>11s} {'max':>11s} "
          f"{'missing':>7s} {'bridged':>7s} {'held':>6s} {'spikes':>6s}")
    for c in res.channels:
        print(f"{c.column:10s} {c.conversion[:28]:28s} {c.rate:8.3g} {c.minimum:11.4g} "
              f"{c.maximum:11.4g} {c.n_missing:7d} {c.n_bridged:7d} {c.n_held:6d} "
              f"{c.n_rejected:6d}")
    if ins.unused:
        shown = ", ".join(ins.unused[:20]) + (" ..." if len(ins.unused) > 20 else "")
        print(f"unused channels: {shown}")
    _print_methods(ins.methods)
    print(f"quality: {res.quality.summary()}")
    if ins.problems:
        print("problems:")
        for p in ins.problems:
            print(f"  - {p}")
    else:
        print("problems: none found")
    return 0
