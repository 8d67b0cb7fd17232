# Produced by: frictionlab design --vehicle jaguar_s_type --out designed_jaguar_s_type.yaml
# (default design config, frictionlab 0.1.0, 2026-12-12). Shipped so that tests and quick runs
# need not re-run the 40 s design; 'frictionlab run' designs its own gains.
p1: 1.0
k1: 2.13225272050838e-09
k2: 2.8029796261916705e-06
k3: 1.3522033919356887e-07
k4: 0.0008529716375639477
l1_form: plain
metrics:
  rs_fraction: 0.009070294784580499
  rs_fraction_paper_gains: 0.0006046863189720333
  rs_fraction_unit_gains: 0.01874527588813303
design:
  l1_form: plain
  mu_max: 1.0
  d_factor: 0.01
  eps1_factor: 0.15
  eps2_factor: 0.5
  mu_hat_min: 0.02
  grid:
    n_alpha_f: 11
    n_alpha_r: 11
    n_mu: 5
    vx:
    - 12.0
    - 25.0
    delta:
    - 0.0
    delta_dot:
    - 0.0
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
  annulus:
    n_e1: 9
    n_e2: 9
    band: 0.003
  validation_annulus:
    n_e1: 13
    n_e2: 13
    band: 0.003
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
  search:
    solver: sqpmethod
    max_iter: 25
    log10_lower: -11.0
    log10_upper: 3.0
    p1_log10_range:
    - 0.0
    - 3.0
    max_pole: 1000.0
    temperature: 0.25
    starts:
    - paper
    - unit
    n_random_starts: 0
    seed: 0
    paper_gains: paper_eq22
  d: d_factor * ||P||_2 = d_factor * max(p1, 1)
  best_start: paper
  q_positive_fraction_unit_gains:
    plain: 0.9011337868480725
    ratio: 0.9011337868480725
    split: 0.9011337868480725
    product: 0.11141345427059712
  rs_fraction_optimisation_grid: 0.04132231404958678
  wall_time_s: 38.85
