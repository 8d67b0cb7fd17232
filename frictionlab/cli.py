"""The ``frictionlab`` command line.

The CLI only parses arguments and calls typed core functions; each subcommand
lives in :mod:`frictionlab.commands` as a module with ``add_parser(subparsers)``
and ``run(args) -> int``.  User errors print one line to stderr and exit with
code 2; computation failures exit with code 1; never a traceback for either.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import logging
import signal
import sys
from collections.abc import Sequence

from frictionlab import __version__
from frictionlab.errors import FrictionlabFailure, UserInputError

COMMANDS = ("simulate", "identify", "design", "codegen", "estimate", "evaluate", "inspect", "run")
"""Subcommand modules under :mod:`frictionlab.commands`, in help order.  A name whose
module does not exist (yet) is skipped: a command appears once its module does."""

EXIT_OK, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="frictionlab",
        description="Tire-road friction estimation workbench (Ahn, Peng & Tseng 2012) on CasADi.")
    parser.add_argument("--version", action="version", version=f"frictionlab {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        if importlib.util.find_spec(f"frictionlab.commands.{name}") is None:
            continue
        module = importlib.import_module(f"frictionlab.commands.{name}")
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    previous = _on_sigterm_raise()
    try:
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
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, ``timeout``, a CI cancel), raised like Ctrl-C so that every
    clean-up path (temporary files, the run status) runs; exit code 143."""


def _raise_terminated(signum, frame) -> None:
    raise Terminated


def _on_sigterm_raise():
    """Make SIGTERM raise :class:`Terminated`; returns the previous handler (None when not
    in the main thread, where handlers cannot be set)."""
    try:
        return signal.signal(signal.SIGTERM, _raise_terminated)
    except ValueError:
        return None


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
