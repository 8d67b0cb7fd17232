"""Sensor layer: truth signals -> canonical log columns with seeded noise and bias."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from frictionlab.simulator.settings import SensorSettings

_NOISY = ("vx", "ax", "ay", "r", "delta", "delta_dot", "tau_s", "tau_m", "vy_ref",
          "tau_a_ref")
_WHEELS = ("omega_fl", "omega_fr", "omega_rl", "omega_rr")

SIMULATED_COLUMNS = ("t", "vx", "ax", "ay", "r", "delta", "tau_s", "tau_m") + _WHEELS + (
    "delta_dot", "grade", "vy_ref", "tau_a_ref", "mu_ref")
"""The columns of every simulated log, in this order (the canonical order, without
``r_dot``); ``frictionlab simulate`` recognises its own earlier logs by them."""


def apply_sensors(truth: Mapping[str, np.ndarray], cfg: SensorSettings) -> dict[str, np.ndarray]:
    """Build the canonical log columns from truth signals.

    Parameters
    ----------
    truth : noise-free signals on the sensor time grid (``t`` [s], states, outputs)
    cfg : sample rate, seed, noise standard deviations and biases (SI units)

    Returns
    -------
    dict
        Exactly the canonical columns of ``docs/log-format.md`` (lateral,
        longitudinal and optional groups), in that order.  ``mu_ref`` and
        ``grade`` are the exact truth; every other channel is
        ``truth + bias + N(0, noise^2)`` with a generator seeded by ``cfg.seed``.
    """
    rng = np.random.default_rng(cfg.seed)
    clean = {
        "vx": truth["vx"], "ax": truth["ax"], "ay": truth["ay"], "r": truth["r"],
        "delta": truth["delta"], "delta_dot": truth["delta_dot"],
        "tau_s": truth["tau_s"], "tau_m": truth["tau_m"], "vy_ref": truth["vy"],
        "tau_a_ref": truth["tau_a_tot"],
    }
    n = len(truth["t"])
    out: dict[str, np.ndarray] = {"t": np.asarray(truth["t"], dtype=float)}
    noisy: dict[str, np.ndarray] = {}
    for name in _NOISY:
        sigma = getattr(cfg.noise, name)
        bias = getattr(cfg.bias, name, 0.0)
        noisy[name] = clean[name] + bias + sigma * rng.standard_normal(n)
    for wh in _WHEELS:
        noisy[wh] = truth[wh] + cfg.noise.omega * rng.standard_normal(n)
    for name in SIMULATED_COLUMNS[1:]:
        if name == "grade":
            out[name] = np.asarray(truth["grade"], dtype=float)
        elif name == "mu_ref":
            out[name] = np.asarray(truth["mu_cg"], dtype=float)
        else:
            out[name] = noisy[name]
    return out
