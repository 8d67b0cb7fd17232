# Example channel map: a logger's vendor channels -> frictionlab's canonical columns.
# canonical value = convert(raw, unit -> SI) * scale + offset   (scale 1, offset 0 by default)
# Units: s ms us | m/s km/h kph mph | m/s^2 m/s2 g | rad deg mrad | rad/s deg/s rpm |
#        rad/s^2 deg/s^2 | N*m Nm "N m" N.m kN*m | - 1 %        (docs/real-logs.md)
channels:                     # canonical name -> source channel
  t:     {source: Time, unit: s}              # CSV/Parquet only; MDF uses each group's master
  vx:    {source: VehSpd, unit: km/h}
  ax:    {source: AccLong, unit: g}
  ay:    {source: AccLat, unit: g}
  r:     {source: YawRate, unit: deg/s}
  delta: {source: SteerWhlAng, unit: deg, scale: 0.0625}   # 16:1 steering ratio
  delta_dot: {source: SteerWhlRate, unit: deg/s, steering_ratio: 16}
  tau_s: {source: TqDrv, unit: N*m}
  tau_m: {source: TqEps, unit: N*m}
  omega_fl: {source: WhlSpdFL, unit: rpm}
  omega_fr: {source: WhlSpdFR, unit: rpm}
  omega_rl: {source: WhlSpdRL, unit: rpm}
  omega_rr: {source: WhlSpdRR, unit: rpm}
rate: 100                     # Hz, the common time base
max_bridge: 0.1               # s, longest run of missing samples bridged by interpolation
