"""Named maneuver scenarios of the simulator.

A scenario is pure data plus symbolic profiles: the driver's intended road-wheel
angle ``delta_ref(t)``, the speed target, optional wheel-slip target and coasting
mask, and the friction patches along the path.  Scenario builders receive the
vehicle so that steer amplitudes are set for a wanted lateral acceleration
(:func:`steer_for_lateral_acceleration`), as a test driver would.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from frictionlab.models.functions import brush_pure_slip_function
from frictionlab.models.parameters import GRAVITY, VehicleParameters
from frictionlab.simulator import profiles as pf

SURFACE_MU = {"concrete": 0.925, "snow": 0.375, "ice": 0.175}
"""Friction of the test surfaces: middle of the Table 2 ranges."""

SLALOM_AY = 0.85
"""Steady-state lateral acceleration [mu g] whose steer amplitude the slalom uses: at
0.4 Hz the car responds with about 0.45-0.55 mu g peaks (the yaw response attenuates)."""

Profile = Callable[[ca.SX], ca.SX]


@dataclass(frozen=True)
class Scenario:
    """One maneuver.

    Attributes
    ----------
    name, description : identification and one-line summary
    duration : simulated time [s]
    v0 : initial speed [m/s]
    patch_starts, patch_mus : friction ``patch_mus[i]`` from path distance
        ``patch_starts[i]`` [m] on (``patch_starts[0] == 0``)
    steer : ``t -> delta_ref`` [rad], driver's intended road-wheel angle
    speed_target : ``t -> v`` [m/s]
    coast : ``t -> mask`` in [0, 1]; 1 means no drive or brake torque
    slip_target : ``t -> kappa`` [-] of the driven wheels; where > 0 a wheel-slip
        controller replaces the speed controller (wheel-spin tests)
    grade : ``t -> grade`` [rad], + uphill
    """

    name: str
    description: str
    duration: float
    v0: float
    patch_starts: tuple[float, ...]
    patch_mus: tuple[float, ...]
    steer: Profile
    speed_target: Profile
    coast: Profile | None = None
    slip_target: Profile | None = None
    grade: Profile | None = None


def steer_for_lateral_acceleration(veh: VehicleParameters, mu: float, vx: float,
                                   ay: float) -> float:
    """Steady-state road-wheel angle [rad] of the bicycle model for a lateral acceleration.

    Solves Eqs. 1-2 at ``d/dt = 0`` with pure-slip Brush tires (Eq. 4): the axle
    forces ``Fyf = m ay b/L``, ``Fyr = m ay a/L`` are inverted for the slip
    angles, then ``delta = alpha_r + L r / vx - alpha_f``.  The requested
    ``|ay|`` is capped at 95 % of the axle limits.
    """
    f = brush_pure_slip_function()
    L = veh.wheelbase  # noqa: N806
    cp, l = veh.tire.cp, veh.tire.l  # noqa: E741

    def invert(force_per_tire: float, Fz: float) -> float:  # noqa: N803
        target = min(abs(force_per_tire), 0.95 * mu * Fz)
        alpha_sl = veh.slip_angle_at_saturation(mu, "front" if Fz == veh.Fz_front else "rear")
        if target == 0.0:
            return 0.0
        alpha = brentq(lambda al: float(f(-al, mu, Fz, cp, l)[0]) - target, 0.0, alpha_sl)
        return -np.sign(force_per_tire) * alpha

    Fyf = veh.mass * ay * veh.b / L  # noqa: N806
    Fyr = veh.mass * ay * veh.a / L  # noqa: N806
    alpha_f = invert(Fyf / 2.0, veh.Fz_front)
    alpha_r = invert(Fyr / 2.0, veh.Fz_rear)
    r = ay / vx
    return float(alpha_r + L * r / vx - alpha_f)


def _steady_state(veh: VehicleParameters) -> Scenario:
    mu = SURFACE_MU["concrete"]
    speeds = (14.0, 22.0)
    # Near the limit the RWD car spins (no stability control), the more so with soft
    # tires: stop at 0.8 mu g at 14 m/s and 0.65 mu g at 22 m/s.
    levels_at = {14.0: (0.15, 0.3, 0.45, 0.6, 0.7, 0.8), 22.0: (0.1, 0.2, 0.3, 0.4, 0.5, 0.65)}
    hold, ramp, settle = 3.0, 1.0, 6.0
    times, deltas = [0.0], [0.0]
    vt, vv = [0.0], [speeds[0]]
    t = settle
    for v in speeds:
        vt += [t - 1.0]
        vv += [v]
        times.append(t)
        deltas.append(0.0)
        for sign in (1.0, -1.0):
            for lev in levels_at[v]:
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
    duration = t
    return Scenario(
        "steady_state",
        "steady-state cornering: held steer steps up to 0.8 mu g (14 m/s) and 0.65 mu g "
        "(22 m/s), both directions, on concrete (tire identification)",
        duration, speeds[0], (0.0,), (mu,),
        steer=lambda tt: pf.piecewise_linear(tt, times, deltas),
        speed_target=lambda tt: pf.piecewise_linear(tt, vt, vv))


def _steering_transient(veh: VehicleParameters) -> Scenario:
    mu = SURFACE_MU["concrete"]
    amp = steer_for_lateral_acceleration(veh, mu, 15.0, 2.5)
    return Scenario(
        "steering_transient",
        "fast steering: chirp 0.1-3 Hz then random multisine 0.2-4 Hz at 15 m/s "
        "(steering identification)",
        46.0, 15.0, (0.0,), (mu,),
        steer=lambda t: (pf.chirp(t, 1.0, 24.0, 0.1, 3.0, amp)
                         + pf.multisine(t, 25.0, 45.0, (0.2, 0.45, 0.9, 1.6, 2.5, 3.3, 4.0),
                                        amp, seed=7)),
        speed_target=lambda t: 15.0 + 0.0 * t)


def _straight_accel(veh: VehicleParameters, surface: str) -> Scenario:
    mu = SURFACE_MU[surface]
    K = np.interp(mu, [p.mu for p in veh.longitudinal.stiffness_map],  # noqa: N806
                  [p.K for p in veh.longitudinal.stiffness_map])
    # Keep the driven-wheel slip near 1 % (linear region of Eq. 29, < 2 %).
    accel = min(1.5, 0.01 * 2.0 * K / veh.mass)
    v0 = 8.0
    t_knots, v_knots = [0.0, 3.0], [v0, v0]
    t, v = 3.0, v0
    for _ in range(3):
        t_knots += [t + 6.0, t + 9.0]
        v += 6.0 * accel
        v_knots += [v, v]
        t += 9.0
    coast_start = t
    t_end = t + 8.0
    return Scenario(
        f"straight_accel_{surface}",
        f"straight-line gentle acceleration on {surface} (mu {mu}), driven-wheel slip "
        "about 1 %, then a lift-off coast (longitudinal stiffness)",
        t_end, v0, (0.0,), (mu,),
        steer=lambda tt: 0.0 * tt,
        speed_target=lambda tt: pf.piecewise_linear(tt, t_knots, v_knots),
        coast=lambda tt: pf.smooth_step(tt, coast_start, 0.2))


def _wheel_spin(veh: VehicleParameters) -> Scenario:
    mu = SURFACE_MU["ice"]
    pulses = ((3.0, 6.0, 0.4), (9.0, 12.0, 0.7), (15.0, 18.0, 1.0))

    def slip(t):
        out = 0.0 * t
        for t0, t1, k in pulses:
            out = out + k * (pf.smooth_step(t, t0, 0.1) - pf.smooth_step(t, t1, 0.1))
        return out

    return Scenario(
        "wheel_spin",
        "wheel spin on ice: driven-wheel slip held at 0.4, 0.7 and 1.0 in 3 s bursts "
        "(saturated longitudinal force, Eq. 33)",
        21.0, 6.0, (0.0,), (mu,),
        steer=lambda t: 0.0 * t,
        speed_target=lambda t: 6.0 + 0.0 * t,
        slip_target=slip)


def _coast_down(veh: VehicleParameters) -> Scenario:
    return Scenario(
        "coast_down",
        "coast-down from 32 m/s on concrete, no torque (rolling resistance and drag)",
        60.0, 32.0, (0.0,), (SURFACE_MU["concrete"],),
        steer=lambda t: 0.0 * t,
        speed_target=lambda t: 32.0 + 0.0 * t,
        coast=lambda t: 1.0 + 0.0 * t)


def _patch_distances(change_times, t_knots, v_knots):
    """Path distance at each planned surface-change time from the speed plan [m]."""
    tt = np.linspace(0.0, max(change_times) + 1.0, 20001)
    vv = np.interp(tt, t_knots, v_knots)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (vv[1:] + vv[:-1]) * np.diff(tt))])
    return tuple(float(np.interp(tc, tt, s)) for tc in change_times)


def _daily_driving(veh: VehicleParameters) -> Scenario:
    surfaces = ("concrete", "ice", "snow", "concrete")
    mus = tuple(SURFACE_MU[s] for s in surfaces)
    patch_len = 18.0
    t_knots, v_knots, lanes, coast_windows = [0.0], [16.0], [], []
    v = 16.0
    for i in range(len(surfaces)):
        t0 = i * patch_len
        # a mild throttle pulse just after the surface change, then two slight lane
        # changes and a lift-off coast before the next surface
        accel = 0.6 if surfaces[i] != "ice" else 0.15
        t_knots += [t0 + 0.5, t0 + 3.5]
        v_knots += [v, v + 3.0 * accel]
        v += 3.0 * accel
        lanes.append((t0 + 4.5, 4.0))
        lanes.append((t0 + 10.0, 4.0))
        coast_windows.append((t0 + 15.0, t0 + 17.0))
        t_knots.append(t0 + 15.0)
        v_knots.append(v)
    duration = patch_len * len(surfaces)
    starts = (0.0,) + _patch_distances([patch_len * i for i in range(1, len(surfaces))],
                                       t_knots, v_knots)
    amp = steer_for_lateral_acceleration(veh, SURFACE_MU["concrete"], 17.0, 1.2)

    def steer(t):
        return sum(pf.lane_change(t, t0, d, amp) for t0, d in lanes)

    def coast(t):
        return sum(pf.smooth_step(t, a, 0.2) - pf.smooth_step(t, b, 0.2)
                   for a, b in coast_windows)

    return Scenario(
        "daily_driving",
        "slight lane changes and mild throttle at 16-20 m/s across concrete -> ice -> snow "
        "-> concrete",
        duration, 16.0, starts, mus, steer=steer,
        speed_target=lambda t: pf.piecewise_linear(t, t_knots, v_knots), coast=coast)


def _lateral_excitation(veh: VehicleParameters) -> Scenario:
    surfaces = ("concrete", "snow", "ice", "concrete")
    mus = tuple(SURFACE_MU[s] for s in surfaces)
    patch_len, v = 15.0, 18.0
    starts = tuple(v * patch_len * i for i in range(len(surfaces)))
    # The driver adapts the slalom amplitude to the surface about 1.5 s after a change.
    amps = [steer_for_lateral_acceleration(veh, mu, v, SLALOM_AY * mu * GRAVITY) for mu in mus]
    a_t, a_v = [0.0], [amps[0]]
    for i in range(1, len(surfaces)):
        a_t += [patch_len * i + 0.5, patch_len * i + 2.0]
        a_v += [amps[i - 1], amps[i]]
    duration = patch_len * len(surfaces)
    return Scenario(
        "lateral_excitation",
        "slalom (0.4 Hz, about 0.5 mu g) at 18 m/s across concrete -> snow -> ice -> concrete",
        duration, v, starts, mus,
        steer=lambda t: pf.piecewise_linear(t, a_t, a_v) * pf.smooth_step(t, 1.0, 0.3)
        * ca.sin(2.0 * np.pi * 0.4 * (t - 1.0)),
        speed_target=lambda t: v + 0.0 * t)


def _combined(veh: VehicleParameters) -> Scenario:
    radius = 80.0
    t_knots = [0.0, 3.0, 11.0, 13.0, 17.0, 18.0, 25.0, 28.0]
    v_knots = [10.0, 10.0, 18.0, 18.0, 10.0, 10.0, 12.8, 12.8]
    change = 17.0
    starts = (0.0,) + _patch_distances([change], t_knots, v_knots)
    mus = (SURFACE_MU["concrete"], SURFACE_MU["snow"])
    # The driver holds the radius: steady-state steer for v^2/R at the planned speed.
    tt = np.arange(0.0, 28.01, 0.5)
    vv = np.interp(tt, t_knots, v_knots)
    dd = [steer_for_lateral_acceleration(veh, mus[0] if ti < change else mus[1], v, v**2 / radius)
          for ti, v in zip(tt, vv, strict=True)]
    return Scenario(
        "combined",
        "accelerating in an 80 m turn: concrete (up to 0.45 mu g lateral, 1 m/s^2), then snow",
        28.0, 10.0, starts, mus,
        steer=lambda t: pf.piecewise_linear(t, list(tt), dd) * pf.smooth_step(t, 1.0, 0.3),
        speed_target=lambda t: pf.piecewise_linear(t, t_knots, v_knots))


def _turn_throttle_brake(veh: VehicleParameters) -> Scenario:
    # ISO 7975 / ISO 9816-style: a held radius with throttle and brake phases, so that the
    # longitudinal load transfer moves both front loads together (the steady-state log
    # moves left and right against each other); left turn, then right turn
    mu = SURFACE_MU["concrete"]
    radius = 60.0
    cycle_t = [4.0, 8.0, 11.0, 14.0, 17.0]
    cycle_v = [11.0, 16.5, 16.5, 11.0, 11.0]
    t_knots, v_knots = [0.0], [11.0]
    for k in range(2):
        t_knots += [k * 17.0 + t for t in cycle_t]
        v_knots += cycle_v
    tt = np.arange(0.0, 34.01, 0.5)
    vv = np.interp(tt, t_knots, v_knots)
    sign = np.where(tt < 17.0, 1.0, -1.0)
    dd = [sg * steer_for_lateral_acceleration(veh, mu, v, v**2 / radius)
          for sg, v in zip(sign, vv, strict=True)]
    return Scenario(
        "turn_throttle_brake",
        "a held 60 m turn on concrete with throttle (11 -> 16.5 m/s) and brake phases, "
        "left then right (load sensitivity of the lateral tire)",
        34.0, 11.0, (0.0,), (mu,),
        steer=lambda t: pf.piecewise_linear(t, list(tt), dd) * pf.smooth_step(t, 1.0, 0.3),
        speed_target=lambda t: pf.piecewise_linear(t, t_knots, v_knots))


_BUILDERS: dict[str, Callable[[VehicleParameters], Scenario]] = {
    "steady_state": _steady_state,
    "steering_transient": _steering_transient,
    "straight_accel_concrete": lambda veh: _straight_accel(veh, "concrete"),
    "straight_accel_snow": lambda veh: _straight_accel(veh, "snow"),
    "straight_accel_ice": lambda veh: _straight_accel(veh, "ice"),
    "wheel_spin": _wheel_spin,
    "coast_down": _coast_down,
    "daily_driving": _daily_driving,
    "lateral_excitation": _lateral_excitation,
    "combined": _combined,
    "turn_throttle_brake": _turn_throttle_brake,
}

_DESCRIPTIONS = {
    "steady_state": "steady-state cornering steps up to 0.8 mu g at 14 and 22 m/s (tire id)",
    "steering_transient": "chirp + multisine steering rich in delta_dot, delta_ddot (steering id)",
    "straight_accel_concrete": "gentle straight acceleration on concrete, slip ~1 % (K id)",
    "straight_accel_snow": "gentle straight acceleration on snow, slip ~1 % (K id)",
    "straight_accel_ice": "gentle straight acceleration on ice, slip ~1 % (K id)",
    "wheel_spin": "driven-wheel slip 0.4-1.0 on ice (large-slip estimator)",
    "coast_down": "coast-down from 32 m/s (rolling resistance, drag)",
    "daily_driving": "lane changes + mild throttle, concrete -> ice -> snow -> concrete",
    "lateral_excitation": "slalom at 0.5 mu g, concrete -> snow -> ice -> concrete",
    "combined": "accelerating in a turn, concrete -> snow",
    "turn_throttle_brake": "held 60 m turn with throttle and brake phases (lateral tire "
                           "load sensitivity id)",
}


def scenario_names() -> tuple[str, ...]:
    """Names of all scenarios, in a stable order."""
    return tuple(_BUILDERS)


def scenario_descriptions() -> dict[str, str]:
    """One-line description per scenario name (for ``frictionlab simulate --list``)."""
    return dict(_DESCRIPTIONS)


def build_scenario(name: str, veh: VehicleParameters) -> Scenario:
    """Build the scenario ``name`` for a vehicle.

    Raises
    ------
    KeyError
        If the name is unknown; the message lists the known names.
    """
    try:
        builder = _BUILDERS[name]
    except KeyError:
        raise KeyError(f"unknown scenario {name!r}; known: {', '.join(_BUILDERS)}") from None
    return builder(veh)
