# The shared real track log (shared/data/stanford-20140222/log.csv) is already in
# canonical names and SI units; this map reads its extra columns too and documents it.
# It has no steering torques and no wheel speeds: tire identification only.
channels:
  t:      {source: t, unit: s}
  vx:     {source: vx, unit: m/s}
  ax:     {source: ax, unit: m/s^2}
  ay:     {source: ay, unit: m/s^2}
  r:      {source: r, unit: rad/s}
  delta:  {source: delta, unit: rad}
  vy_ref: {source: vy_ref, unit: m/s}
  r_dot:  {source: r_dot, unit: rad/s^2}
