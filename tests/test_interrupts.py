"""SIGTERM and Ctrl-C are never lost inside CasADi (frictionlab.interrupts).

CasADi's compiled wrapper calls back into Python while it picks an overload and clears
any exception raised there; a handler that only raised lost 21
of 30 SIGTERMs in the loop below (and 2 of 7 in ``frictionlab codegen``).
"""

from __future__ import annotations

import select
import signal
import subprocess
import sys
import textwrap

import pytest

from frictionlab.interrupts import InterruptHandlers, Terminated

SX_LOOP = textwrap.dedent("""
    import casadi as ca
    from frictionlab.interrupts import InterruptHandlers, Terminated
    x = ca.SX.sym("x")
    said = "ready"
    while True:
        try:
            with InterruptHandlers():  # say it once the handlers are set again
                print(said, flush=True)
                while True:  # SX with floats: SWIG's overload checks call back into Python
                    y = ca.fmin(ca.fmax(2.0 * x - 1.0, 0.3), 0.9) - 0.3
        except Terminated:
            said = "terminated"
        except KeyboardInterrupt:
            said = "interrupted"
""")


@pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="POSIX signals")
def test_no_signal_is_lost_in_casadi_arithmetic():
    proc = subprocess.Popen([sys.executable, "-c", SX_LOOP], stdout=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        said = []
        for signum in [signal.SIGTERM] * 30 + [signal.SIGINT] * 5:
            proc.send_signal(signum)
            ready, _, _ = select.select([proc.stdout], [], [], 5.0)
            said.append(proc.stdout.readline().strip() if ready else "lost")
            if said[-1] != ("terminated" if signum == signal.SIGTERM else "interrupted"):
                break
        assert said == ["terminated"] * 30 + ["interrupted"] * 5
    finally:
        proc.kill()
        proc.wait()


def test_the_handlers_are_restored_after_the_block():
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    with InterruptHandlers():
        assert signal.getsignal(signal.SIGTERM) is not before[0]
        with pytest.raises(Terminated):
            signal.raise_signal(signal.SIGTERM)
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before
    if hasattr(signal, "setitimer"):  # the check armed by the interrupts is cancelled
        assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
