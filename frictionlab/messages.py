"""What the commands tell the user on stderr, in one format: warnings, notices, numbers.

Every command prints a problem it worked around as one line ``warning: TEXT`` and an
information the user may want as ``notice: TEXT``, each text once per run (one command
invocation), whoever issued it: the command itself (:func:`warning`, :func:`notice`), a
library's :func:`warnings.warn` or a ``frictionlab.*`` logger at level WARNING.  Without
this, Python prints a warning with its source file and line, a logger as
``WARNING frictionlab.x: ...``, and a log read twice repeats its notes.

A command's ``run(args)`` is decorated with :func:`command_messages`; inside it
:func:`warning` and :func:`notice` share the run's record of what was said.  Outside a
decorated command (library use, a test) they print without that memory.

Numbers with an uncertainty are formatted by :func:`format_quantity`
(``value +- interval unit``).
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import logging
import math
import sys
import warnings
from collections.abc import Callable, Iterator
from typing import TextIO, TypeVar

from frictionlab.io.record import ExtraColumnsWarning

NOTICE_CATEGORIES: tuple[type[Warning], ...] = (ExtraColumnsWarning,)
"""Python warning categories that are information, not a problem: printed as
``notice:`` (columns outside the canonical schema are ignored by design)."""

_F = TypeVar("_F", bound=Callable[..., int])


class Messages:
    """The ``warning:`` and ``notice:`` lines of one run, each text printed once.

    Parameters
    ----------
    stream : text stream, optional
        Where the lines go; default ``sys.stderr`` at the time of printing (so that a
        test's capture sees them).
    """

    def __init__(self, stream: TextIO | None = None) -> None:
        self._stream = stream
        self._said: set[tuple[str, str]] = set()

    def warning(self, text: str) -> bool:
        """Print ``warning: text`` unless this run said it already; True if printed."""
        return self._say("warning", text)

    def notice(self, text: str) -> bool:
        """Print ``notice: text`` unless this run said it already; True if printed."""
        return self._say("notice", text)

    def _say(self, kind: str, text: str) -> bool:
        text = " ".join(str(text).split())  # one line, whatever the issuer wrapped
        if (kind, text) in self._said:
            return False
        self._said.add((kind, text))
        print(f"{kind}: {text}", file=self._stream or sys.stderr, flush=True)
        return True

    def python_warning(self, caught: warnings.WarningMessage) -> bool:
        """A warning recorded by ``warnings.catch_warnings(record=True)``: ``notice:``
        for :data:`NOTICE_CATEGORIES`, else ``warning:``; True if printed."""
        return self._show_warning(caught.message, caught.category, caught.filename,
                                  caught.lineno)

    def _show_warning(self, message, category, filename, lineno, file=None, line=None
                      ) -> bool:
        if issubclass(category, NOTICE_CATEGORIES):
            return self.notice(str(message))
        return self.warning(str(message))

    @contextlib.contextmanager
    def capturing(self) -> Iterator[Messages]:
        """Route Python warnings and ``frictionlab.*`` log records >= WARNING through
        this record while the block runs (restored afterwards).

        Every ``UserWarning`` (frictionlab's own categories derive from it) is shown
        and deduplicated by its text here instead of by Python's per-source-line
        registry, which would repeat a text issued from two places and swallow a second
        log's note issued from the same line; other categories keep their filters
        (a library's ``DeprecationWarning`` stays hidden).
        """
        handler = _MessagesHandler(self)
        logger = logging.getLogger("frictionlab")
        propagate = logger.propagate
        with warnings.catch_warnings():
            warnings.filterwarnings("always", category=UserWarning)
            warnings.showwarning = self._show_warning
            logger.addHandler(handler)
            logger.propagate = False
            try:
                yield self
            finally:
                logger.removeHandler(handler)
                logger.propagate = propagate


class _MessagesHandler(logging.Handler):
    """Log records of level WARNING and above as ``warning:`` lines; lower levels go on
    to the root logger's handler (``--verbose``) as before."""

    def __init__(self, messages: Messages) -> None:
        super().__init__(level=logging.NOTSET)
        self._messages = messages

    def emit(self, record: logging.LogRecord) -> None:
        if record.levelno >= logging.WARNING:
            self._messages.warning(record.getMessage())
            return
        root = logging.getLogger()
        if record.levelno >= root.getEffectiveLevel():
            for h in root.handlers:
                if record.levelno >= h.level:
                    h.handle(record)


_CURRENT: contextvars.ContextVar[Messages | None] = contextvars.ContextVar(
    "frictionlab_messages", default=None)


def current() -> Messages:
    """The running command's :class:`Messages` (a fresh one outside a command)."""
    return _CURRENT.get() or Messages()


def warning(text: str) -> bool:
    """``warning: text`` on stderr, once per run (see the module notes)."""
    return current().warning(text)


def notice(text: str) -> bool:
    """``notice: text`` on stderr, once per run (see the module notes)."""
    return current().notice(text)


def python_warning(caught: warnings.WarningMessage) -> bool:
    """A recorded Python warning as ``warning:`` / ``notice:``, once per run."""
    return current().python_warning(caught)


def command_messages(run: _F) -> _F:
    """Decorate a command's ``run(args) -> int``: one :class:`Messages` for the whole
    command, capturing Python warnings and ``frictionlab.*`` log warnings."""

    @functools.wraps(run)
    def wrapped(*args, **kwargs):
        messages = Messages()
        token = _CURRENT.set(messages)
        try:
            with messages.capturing():
                return run(*args, **kwargs)
        finally:
            _CURRENT.reset(token)

    return wrapped  # type: ignore[return-value]


def _number_format(value: float, std: float | None) -> Callable[[float], str]:
    """How the numbers of one quantity are printed: to the second significant digit of
    ``std`` (fixed point, or scientific with a common exponent outside 1e-3..1e6), or
    with 5 significant digits without a usable ``std``."""
    if std is None:
        return lambda x: f"{x:.5g}"
    last = math.floor(math.log10(std)) - 1  # decimal exponent of the last digit shown
    top = max(abs(value), std)
    if 1e-3 <= top < 1e6:
        if last >= 0:
            return lambda x: f"{round(x / 10.0**last) * 10.0**last:.0f}"
        return lambda x: f"{x:.{-last}f}"
    e = math.floor(math.log10(top))
    return lambda x: f"{x / 10.0**e:.{e - last}f}e{e:+03d}"


def format_quantity(value: float | None, unit: str = "", *, std_error: float | None = None,
                    ci: tuple[float, float] | None = None, ci_label: str = "95 %") -> str:
    """``value +- interval unit``, the value rounded to the interval's precision.

    Parameters
    ----------
    value : float or None
        The estimate, in ``unit``; None prints ``not available``.
    unit : str
        SI unit; ``""`` and ``"-"`` (dimensionless) print nothing.
    std_error : float, optional
        Standard error [unit], shown after ``+-`` with two significant digits; the
        value and ``ci`` are rounded to the same decimal place (the GUM's rule).
        Zero or non-finite: ``+- n/a`` and the value with 5 significant digits.
    ci : (float, float), optional
        Confidence interval [unit], appended as ``(95 %: low .. high unit)``.
    ci_label : str
        Its level as printed.

    Returns
    -------
    str

    Examples
    --------
    >>> format_quantity(0.97957, "-", std_error=0.022, ci=(0.93654, 1.0226))
    '0.980 +- 0.022 (95 %: 0.937 .. 1.023)'
    >>> format_quantity(33058.0, "N", std_error=1100.0)
    '33100 +- 1100 N'
    >>> format_quantity(5.34e-9, std_error=1.04e-10)
    '5.34e-09 +- 0.10e-09'
    """
    suffix = "" if unit in ("", "-") else f" {unit}"
    if value is None:
        return "not available"
    if not math.isfinite(value):
        return f"{value}{suffix}"
    usable = std_error is not None and math.isfinite(std_error) and std_error > 0
    num = _number_format(value, std_error if usable else None)
    text = num(value)
    if std_error is not None:
        text += f" +- {num(std_error)}" if usable else " +- n/a"
    text += suffix
    if ci is not None:
        text += f" ({ci_label}: {num(ci[0])} .. {num(ci[1])}{suffix})"
    return text
