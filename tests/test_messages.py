"""One format for what the commands say: ``warning:`` / ``notice:`` lines, each once per
run, and numbers ``value +- interval unit`` rounded to their uncertainty."""

from __future__ import annotations

import logging
import math
import re
import warnings

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from frictionlab import messages
from frictionlab.cli import main
from frictionlab.io.record import ExtraColumnsWarning, Log
from frictionlab.io.writer import write_log
from frictionlab.logs import read_log
from frictionlab.messages import Messages, command_messages, format_quantity
from frictionlab.runtime.api import EstimateResult

# ------------------------------------------------------------------------- lines


def test_each_text_once_per_run(capsys):
    m = Messages()
    assert m.warning("a thing") and not m.warning("a thing")
    assert m.notice("a thing")  # a notice is not the warning
    assert m.warning("two\n   lines")  # wrapped text becomes one line
    assert capsys.readouterr().err.splitlines() == [
        "warning: a thing", "notice: a thing", "warning: two lines"]


def test_python_warnings_become_one_line_each(capsys):
    """No source file and line, no category name; the same text from two places once;
    a second text from the same line (a second log) is not swallowed; ignored columns
    are a notice."""
    m = Messages()
    with m.capturing():
        warnings.warn("first text", UserWarning, stacklevel=1)
        warnings.warn("first text", UserWarning, stacklevel=1)  # another line, same text
        for name in ("a.csv", "b.csv"):
            warnings.warn(f"{name}: held samples", UserWarning, stacklevel=1)
        warnings.warn("x.csv: ignoring non-canonical column(s) 'k'", ExtraColumnsWarning,
                      stacklevel=1)
    assert capsys.readouterr().err.splitlines() == [
        "warning: first text", "warning: a.csv: held samples", "warning: b.csv: held samples",
        "notice: x.csv: ignoring non-canonical column(s) 'k'"]


def test_frictionlab_log_warnings_share_the_format(capsys):
    """A stage's ``LOG.warning`` is a ``warning:`` line, not ``WARNING frictionlab.x: ...``;
    the logger is restored afterwards."""
    logger = logging.getLogger("frictionlab.identification.tire")
    m = Messages()
    with m.capturing():
        logger.warning("logs differ in their %s", "source")
        logger.info("not shown at the default level")
    assert capsys.readouterr().err == "warning: logs differ in their source\n"
    assert logging.getLogger("frictionlab").propagate
    assert not logging.getLogger("frictionlab").handlers


def test_a_command_says_a_notice_once_however_often_the_log_is_read(tmp_path, capsys):
    """The ignored-columns notice is issued by every read of a log with extra columns
    (frictionlab.io.readers and .ingest): a decorated command prints it once."""
    t = np.arange(0.0, 1.0, 0.01)
    path = tmp_path / "x.csv"
    path.write_text("t,vx,delta_fl\n" + "".join(f"{v:.2f},20.0,0.0\n" for v in t))

    @command_messages
    def run(_args) -> int:
        read_log(path, require="any")
        read_log(path, require="any")
        messages.warning("done twice")
        messages.warning("done twice")
        return 0

    assert run(None) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == [f"notice: {path}: ignoring non-canonical column(s) 'delta_fl'",
                   "warning: done twice"]


def test_evaluate_prints_no_raw_python_warning(tmp_path, capsys):
    """``evaluate`` on a log with extra columns: one ``notice:`` line, no source line."""
    n = 400
    t = np.arange(n) * 0.01
    log = Log.from_columns({"t": t, "vx": np.full(n, 20.0), "ay": np.zeros(n),
                            "r": np.zeros(n), "delta": np.zeros(n),
                            "mu_ref": np.full(n, 0.9)})
    path = tmp_path / "log.csv"
    write_log(log, path)
    text = path.read_text().splitlines()
    path.write_text("\n".join([text[0] + ",delta_fl"] + [ln + ",0" for ln in text[1:]]) + "\n")
    est = EstimateResult(t=t, mu_hat=np.full(n, 0.9), alpha_f_hat=np.zeros(n),
                         mode=np.zeros(n, dtype=int), mu_lower=np.zeros(n))
    from frictionlab.estimates import write_estimate

    write_estimate(est, tmp_path / "est.csv")
    code = main(["evaluate", str(tmp_path / "est.csv"), "--log", str(path), "--vehicle",
                 "jaguar_s_type"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert [ln for ln in err.splitlines() if "delta_fl" in ln] == [
        f"notice: {path}: ignoring non-canonical column(s) 'delta_fl'"]
    assert "Warning:" not in err and ".py:" not in err


# ------------------------------------------------------------------------ numbers


def test_the_issue_numbers():
    """identify's mu and cp l^2 of the Stanford log (issue 14): no '- +-'."""
    assert (format_quantity(0.97957, "-", std_error=0.022, ci=(0.93654, 1.0226))
            == "0.980 +- 0.022 (95 %: 0.937 .. 1.023)")
    assert (format_quantity(33058.0, "N", std_error=1.1e3, ci=(30875.0, 35241.0))
            == "33100 +- 1100 N (95 %: 30900 .. 35200 N)")


def test_numbers_without_a_usable_interval():
    assert format_quantity(0.97957, "-") == "0.97957"
    assert format_quantity(2.5, "m", std_error=0.0) == "2.5 +- n/a m"
    assert format_quantity(2.5, "m", std_error=math.inf) == "2.5 +- n/a m"
    assert format_quantity(None, "m") == "not available"
    assert format_quantity(math.nan, "m", std_error=1.0) == "nan m"


def test_small_gains_in_scientific_notation():
    assert format_quantity(5.34e-9, std_error=1.04e-10) == "5.34e-09 +- 0.10e-09"
    assert format_quantity(7.1e-4, std_error=2.2e-5) == "7.10e-04 +- 0.22e-04"
    assert format_quantity(0.0071, std_error=0.00022) == "0.00710 +- 0.00022"


_PAIR = re.compile(r"^(\S+) \+- (\S+)$")


@given(value=st.floats(-1e5, 1e5, allow_nan=False),
       std=st.floats(1e-2, 1e4, allow_nan=False))
def test_rounding_keeps_two_digits_of_the_uncertainty(value, std):
    """The printed std has 2 significant digits, within half a unit of its last digit of
    the true std; the printed value is within half that unit of the true value (plus
    1e-9 relative for the float arithmetic)."""
    m = _PAIR.match(format_quantity(value, std_error=std))
    assert m, format_quantity(value, std_error=std)
    v, s = float(m.group(1)), float(m.group(2))
    unit = 10.0 ** (math.floor(math.log10(std)) - 1)
    tol = 0.5 * unit * (1 + 1e-9) + 1e-12 * abs(value)
    assert abs(s - std) <= tol and abs(v - value) <= tol
    digits = m.group(2).replace(".", "").lstrip("0")
    assert 1 <= len(digits.rstrip("0") or "0") <= 2
