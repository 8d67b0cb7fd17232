# EKF noise for the shared real track log (shared/data/stanford-20140222, method force).
# Sensor noise in the 2-8 Hz band of that log is about 0.2 m/s^2 on ay (200 N) and
# 0.17 rad/s^2 on the filtered r_dot (270 N m); the values below are larger because the
# error of the identified Brush tire against that car's tires dominates (docs/ekf.md,
# "Force-only"). Measured: bench/stanford.py.
q_alpha: 5.0e-5
q_mu: 0.001                # 1/s: a track surface changes slowly
r_lateral_force: 1000.0    # N: ~1 m/s^2 x 982 kg, model error of the Brush fit included
r_aligning_moment: 1.5
excitation_ay: 0.0
p0_alpha: 1.0e-4
p0_mu: 0.1
p_min: 1.0e-10
p_alpha_max: 0.01
p_mu_max: 0.25
r_yaw_moment: 3000.0       # N m: Iz x ~2 rad/s^2, model error included
slide_cap: 1.0
mu_gate: 0.0
