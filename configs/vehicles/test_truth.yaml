# "True" vehicle for identification tests: deliberately NOT Table 1, so that an
# identification that merely returns its initial guess (the Jaguar file) fails.
# Differences to jaguar_s_type.yaml: tire cp and l, all four steering parameters and
# the stiffness map (K x 0.9).  Everything else is copied from jaguar_s_type.yaml.

name: test truth (perturbed Jaguar S-type)
mass: 2050.0          # [kg] as jaguar_s_type.yaml (Table 1)
yaw_inertia: 3344.0   # [kg m^2] as jaguar_s_type.yaml (Table 1)
a: 1.432              # [m] as jaguar_s_type.yaml (Table 1)
b: 1.472              # [m] as jaguar_s_type.yaml (Table 1)
track: 1.52           # [m] as jaguar_s_type.yaml (Table 1)
wheel_radius: 0.335   # [m] as jaguar_s_type.yaml (assumption there)
drive: rear           # as jaguar_s_type.yaml
cg_height: 0.55       # [m] as jaguar_s_type.yaml (assumption there)

tire:
  cp: 1.25e+6         # [N/m^2] test value (Table 1: 1.65e6)
  l: 0.085            # [m] test value (Table 1: 0.1)

steering:
  J_eff: 3.2          # [kg m^2] test value (Table 1: 4)
  b_eff: 70.0         # [N m s/rad] test value (Table 1: 88)
  k: 300.0            # [N m/rad] test value (Table 1: 362)
  coulomb_friction: 1.5  # [N m] test value (jaguar_s_type.yaml: 2.0)

longitudinal:
  rolling_resistance: 0.012  # [-] as jaguar_s_type.yaml
  drag_area: 0.68            # [m^2] as jaguar_s_type.yaml
  air_density: 1.2           # [kg/m^3] as jaguar_s_type.yaml
  stiffness_map:             # Table 2 K values x 0.9
    - mu: 0.175
      K: 1.62e+4     # [N] 0.9 x 1.8e4
    - mu: 0.375
      K: 5.94e+4     # [N] 0.9 x 6.6e4
    - mu: 0.925
      K: 14.4e+4     # [N] 0.9 x 16.0e4
