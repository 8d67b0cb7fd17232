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

OUT_NAMES = ("mu_hat", "alpha_f_hat", "mode", "mu_lower", "rejected", "mu_std", "beta_hat")
"""Order of the output vector.  ``rejected`` is the bit mask of the measurements the
glitch gate replaced in that sample (bit ``i`` is ``MEAS_NAMES[i]``,
:mod:`frictionlab.runtime.gate`, which inserts it at its place); ``mu_std`` is the
standard deviation of ``mu_hat`` [-] (docs/estimator.md, "Uncertainty")."""

MEAS_BOUNDS = {
    "vx": (-5.0, 100.0), "ax": (-40.0, 40.0), "ay": (-40.0, 40.0), "r": (-3.0, 3.0),
    "delta": (-1.0, 1.0), "tau_s": (-5000.0, 5000.0), "tau_m": (-5000.0, 5000.0),
    "omega_fl": (-50.0, 600.0), "omega_fr": (-50.0, 600.0), "omega_rl": (-50.0, 600.0),
    "omega_rr": (-50.0, 600.0), "delta_dot": (-10.0, 10.0), "grade": (-0.5, 0.5)}
"""Inputs are clipped to these ranges inside the step (the log validator's ranges), so
that any finite input gives a finite, in-range estimate."""

MEAS_RATE_LIMITS = {
    "vx": 15.0, "ax": 50.0, "ay": 50.0, "r": 5.0, "delta": 1.5, "tau_s": 2000.0,
    "tau_m": 2000.0, "omega_fl": 150.0, "omega_fr": 150.0, "omega_rl": 150.0,
    "omega_rr": 150.0, "delta_dot": 30.0, "grade": 0.5}
"""Fastest physically plausible change of each measurement, per second (the glitch gate's
slew term, :mod:`frictionlab.runtime.gate`): vx 15 m/s^2 (1.5 g braking); ax, ay a jerk
of 50 m/s^3 (an evasive lane change is 10-30); r a yaw acceleration of 5 rad/s^2; delta
a road-wheel rate of 1.5 rad/s (about 1300 deg/s at the hand wheel); kingpin torques
2000 N m/s; wheel speeds 150 rad/s^2 (spin-up on ice: the wheel_spin scenario's fastest
is 117 rad/s^2); delta_dot 30 rad/s^2; grade 0.5 1/s.  Each is above the fastest change
of the signals in the simulator's scenarios (steering transient, wheel spin, lane
changes); measurement noise and vibration (the real track log's accelerometers move by
up to 6 m/s^2 between samples) are covered by the gate's adaptive band, not by these
limits."""
