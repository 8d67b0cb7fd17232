# frictionlab run: the true vehicle differs from the base config; the identification
# maneuvers are simulated with it, identified from the base, and the estimators are
# evaluated on fresh maneuvers of the truth.
truth:                      # factors on the base vehicle (Table 1 -> the test_truth car)
  cp: 0.758                 # 1.65e6 -> 1.25e6
  l: 0.85                   # 0.1 -> 0.085
  J_eff: 0.8
  b_eff: 0.8
  k: 0.83
  coulomb_friction: 0.75
  stiffness: 0.9
identification_scenarios: [steady_state, steering_transient, straight_accel_concrete,
                           straight_accel_snow, straight_accel_ice, coast_down,
                           turn_throttle_brake]
evaluation_scenarios: [daily_driving, lateral_excitation, combined, straight_accel_concrete,
                       straight_accel_snow, straight_accel_ice, wheel_spin]
methods: [integrated, lateral, longitudinal, ekf]
design_config: default
identification_config: default
estimator_config: default
lateral_channel: ekf          # the EKF as the lateral mode's estimator (docs/estimator.md, "Lateral channel")
seed: 11
