"""Shared simulations for the identification tests (no tests here; cached per session).

The packaged ``steady_state`` scenario spins the ``test_truth`` car out at 0.85 mu g
(its tires are softer than Table 1), so the tire tests use the same maneuver with the
levels capped at 0.8 mu g (14 m/s) and 0.65 mu g (22 m/s).
"""

from __future__ import annotations

from dataclasses import replace
from functools import cache

from frictionlab.config import load_vehicle
from frictionlab.logs import Log
from frictionlab.models.parameters import GRAVITY
from frictionlab.simulator import profiles as pf
from frictionlab.simulator.api import load_simulator_settings, simulate
from frictionlab.simulator.engine import simulate_scenario
from frictionlab.simulator.scenarios import (
    SURFACE_MU,
    Scenario,
    steer_for_lateral_acceleration,
)

TRUTH = "test_truth"
BASE = "jaguar_s_type"


def steady_state_scenario(veh, levels14=(0.3, 0.5, 0.65, 0.8), levels22=(0.3, 0.5, 0.65),
                          hold=3.0):
    """The packaged steady-state maneuver with configurable levels (fraction of mu g)."""
    mu = SURFACE_MU["concrete"]
    ramp, settle = 1.0, 4.0
    times, deltas, vt, vv = [0.0], [0.0], [0.0], [14.0]
    t = settle
    for v, levels in ((14.0, levels14), (22.0, levels22)):
        vt += [t - 1.0]
        vv += [v]
        times.append(t)
        deltas.append(0.0)
        for sign in (1.0, -1.0):
            for lev in levels:
                d = steer_for_lateral_acceleration(veh, mu, v, sign * lev * mu * GRAVITY)
                times += [t + ramp, t + ramp + hold]
                deltas += [d, d]
                t += ramp + hold
            times.append(t + ramp)
            deltas.append(0.0)
            t += ramp
        vt.append(t)
        vv.append(v)
        t += settle
    return Scenario("steady_state_test", "steady-state cornering (test levels)", t, 14.0,
                    (0.0,), (mu,), steer=lambda tt: pf.piecewise_linear(tt, times, deltas),
                    speed_target=lambda tt: pf.piecewise_linear(tt, vt, vv))


@cache
def truth_log(scenario: str, seed: int = 1) -> Log:
    """A simulated log of the ``test_truth`` vehicle (default sensor noise)."""
    veh = load_vehicle(TRUTH)
    settings = load_simulator_settings()
    settings = replace(settings, sensors=replace(settings.sensors, seed=seed))
    if scenario == "steady_state_test":
        res = simulate_scenario(veh, steady_state_scenario(veh), settings)
    else:
        res = simulate(veh, scenario, settings)
    return Log.from_columns(dict(res.log))
