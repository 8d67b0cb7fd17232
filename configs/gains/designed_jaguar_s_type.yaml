# Produced by: frictionlab design --vehicle jaguar_s_type --out designed_jaguar_s_type.yaml
# (default design config: normalised-error / model-range reading of Eq. 14, frictionlab 0.1.0).
# Shipped so that tests and quick runs need not re-run the ~100 s design; 'frictionlab run' designs its own gains.
p1: 30.838554820473117
k1: 5.33585168413736e-09
k2: 4.451792731826915e-06
k3: 1.0448767250378753e-07
k4: 0.0007101799125376929
l1_form: plain
metrics:
  rs_fraction: 0.7229780801209396
  rs_fraction_paper_gains: 0.7031746031746053
  rs_fraction_unit_gains: 0.556009070294786
  settling_s:
    rise_05_09: 0.618
    step_09_04: 4.992
  settling_s_paper_gains:
    rise_05_09: 2.863
    step_09_04: null
  activation_alpha_bar_min: 0.0
  activation_alpha_bar_max: 1.0
  activation_level: 0.5
  activation_profile:
    abs_alpha_f_bar:
    - 0.0
    - 0.1
    - 0.2
    - 0.3
    - 0.4
    - 0.5
    - 0.6
    - 0.7
    - 0.8
    - 0.9
    - 1.0
    rs_fraction:
    - 0.7063
    - 0.7
    - 0.7476
    - 0.7603
    - 0.846
    - 0.6937
    - 0.6238
    - 0.727
    - 0.7683
    - 0.727
    - 0.6444
design:
  l1_form: plain
  mu_max: 1.0
  coordinates: normalised
  decay: absolute
  estimate_range: model
  d_factor: 0.01
  eps1_factor: 0.15
  eps2_factor: 0.5
  mu_hat_min: 0.02
  grid:
    n_alpha_f: 9
    n_alpha_r: 9
    n_mu: 4
    vx:
    - 12.0
    - 25.0
    delta:
    - 0.0
    delta_dot:
    - 0.0
    exclude_zero_slip: false
  validation_grid:
    n_alpha_f: 21
    n_alpha_r: 21
    n_mu: 10
    vx:
    - 10.0
    - 20.0
    - 30.0
    delta:
    - 0.0
    delta_dot:
    - 0.0
    exclude_zero_slip: false
  annulus:
    n_e1: 13
    n_e2: 13
    band: 0.003
    placement: box
  validation_annulus:
    n_e1: 13
    n_e2: 13
    band: 0.003
    placement: box
  uncertainty:
    cp_scale:
    - 0.8
    - 1.2
    mu_scale:
    - 0.95
    - 1.05
    mass_scale:
    - 0.95
    - 1.05
    members: bounds
    evaluation: worst_case
  search:
    paper:
      status: Maximum_Iterations_Exceeded
      iterations: 30
      kkt: 0.00891803716113367
      last_step: 0.023594025540115027
      surrogate: 0.6733049133665007
      rs_fraction_optimisation_grid: 0.6635802469135802
      settling_s: 4.992000000000001
      k4_factor: 2.0535250264571463
      wall_time_s: 36.25
  d: d_factor * ||P||_2 = d_factor * max(p1, 1)
  best_start: paper
  q_positive_fraction_unit_gains:
    plain: 0.9011337868480725
    ratio: 0.9011337868480725
    split: 0.9011337868480725
    product: 0.11141345427059712
  rs_fraction_optimisation_grid: 0.6635802469135802
  wall_time_s: 46.02
