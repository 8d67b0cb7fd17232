"""Input and output layout of the estimator step Functions (integrated and EKF)."""

from __future__ import annotations

MEAS_NAMES = ("vx", "ax", "ay", "r", "delta", "tau_s", "tau_m", "omega_fl", "omega_fr",
              "omega_rl", "omega_rr", "delta_dot", "grade")
"""Order of the measurement vector (canonical log columns, SI units)."""

FLAG_NAMES = ("enable_lateral", "enable_aligning_peak", "enable_long_small_slip",
              "enable_long_large_slip", "has_wheel_speeds", "has_delta_dot", "reset", "hold")
"""Order of the flag vector (each 0 or 1).  ``reset`` restarts the filters from the
present sample (after a time gap) keeping mu_hat; ``hold`` freezes every estimate for
this sample and reports ``open_loop`` (a sample the caller knows to be invalid)."""

OUT_NAMES = ("mu_hat", "alpha_f_hat", "mode", "mu_lower")
"""Order of the output vector."""

MEAS_BOUNDS = {
    "vx": (-5.0, 100.0), "ax": (-40.0, 40.0), "ay": (-40.0, 40.0), "r": (-3.0, 3.0),
    "delta": (-1.0, 1.0), "tau_s": (-5000.0, 5000.0), "tau_m": (-5000.0, 5000.0),
    "omega_fl": (-50.0, 600.0), "omega_fr": (-50.0, 600.0), "omega_rl": (-50.0, 600.0),
    "omega_rr": (-50.0, 600.0), "delta_dot": (-10.0, 10.0), "grade": (-0.5, 0.5)}
"""Inputs are clipped to these ranges inside the step (the log validator's ranges), so
that any finite input gives a finite, in-range estimate."""
