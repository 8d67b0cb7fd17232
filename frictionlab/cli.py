"""The ``frictionlab`` command line.

The CLI only parses arguments and calls typed core functions; each subcommand
lives in :mod:`frictionlab.commands` as a module with ``add_parser(subparsers)``
and ``run(args) -> int``.  User errors print one line to stderr and exit with
code 2; computation failures exit with code 1; never a traceback for either.

Only the module of the command that runs is imported: the others are registered from
:data:`COMMANDS` (name and one-line help) without importing them, so that
``frictionlab --version`` and ``frictionlab --help`` load neither numpy nor CasADi, and
``frictionlab estimate`` does not load the simulator, the pipeline or matplotlib.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import importlib.util
import logging
import sys
from collections.abc import Sequence

from frictionlab import __version__
from frictionlab.errors import FrictionlabFailure, UserInputError
from frictionlab.interrupts import InterruptHandlers, Terminated

COMMANDS = {
    "simulate": "simulate a maneuver and write a canonical log",
    "identify": "identify cp, l, J_eff, b_eff, k and K from logs",
    "design": "design observer gains (Eq. 15: maximise the robust stability region)",
    "codegen": "generate and compile the C estimator",
    "estimate": "estimate mu over a log",
    "batch": "estimate mu over many logs on a Dask cluster (a fleet)",
    "evaluate": "steady-state error, delay and modes of an estimate",
    "inspect": "channels, rates, ranges and problems of a log",
    "run": "run the whole pipeline and write a report",
}
"""Subcommand modules under :mod:`frictionlab.commands` -> their one-line help, in help
order.  Each help equals the ``help=`` its module's ``add_parser`` registers (tested):
the help listing is built from this table without importing any command module.  A
name whose module does not exist (yet) is skipped: a command appears once its module
does."""

EXIT_OK, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2


def requested_command(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv``: its first argument that is not an option (the
    top-level options take no value), if it is one of :data:`COMMANDS`, else None."""
    for arg in argv:
        if arg == "--":
            return None
        if not arg.startswith("-"):
            return arg if arg in COMMANDS else None
    return None


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered.

    Only ``command`` (if given) is registered by its module's ``add_parser``, which
    imports that module; every other subcommand is a placeholder with its help from
    :data:`COMMANDS`, enough for the help listing and for argparse to know the name.
    """
    parser = argparse.ArgumentParser(
        prog="frictionlab",
        description="Tire-road friction estimation workbench (Ahn, Peng & Tseng 2012) on CasADi.")
    parser.add_argument("--version", action="version", version=f"frictionlab {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, help_text in COMMANDS.items():
        if importlib.util.find_spec(f"frictionlab.commands.{name}") is None:
            continue
        if name == command:
            importlib.import_module(f"frictionlab.commands.{name}").add_parser(sub)
        else:
            sub.add_parser(name, help=help_text, add_help=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(requested_command(argv))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        with InterruptHandlers():
            return int(args.handler(args) or EXIT_OK)
    except UserInputError as exc:  # config, log, arguments (frictionlab.errors)
        print(f"frictionlab {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except FrictionlabFailure as exc:  # solver, integrator, compiler, a build's integrity
        print(f"frictionlab {args.command}: failed: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    except OSError as exc:  # unwritable output folder, full disk, missing file of a stage
        print(f"frictionlab {args.command}: failed: {exc.strerror or exc}"
              + (f": {exc.filename}" if exc.filename else ""), file=sys.stderr)
        return EXIT_FAILURE
    except Terminated:
        print(f"frictionlab {args.command}: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print(f"frictionlab {args.command}: interrupted", file=sys.stderr)
        return 130


def console() -> int:
    """The ``frictionlab`` console script: :func:`main`, then :func:`gc.freeze`.

    Freezing moves every object the command leaves into the permanent generation, so
    the interpreter's last garbage collection at exit skips them: about 0.1 s after a
    1-hour log (0.86-0.95 s -> 0.81-0.83 s wall through the CLI), as much as skipping the
    interpreter's clean-up (``os._exit``) would save, with every ``atexit`` handler and
    file close still run.  ``main`` itself stays free of it (tests call it in-process).
    """
    code = main()
    gc.freeze()
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(console())
