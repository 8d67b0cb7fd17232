# Integrated estimator defaults (Table 3 / Fig. 13 switching). The paper gives no
# thresholds; each value and its reason is in docs/estimator.md.
rate: 100.0                   # Hz, nominal sample rate of the logs
mu_min: 0.05
mu_max: 1.2                   # real surfaces reach mu > 1 (see shared/data README)
mu_init: 0.5
min_speed: 3.0                # m/s, below it slip and slip angles are not defined
filter_bandwidth: 8.0         # Hz
filter_damping: 0.7
load_transfer: true
speed_reference: undriven_wheels
lateral_alpha_bar_min: 0.05
lateral_gate_mu: 1.0           # the gate is |alpha_f| / alpha_f,sl(mu = 1), independent of mu_hat
lateral_alpha_bar_max: 0.8
lateral_ay_min: 0.4
slip_correction_outside_lateral: false  # true: l1 e1 keeps alpha_f on the measured force (worse here, see docs)
peak_window: 2.0              # s, t_h of Eq. 26
peak_blocks: 8
peak_rho: 0.3                 # |rho| = 1/4 is the peak of tau_a (Eq. 24)
peak_margin: 0.95
moment_filter: 3.0            # Hz
kappa_small_min: 0.002
kappa_small_max: 0.02         # the paper's linear region 0-2 %
kappa_large: 0.3              # the paper's saturation region 30-100 %
longitudinal_ay_max: 0.5      # m/s^2: "valid when lateral excitation is small"
rls_forgetting: 0.98          # time constant 0.5 s at 100 Hz
rls_p0: 100.0
rls_min_samples: 0.5          # s
large_slip_forgetting: 0.98
slip_filter: 5.0              # Hz
min_dwell: 0.2                # s
rk4_margin: 2.0
# glitch gate (docs/estimator.md#glitch-gate): one implausible sample must not move mu_hat
glitch_gate: true
gate_sigma: 8.0               # noise band, in running means of |innovation|
gate_persist: 3               # samples after which a lasting jump is accepted as real
gate_scale_time: 2.0          # s, time constant of the running noise scale
