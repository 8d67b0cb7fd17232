"""Closed-loop verification of the designed gains (design/simulate.py, Eqs. 19, 21).

DESIGNED are the gains `frictionlab design --vehicle jaguar_s_type` writes with
configs/design/default.yaml (copied here so the test stays fast; rerun the design and
update them if the default config changes).
"""

from __future__ import annotations

import numpy as np
import pytest

from frictionlab.config import load_vehicle
from frictionlab.design.observer import build_observer
from frictionlab.design.simulate import settling_time, simulate_observer
from frictionlab.models.functions import parameter_vector

DESIGNED = np.array([30.838554820473117, 5.33585168413736e-09, 4.451792731826915e-06,
                     1.0448767250378753e-07, 0.0007101799125376929])
PAPER = np.array([52.4, 2.5e-9, 2.8e-6, 1.8e-8, 1.9e-4])
STEER = {0.9: 0.08, 0.4: 0.06}  # rad: peak a_y 5.1 and 3.2 m/s^2 (0.57 g, 0.8 g)
TOL = 0.05  # |mu_hat - mu| band
T_MAX = 5.0  # s, the paper's worst delay


@pytest.mark.parametrize("mu", [0.9, 0.4])
def test_designed_gains_settle_within_5s(mu, capsys):
    veh = load_vehicle()
    p = parameter_vector(veh)
    obs = build_observer("plain")
    times = {}
    for name, g in (("designed", DESIGNED), ("paper", PAPER)):
        r = simulate_observer(obs, p, g, mu=mu, duration=8.0, steer_amplitude=STEER[mu])
        assert np.max(np.abs(r.alpha_f)) < veh.slip_angle_at_saturation(mu)
        times[name] = settling_time(r.t, r.mu_hat, r.mu, TOL)
    with capsys.disabled():
        print(f"\nmu 0.5 -> {mu}: settling designed {times['designed']:.2f} s, "
              f"Eq. 22 {times['paper']:.2f} s")
    assert times["designed"] < T_MAX


@pytest.mark.slow
def test_step_09_to_04_reports_settling(capsys):
    """Step 0.9 -> 0.4 at t = 10 s, a zero crossing of the 0.5 Hz sine (report only)."""
    p = parameter_vector(load_vehicle())
    obs = build_observer("plain")
    dt = 1e-3
    t = dt * np.arange(int(16.0 / dt))
    mu = np.where(t < 10.0, 0.9, 0.4)
    times = {}
    for name, g in (("designed", DESIGNED), ("paper", PAPER)):
        r = simulate_observer(obs, p, g, mu=mu, duration=16.0, steer_amplitude=0.06, dt=dt)
        times[name] = settling_time(r.t, r.mu_hat, r.mu, TOL, t_start=10.0)
    with capsys.disabled():
        print(f"\nstep 0.9 -> 0.4: settling designed {times['designed']:.2f} s, "
              f"Eq. 22 {times['paper']:.2f} s")
    assert times["designed"] < T_MAX
