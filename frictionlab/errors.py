"""Exception hierarchy of frictionlab's user-facing errors.

The CLI maps :class:`UserInputError` (and the ``ValueError`` subclasses
``ConfigError`` and ``LogError``) to exit code 2 and :class:`FrictionlabFailure`
to exit code 1, printing one line to stderr, never a traceback.
"""


class UserInputError(ValueError):
    """Bad user input: a wrong argument, config or log (exit code 2)."""


class FrictionlabFailure(RuntimeError):
    """A computation failed on valid input (solver, integrator, compiler; exit code 1)."""
