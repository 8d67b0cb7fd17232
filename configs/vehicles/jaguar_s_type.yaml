# Test vehicle of Ahn, Peng & Tseng (2012): rear-wheel-drive Jaguar S-type on
# Pirelli 255/50R17 tires.  Sources: Table 1 (model parameters), Table 2 (K-mu map);
# every value the paper does not give is marked "assumption" with its reasoning.
# SI units throughout; keys and bounds: docs/configs.md.
#
# Note (YAML 1.1): write exponents with a dot and a signed exponent (1.65e+6);
# PyYAML reads 1.65e6 as a string, which the loader rejects.

name: Jaguar S-type (Ahn, Peng & Tseng 2012)
mass: 2050.0          # [kg] m, Table 1
yaw_inertia: 3344.0   # [kg m^2] Iz, Table 1
a: 1.432              # [m] CG to front axle, Table 1
b: 1.472              # [m] CG to rear axle, Table 1 (wheelbase a + b = 2.904 m)
track: 1.52           # [m] w, Table 1
wheel_radius: 0.335   # [m] assumption: 255/50R17 unloaded radius
                      #     17 * 0.0254 / 2 + 0.255 * 0.5 = 0.3434 m; effective rolling
                      #     radius about 2.5 % smaller under load -> 0.335 m
drive: rear           # Sec. 5.1 ("rear-wheel-drive Jaguar S-type"), Eqs. (27)-(33)
cg_height: 0.55       # [m] assumption: typical for a mid-size sedan (not used by the
                      #     paper's observer, which ignores load transfer)

tire:                 # brush tire, Eq. (4)
  cp: 1.65e+6         # [N/m^2] tread stiffness per unit length, Table 1
  l: 0.1              # [m] half contact-patch length, Table 1

steering:             # steering system referred to the kingpin axis, Eq. (5)
  J_eff: 4.0          # [kg m^2] effective rotational inertia, Table 1
  b_eff: 88.0         # [N m s/rad] effective damping coefficient, Table 1
  k: 362.0            # [N m/rad] jack-up moment coefficient, Table 1
  coulomb_friction: 2.0  # [N m] tau_f, assumption: the paper says tau_f "can be
                         #     predetermined from a Coulomb friction model" but gives no
                         #     value; 2 N m at the kingpin is small next to the front-axle
                         #     aligning moment (peak 2 x 27/256 mu Fz l = 108 N m at mu = 1)

longitudinal:         # Eqs. (27)-(33)
  rolling_resistance: 0.012  # [-] f_r, assumption: passenger-car tire on dry pavement
  drag_area: 0.68            # [m^2] Cd A, assumption: Cd 0.31 x frontal area 2.2 m^2
  air_density: 1.2           # [kg/m^3] rho, assumption: sea level, about 20 degC
  stiffness_map:             # Table 2: K(mu), longitudinal slip stiffness of one tire
                             # [N per unit slip]; mu = midpoint of the reported range
    - mu: 0.175      # ice: Table 2 gives mu 0.15~0.2 (printed "0.15~2", a typo)
      K: 1.8e+4      # [N] Table 2
    - mu: 0.375      # snow: Table 2 gives mu 0.35~0.4
      K: 6.6e+4      # [N] Table 2
    - mu: 0.925      # concrete: Table 2 gives mu 0.85~1.0
      K: 16.0e+4     # [N] Table 2
