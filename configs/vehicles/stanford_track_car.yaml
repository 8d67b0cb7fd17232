# The instrumented track car of shared/data/stanford-20140222/log.csv (record
# 20140222_01_01_03_250lm, MBDS/sideslip-angle-vehicle-estimation, Leanza, Reina,
# Blanco-Claraco 2021).  Data from that repository's source code: m, lf (a), lr (b),
# track, and Jz estimated there as m/12 (1.7^2 + 4.09^2).  Every other value is an
# ASSUMPTION (marked), used only as an initial guess or left unidentified: the log has no
# steering torques and no wheel speeds, so only cp*l^2 and mu can be identified from it
# (frictionlab identify ... --only tire --config track; docs/identification.md).
#
# Note (YAML 1.1): write exponents with a dot and a signed exponent (1.75e+6).

name: Stanford track car (MBDS log 20140222)
mass: 982.0           # [kg] source repository
yaw_inertia: 1606.0   # [kg m^2] source repository: m/12 (1.7^2 + 4.09^2)
a: 1.33               # [m] CG to front axle (lf), source repository
b: 1.07               # [m] CG to rear axle (lr), source repository
track: 1.35           # [m] source repository
wheel_radius: 0.31    # [m] assumption: a small sports car tire; unused (no wheel speeds)
drive: rear           # assumption: not stated by the source; unused (no wheel speeds)
cg_height: 0.4        # [m] assumption: low sports car (load transfer of the tire fit)

tire:                 # brush tire, Eq. (4): initial guesses
  cp: 1.75e+6         # [N/m^2] assumption: the source's Kalman filter uses Cf = 0.7e5 N/rad
                      #     per axle, i.e. 2 cp l^2 = 35 kN/rad per tire, with l = 0.1 m
  l: 0.1              # [m] assumption (as Table 1); not identifiable from this log

steering:             # not identifiable from this log (no tau_s, tau_m): Table 1 values
  J_eff: 4.0          # [kg m^2] assumption (jaguar_s_type.yaml, Table 1)
  b_eff: 88.0         # [N m s/rad] assumption (jaguar_s_type.yaml, Table 1)
  k: 362.0            # [N m/rad] assumption (jaguar_s_type.yaml, Table 1)
  coulomb_friction: 2.0  # [N m] assumption (jaguar_s_type.yaml)

longitudinal:         # not identifiable from this log (no wheel speeds): assumptions
  rolling_resistance: 0.012  # [-] assumption (jaguar_s_type.yaml)
  drag_area: 0.6             # [m^2] assumption: small car, Cd 0.35 x 1.7 m^2
  air_density: 1.2           # [kg/m^3] assumption: sea level, about 20 degC
  stiffness_map:             # assumption: Table 2 of the paper (jaguar_s_type.yaml)
    - mu: 0.175
      K: 1.8e+4      # [N]
    - mu: 0.375
      K: 6.6e+4      # [N]
    - mu: 0.925
      K: 16.0e+4     # [N]
