# frictionlab run --quick: the same pipeline on fewer maneuvers and a coarse design grid.
truth:
  cp: 0.758
  l: 0.85
  J_eff: 0.8
  b_eff: 0.8
  k: 0.83
  coulomb_friction: 0.75
  stiffness: 0.9
identification_scenarios: [steady_state, steering_transient, straight_accel_concrete]
evaluation_scenarios: [daily_driving, lateral_excitation]
methods: [integrated, lateral, longitudinal, ekf]
design_config: quick        # a coarse grid and fewer SQP iterations
identification_config: default
estimator_config: default
lateral_channel: ekf          # the EKF as the lateral mode's estimator (docs/estimator.md, "Lateral channel")
seed: 11
