# EKF baseline: noise covariances and covariance guards.
# Defaults are derived from the simulator's sensor noise (configs/simulator/default.yaml)
# and the measured error of the Eq. 5 aligning-moment sensor; reasoning in docs/ekf.md.
q_alpha: 5.0e-5            # rad^2/s: steer-rate noise 2.5e-7 + Eq. 36 model error ~4e-5
q_mu: 0.01                 # 1/s: sigma grows by 0.32 in 10 s without excitation
r_lateral_force: 150.0     # N: m * 0.05 m/s^2 = 103 N (DC-equivalent) + 2 % force-model error
r_aligning_moment: 1.5     # N m: torques/steer-rate noise 0.62 + Coulomb sign 1.15, rounded up
excitation_ay: 0.0         # m/s^2, 0: no inflation of R_22 at low |ay| (measured: no gain)
p0_alpha: 1.0e-4           # rad^2 (0.57 deg): |alpha_f| at the start of a log
p0_mu: 0.1                 # sigma 0.32: mu_init = 0.5 with surfaces 0.15 ... 1.0
p_min: 1.0e-10             # floor of both diagonal entries of P
p_alpha_max: 0.01          # rad^2 (5.7 deg)
p_mu_max: 0.25             # sigma 0.5 = half the mu range: P_mu never grows beyond it
r_yaw_moment: 400.0        # N m: force-only measurement Iz r_dot (method force); Iz x 0.2 rad/s^2
slide_cap: 1.0             # |alpha_f| <= 1.0 x the Brush full-sliding angle at mu_hat (docs/ekf.md)
mu_gate: 0.0               # no mu-update gate (measured: no gain on the real track log)
accel_floor: 0.9           # mu_hat >= 0.9 sqrt(ax^2 + ay^2)/g, filtered (docs/ekf.md, "Friction floor")
