"""Glitch gate: per-channel plausibility test of every measurement, inside the step.

A single corrupted sample (a CAN frame with a wrong value, an ADC spike) that is still
inside the channel's physical range passes every log check, and through the
state-variable filters and the aligning-moment window it can move ``mu_hat`` far and
for seconds (one ``tau_s`` sample of 4999 N m drove ``mu_hat`` on ice from 0.18 to
1.14 for 2.4 s).  The gate is an innovation test on each channel against its last
accepted value:

    e_k   = x_k - x_held                       (innovation of channel x)
    tol_k = rate_max dt + n_sigma s_k          (physical slew over dt + noise band)
    |e_k| > tol_k  ->  x_k is replaced by x_held and flagged as rejected

``rate_max`` is the fastest physically plausible change of the channel
(:data:`~frictionlab.runtime.layout.MEAS_RATE_LIMITS`, per second) and ``s_k`` a
running mean of the channel's own accepted ``|e|`` (time constant ``gate_scale_time``,
each update capped at the tolerance so that one large sample cannot open the gate):
the band follows the sensor's noise and vibration, so a noisy real accelerometer is
not gated as tightly as a clean simulated one.  A value that stays away for
``gate_persist`` samples is a real change, not a glitch: it is accepted and becomes the
new reference, so a gate can delay a true step by at most ``gate_persist - 1``
samples and can never lock a channel out.  The first sample and a ``reset`` (after a
gap) accept everything.

The gate is a wrapper around any step Function with the layout of
:mod:`frictionlab.runtime.layout`: it appends its memory (held value, rejection count
and noise scale per channel) and one output, ``rejected``, the bit mask of the
channels replaced in that sample (bit ``i`` is ``MEAS_NAMES[i]``).
"""

from __future__ import annotations

import casadi as ca

from frictionlab.models.casadi_ops import clip
from frictionlab.runtime.layout import (
    FLAG_NAMES,
    MEAS_BOUNDS,
    MEAS_NAMES,
    MEAS_RATE_LIMITS,
    OUT_NAMES,
)
from frictionlab.runtime.settings import EstimatorSettings

GATE_OUTPUT = "rejected"
"""Name of the output the gate appends: bit mask of the rejected channels."""


def gate_memory_names() -> tuple[str, ...]:
    """Memory entries of the gate, appended after the wrapped step's memory."""
    return (tuple(f"gate_held_{n}" for n in MEAS_NAMES)
            + tuple(f"gate_count_{n}" for n in MEAS_NAMES)
            + tuple(f"gate_scale_{n}" for n in MEAS_NAMES) + ("gate_samples",))


def rejected_channels(mask: float) -> tuple[str, ...]:
    """Names of the channels set in a ``rejected`` bit mask."""
    bits = int(round(float(mask)))
    return tuple(n for i, n in enumerate(MEAS_NAMES) if bits >> i & 1)


def glitch_gate(meas, held, count, scale, samples, dt, accept_all,
                settings: EstimatorSettings):
    """One sample of the gate (symbolic).

    Parameters
    ----------
    meas : SX (n_meas,)
        Measurements (:data:`MEAS_NAMES` order, SI units), clipped to
        :data:`MEAS_BOUNDS` here.
    held, count, scale : SX (n_meas,)
        Last accepted value, consecutive rejections [samples] and noise scale (same
        unit as the channel) of each channel.
    samples : SX
        Samples seen so far (the noise scale is a plain running mean over the first
        ``gate_scale_time`` seconds, then an exponential one).
    dt : SX
        Sample interval [s].
    accept_all : SX (boolean)
        First sample or reset: every value is accepted and becomes the reference.
    settings : estimator settings (``gate_sigma``, ``gate_persist``, ``gate_scale_time``)

    Returns
    -------
    clean : SX (n_meas,)
        Measurements with rejected values replaced by the held value.
    held_next, count_next, scale_next : SX (n_meas,)
    samples_next : SX
        Gate memory after the sample.
    mask : SX
        Bit mask of the rejected channels.
    """
    alpha = clip(ca.fmax(dt / settings.gate_scale_time, 1.0 / (samples + 1.0)), 0.0, 1.0)
    clean, held_n, count_n, scale_n = [], [], [], []
    mask = 0.0
    for i, name in enumerate(MEAS_NAMES):
        x = clip(meas[i], *MEAS_BOUNDS[name])
        innov = ca.fabs(x - held[i])
        tol = MEAS_RATE_LIMITS[name] * dt + settings.gate_sigma * scale[i]
        reject = ca.logic_and(ca.logic_and(innov > tol, ca.logic_not(accept_all)),
                              count[i] < settings.gate_persist - 1)
        clean.append(ca.if_else(reject, held[i], x))
        held_n.append(ca.if_else(reject, held[i], x))
        count_n.append(ca.if_else(reject, count[i] + 1.0, 0.0))
        # a re-anchoring step (after gate_persist rejections) or a reset is not noise
        learn = ca.logic_and(ca.logic_not(reject),
                             ca.logic_and(ca.logic_not(accept_all), count[i] < 0.5))
        scale_n.append(ca.if_else(learn, scale[i] + alpha * (ca.fmin(innov, tol) - scale[i]),
                                  scale[i]))
        mask = mask + ca.if_else(reject, float(2**i), 0.0)
    samples_n = ca.fmin(samples + 1.0, 1e9)
    return (ca.vertcat(*clean), ca.vertcat(*held_n), ca.vertcat(*count_n),
            ca.vertcat(*scale_n), samples_n, mask)


def with_glitch_gate(step: ca.Function, first_index: int,
                     settings: EstimatorSettings) -> ca.Function:
    """Wrap a step Function ``(mem, meas, flags, dt) -> (mem_next, out)`` with the gate.

    Parameters
    ----------
    step : the step to protect (SX Function, layout of :mod:`frictionlab.runtime.layout`)
    first_index : index in the step's memory of its ``initialized`` entry (< 0.5 before
        the first sample)
    settings : estimator settings; ``glitch_gate: false`` makes the gate pass everything
        (the memory and the ``rejected`` output stay, always 0)

    Returns
    -------
    Function
        ``(mem + gate memory, meas, flags, dt) -> (mem_next + gate memory, out)``, the
        same names as ``step``; ``out`` is the step's with ``rejected`` inserted at its
        place in :data:`~frictionlab.runtime.layout.OUT_NAMES`.
    """
    n_mem = step.size1_in(0)
    mem = ca.SX.sym("mem", n_mem + len(gate_memory_names()))
    meas = ca.SX.sym("meas", len(MEAS_NAMES))
    flags = ca.SX.sym("flags", len(FLAG_NAMES))
    dt = ca.SX.sym("dt")
    core, clean, gate_next, mask = gated_inputs(mem, meas, flags, dt, n_mem, first_index,
                                                settings)
    core_next, out = step(core, clean, flags, dt)
    return ca.Function(step.name(), [mem, meas, flags, dt],
                       [ca.vertcat(core_next, gate_next), with_gate_output(out, mask)],
                       step.name_in(), step.name_out(), {"cse": True})


def gated_inputs(mem, meas, flags, dt, n_mem: int, first_index: int,
                 settings: EstimatorSettings):
    """The gate in front of a step, symbolically: what the step sees and what it keeps.

    Parameters
    ----------
    mem : SX (n_mem + gate memory,)
        The gated step's memory: the step's own ``n_mem`` entries, then
        :func:`gate_memory_names`.
    meas, flags, dt : SX
        The step's inputs (:mod:`frictionlab.runtime.layout`; ``dt`` [s]).
    n_mem : size of the step's own memory
    first_index : index in the step's memory of its ``initialized`` entry
    settings : estimator settings (``glitch_gate: false`` accepts everything)

    Returns
    -------
    core : SX (n_mem,)
        The step's own memory.
    clean : SX (n_meas,)
        Measurements after the gate (clipped, rejected values replaced).
    gate_next : SX (gate memory,)
        The gate's memory after the sample.
    mask : SX
        Bit mask of the rejected channels.
    """
    n_meas = len(MEAS_NAMES)
    core = mem[:n_mem]
    held = mem[n_mem:n_mem + n_meas]
    count = mem[n_mem + n_meas:n_mem + 2 * n_meas]
    scale = mem[n_mem + 2 * n_meas:n_mem + 3 * n_meas]
    samples = mem[n_mem + 3 * n_meas]
    first = ca.logic_or(core[first_index] < 0.5, flags[FLAG_NAMES.index("reset")] > 0.5)
    if not settings.glitch_gate:
        first = 1.0
    dt_c = clip(dt, 1e-5, 1.0)
    clean, held_n, count_n, scale_n, samples_n, mask = glitch_gate(
        meas, held, count, scale, samples, dt_c, first, settings)
    return core, clean, ca.vertcat(held_n, count_n, scale_n, samples_n), mask


def with_gate_output(out, mask):
    """A step's output vector with the gate's ``rejected`` mask inserted at its place in
    :data:`~frictionlab.runtime.layout.OUT_NAMES`."""
    at = OUT_NAMES.index(GATE_OUTPUT)
    return ca.vertcat(out[:at], mask, out[at:])


__all__ = ["GATE_OUTPUT", "gate_memory_names", "gated_inputs", "glitch_gate", "rejected_channels",
           "with_gate_output", "with_glitch_gate"]
