"""The exception hierarchy of frictionlab: one root, two branches.

::

    FrictionlabError(Exception)
    ├── UserInputError(FrictionlabError, ValueError)       exit code 2
    │     ConfigError, LogError, InputFileError, OutputFolderError, ForeignFileError,
    │     LibraryMismatchError
    └── FrictionlabFailure(FrictionlabError, RuntimeError)  exit code 1
          SimulationError, LibraryModifiedError

:class:`UserInputError` is bad input: a config, a log, an argument, an output path the
tool may not use; the user fixes the input. :class:`FrictionlabFailure` is a computation
that failed on valid input (solver, integrator, compiler) or a build whose integrity is
broken (a library modified after its build). The CLI maps the branches to the exit codes
and prints one line on stderr, never a traceback; anything else is a bug and shows one.

Every exception class of frictionlab derives from exactly one branch
(``tests/test_errors.py``). :class:`UserInputError` is a ``ValueError`` and
:class:`FrictionlabFailure` a ``RuntimeError``, so code written against the built-in
types keeps working. This module is a leaf: it imports nothing.
"""

__all__ = ["FrictionlabError", "FrictionlabFailure", "UserInputError"]


class FrictionlabError(Exception):
    """The root of every exception frictionlab raises on purpose (never raised itself)."""


class UserInputError(FrictionlabError, ValueError):
    """Bad user input: a wrong argument, config or log (exit code 2)."""


class FrictionlabFailure(FrictionlabError, RuntimeError):
    """A computation failed on valid input (solver, integrator, compiler) or a build's
    integrity is broken (exit code 1)."""
