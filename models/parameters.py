"""Physical parameter records shared by all stages (pure data, SI units).

The YAML loader in :mod:`frictionlab.config` builds these frozen dataclasses and
validates them against the field metadata declared here (unit, bounds, choices),
so that the stages depend only on this module and never on the configuration
layer above them.

Metadata keys understood by the loader:

``unit``
    SI unit, for messages and documentation.
``gt`` / ``ge`` / ``lt`` / ``le``
    Strict / non-strict bounds of a numeric value.
``choices``
    Allowed values of a string.
``doc``
    One-line meaning, used in ``docs/configs.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

GRAVITY = 9.81
"""Standard gravity [m/s^2] used by every model."""


def quantity(unit: str, doc: str, **bounds: float) -> Any:
    """A dataclass field of a physical quantity: its unit, meaning and bounds as metadata
    (validated by :func:`frictionlab.config.load_dataclass`)."""
    return field(metadata={"unit": unit, "doc": doc, **bounds})


_num = quantity


@dataclass(frozen=True)
class TireParameters:
    """Brush tire parameters (Eq. 4, Table 1)."""

    cp: float = _num("N/m^2", "tread stiffness per unit length (Eq. 4)", ge=1e3, le=1e9)
    l: float = _num("m", "half contact-patch length (Eq. 4)", ge=1e-3, lt=1.0)  # noqa: E741

    @property
    def cornering_stiffness(self) -> float:
        """Pure-slip cornering stiffness of one tire, ``2 cp l^2`` [N/rad] (Eq. 4)."""
        return 2.0 * self.cp * self.l**2


@dataclass(frozen=True)
class SteeringParameters:
    """Steering system referred to the kingpin axis (Eq. 5, Table 1)."""

    J_eff: float = _num("kg m^2", "effective rotational inertia (Eq. 5)", ge=1e-3, le=1e3)
    b_eff: float = _num("N m s/rad", "effective viscous damping (Eq. 5)", ge=0.0, le=1e5)
    k: float = _num("N m/rad", "jack-up moment coefficient (Eq. 5)", ge=0.0, le=1e6)
    coulomb_friction: float = _num("N m", "Coulomb friction torque tau_f (Eq. 5)", ge=0.0,
                                   le=1e4)


@dataclass(frozen=True)
class StiffnessPoint:
    """One entry of the longitudinal stiffness-friction map (Table 2)."""

    mu: float = _num("-", "road friction coefficient of the surface", ge=0.01, le=2.0)
    K: float = _num("N", "longitudinal slip stiffness of one tire (Eq. 29)", ge=1e2, le=1e8)


@dataclass(frozen=True)
class LongitudinalParameters:
    """Longitudinal resistances and the K(mu) map (Eqs. 27-30, Table 2)."""

    rolling_resistance: float = _num("-", "rolling resistance coefficient f_r (R = f_r Fz)",
                                     ge=0.0, lt=0.2)
    drag_area: float = _num("m^2", "aerodynamic drag area Cd A (Eq. 28)", ge=0.0, lt=20.0)
    air_density: float = _num("kg/m^3", "air density rho (Eq. 28)", gt=0.0, lt=5.0)
    stiffness_map: tuple[StiffnessPoint, ...] = field(
        metadata={"doc": "K(mu) map, strictly increasing in mu (Table 2)", "min_items": 1})
    stiffness_curve: str = field(default="brush", metadata={
        "doc": "tire family through which the map's K gives Fx(kappa): 'brush' (Eq. 34, "
               "C_kappa = K at every load) or 'magic_formula' (similarity curve, slip "
               "stiffness proportional to the load); chosen by identify",
        "choices": ("brush", "magic_formula")})

    def drag_force(self, vx: float) -> float:
        """Aerodynamic drag ``rho Cd A vx^2 / 2`` [N] (Eq. 28)."""
        return 0.5 * self.air_density * self.drag_area * vx * abs(vx)


LATERAL_TIRE_FAMILIES = ("similarity",)
"""Lateral tire families beside the Brush (:mod:`frictionlab.models.lateral_tire`)."""


@dataclass(frozen=True)
class LateralTireParameters:
    """Optional lateral tire of the EKF steps: per-axle stiffness and curve shape (the
    force-only EKF; the Eq. 5 EKF too when it has a trail)
    (:mod:`frictionlab.models.lateral_tire`; the Brush ``tire`` stays for everything else)."""

    family: str = field(metadata={"doc": "lateral tire family: 'similarity' (mu-scaled "
                                         "Magic-Formula similarity curve)",
                                  "choices": LATERAL_TIRE_FAMILIES})
    C_alpha_front: float = _num("N/rad", "cornering stiffness of one front tire",  # noqa: N815
                                ge=1e3, le=1e7)
    C_alpha_rear: float = _num("N/rad", "cornering stiffness of one rear tire",  # noqa: N815
                               ge=1e3, le=1e7)
    shape_C: float = _num("-", "Magic-Formula shape factor C (peak, then falls to "  # noqa: N815
                          "sin(C pi/2))", gt=1.0, lt=2.0)
    curvature_E: float = _num("-", "Magic-Formula curvature factor E", ge=-10.0,  # noqa: N815
                              lt=1.0)
    trail_front: float | None = field(default=None, metadata={
        "unit": "m", "doc": "optional: pneumatic trail of one front tire at zero slip t0 "
        "(Mz = -t Fy); absent: no aligning moment, the Eq. 5 estimators keep the Brush",
        "gt": 0.0, "le": 0.5})
    trail_shape_C: float | None = field(default=None, metadata={  # noqa: N815
        "unit": "-", "doc": "trail shape factor Ct of t = t0 cos(Ct atan(Bt u)), its zero at "
        "the force peak; needed with trail_front", "gt": 1.0, "lt": 2.0})
    stiffness_load_exponent: float | None = field(default=None, metadata={
        "unit": "-", "doc": "optional: load exponent p of the cornering stiffness, C_alpha(Fz) "
        "= C_alpha (Fz / Fz_axle)^p with Fz_axle the static wheel load of its axle (a real "
        "tire's stiffness grows less than its load: Magic Formula pKy1 sin(2 atan(Fz / "
        "(pKy2 Fz0))) has p about 0.6 at Fz0); absent: C_alpha independent of the load",
        "ge": -1.0, "le": 2.0})
    trail_load_exponent: float | None = field(default=None, metadata={
        "unit": "-", "doc": "optional: load exponent q of the trail at zero slip, "
        "t0(Fz) = trail_front (Fz / Fz_front)^q with Fz_front the static front wheel load "
        "(contact length grows with load; Magic Formula: Dt proportional to Fz, q = 1); "
        "absent: t0 independent of the load (q = 0); needs trail_front", "ge": -1.0,
        "le": 3.0})
    stiffness_mu_exponent: float | None = field(default=None, metadata={
        "unit": "-", "doc": "optional: friction exponent n of the cornering stiffness, "
        "C_alpha(mu) = C_alpha (mu / stiffness_mu_fit)^n (the Magic-Formula lambda_mu^n law); "
        "absent: C_alpha independent of mu", "ge": 0.0, "le": 2.0})
    stiffness_mu_fit: float | None = field(default=None, metadata={
        "unit": "-", "doc": "mu at which C_alpha_front and C_alpha_rear were identified; "
        "needed with stiffness_mu_exponent", "gt": 0.0, "le": 2.0})

    def cross_field_problems(self) -> list[tuple[str, str]]:
        """The trail needs both of its keys, and so does the friction-scaled stiffness."""
        problems: list[tuple[str, str]] = []
        for a, b, what in (("trail_front", "trail_shape_C", "the trail"),
                           ("stiffness_mu_exponent", "stiffness_mu_fit",
                            "the friction-scaled stiffness")):
            if (getattr(self, a) is None) != (getattr(self, b) is None):
                given, other = (a, b) if getattr(self, a) is not None else (b, a)
                problems.append((other, f"missing key: {given} is given, {what} needs both"))
        if self.trail_load_exponent is not None and self.trail_front is None:
            problems.append(("trail_front", "missing key: trail_load_exponent is given, it "
                                            "scales the trail"))
        return problems

    @property
    def has_trail(self) -> bool:
        """Whether the tire has an aligning-moment (pneumatic-trail) model."""
        return self.trail_front is not None and self.trail_shape_C is not None


@dataclass(frozen=True)
class VehicleParameters:
    """A whole vehicle file (pinned keys of ``configs/vehicles/*.yaml``)."""

    name: str = field(metadata={"doc": "vehicle name"})
    mass: float = _num("kg", "vehicle mass m", ge=50.0, le=1e5)
    yaw_inertia: float = _num("kg m^2", "yaw moment of inertia Iz", ge=10.0, le=1e7)
    a: float = _num("m", "CG to front axle distance", ge=0.05, le=10.0)
    b: float = _num("m", "CG to rear axle distance", ge=0.05, le=10.0)
    track: float = _num("m", "track width w (Eq. 35)", ge=0.2, le=5.0)
    wheel_radius: float = _num("m", "effective rolling radius R", ge=0.05, lt=2.0)
    drive: str = field(metadata={"doc": "driven axle", "choices": ("rear", "front", "all")})
    cg_height: float = _num("m", "CG height above ground", ge=0.0, lt=5.0)
    tire: TireParameters = field(metadata={"doc": "Brush tire (Eq. 4)"})
    steering: SteeringParameters = field(metadata={"doc": "steering system (Eq. 5)"})
    longitudinal: LongitudinalParameters = field(metadata={"doc": "longitudinal (Eqs. 27-33)"})
    lateral_tire: LateralTireParameters | None = field(default=None, metadata={
        "doc": "optional: per-axle lateral tire of the EKF steps (written by identify "
               "when it fits better than the Brush); absent: the Brush tire everywhere"})

    def cross_field_problems(self) -> list[tuple[str, str]]:
        """Checks that involve several fields, as ``(key, message)`` pairs."""
        problems: list[tuple[str, str]] = []
        if not self.a + self.b > 0:
            problems.append(("a", f"a + b = {self.a + self.b} must be > 0 (wheelbase)"))
        mus = [p.mu for p in self.longitudinal.stiffness_map]
        if any(m2 <= m1 for m1, m2 in zip(mus, mus[1:], strict=False)):
            problems.append(("longitudinal.stiffness_map",
                             f"mu values {mus} must be strictly increasing"))
        return problems

    @property
    def wheelbase(self) -> float:
        """``a + b`` [m]."""
        return self.a + self.b

    @property
    def Fz_front(self) -> float:  # noqa: N802 - paper symbol
        """Static normal load of one front tire, ``m g b / (2 (a+b))`` [N] (Sec. 1)."""
        return self.mass * GRAVITY * self.b / (2.0 * self.wheelbase)

    @property
    def Fz_rear(self) -> float:  # noqa: N802 - paper symbol
        """Static normal load of one rear tire, ``m g a / (2 (a+b))`` [N] (Sec. 1)."""
        return self.mass * GRAVITY * self.a / (2.0 * self.wheelbase)

    def slip_angle_at_saturation(self, mu: float, axle: str = "front") -> float:
        """Pure-slip saturation angle ``atan(3 mu Fz / (2 cp l^2))`` [rad] (Eq. 23)."""
        Fz = self.Fz_front if axle == "front" else self.Fz_rear
        return math.atan(3.0 * mu * Fz / self.tire.cornering_stiffness)


GAIN_MIN, GAIN_MAX = 1e-15, 1e6
"""Range of p1 and k1..k4 (the design searches 10^-15..10^6 at most, Eq. 22 spans
10^-9..10^2); ``frictionlab codegen`` also refuses gains that need more than
``frictionlab.runtime.stability.MAX_SUBSTEPS`` RK4 sub-steps."""

L1_FORMS = ("plain", "ratio", "split", "product")
"""Readings of the l1 gain of Eq. 16 (see EQUATIONS.md section 4)."""


@dataclass(frozen=True)
class ObserverGains:
    """Gain family of Eq. 16 (pinned keys of ``configs/gains/*.yaml``)."""

    p1: float = _num("-", "Lyapunov weight P = diag(p1, 1) (Eq. 16)", ge=GAIN_MIN, le=GAIN_MAX)
    k1: float = _num("-", "gain factor of l1 (Eq. 16)", ge=GAIN_MIN, le=GAIN_MAX)
    k2: float = _num("-", "gain factor of l2 (Eq. 16)", ge=GAIN_MIN, le=GAIN_MAX)
    k3: float = _num("-", "gain factor of l3 (Eq. 16)", ge=GAIN_MIN, le=GAIN_MAX)
    k4: float = _num("-", "gain factor of l4 (Eq. 16)", ge=GAIN_MIN, le=GAIN_MAX)
    l1_form: str = field(metadata={"doc": "reading of l1 in Eq. 16", "choices": L1_FORMS})
    metrics: Any = field(default=None, metadata={
        "doc": "optional: RS fractions written by `frictionlab design` (mapping str -> float)",
        "free_mapping": True})
    design: Any = field(default=None, metadata={
        "doc": "optional: design settings used (free-form provenance record)",
        "free_mapping": True})


_FLAT_FIELDS = ("mass", "yaw_inertia", "a", "b", "track", "wheel_radius", "cg_height",
                "cp", "l", "J_eff", "b_eff", "k", "coulomb_friction",
                "rolling_resistance", "drag_area", "air_density")


@dataclass(frozen=True)
class ModelParameters:
    """Flat view of the numeric vehicle parameters the symbolic models consume.

    Each attribute is a float or a CasADi symbol/expression, so the same model
    builder serves simulation (floats), identification (some attributes
    replaced by decision variables, see :meth:`with_symbols`) and code
    generation.  Units as in :class:`VehicleParameters`.
    """

    mass: Any
    yaw_inertia: Any
    a: Any
    b: Any
    track: Any
    wheel_radius: Any
    cg_height: Any
    cp: Any
    l: Any  # noqa: E741 - paper symbol
    J_eff: Any
    b_eff: Any
    k: Any
    coulomb_friction: Any
    rolling_resistance: Any
    drag_area: Any
    air_density: Any

    @classmethod
    def from_vehicle(cls, veh: VehicleParameters) -> ModelParameters:
        """Flatten a :class:`VehicleParameters` record."""
        return cls(mass=veh.mass, yaw_inertia=veh.yaw_inertia, a=veh.a, b=veh.b,
                   track=veh.track, wheel_radius=veh.wheel_radius, cg_height=veh.cg_height,
                   cp=veh.tire.cp, l=veh.tire.l, J_eff=veh.steering.J_eff,
                   b_eff=veh.steering.b_eff, k=veh.steering.k,
                   coulomb_friction=veh.steering.coulomb_friction,
                   rolling_resistance=veh.longitudinal.rolling_resistance,
                   drag_area=veh.longitudinal.drag_area,
                   air_density=veh.longitudinal.air_density)

    @staticmethod
    def names() -> tuple[str, ...]:
        """Attribute names, in a fixed order."""
        return _FLAT_FIELDS

    def with_symbols(self, names: tuple[str, ...] | list[str], sym_type: Any = None):
        """Replace the named attributes by fresh CasADi symbols.

        Returns
        -------
        (ModelParameters, casadi.SX or casadi.MX)
            The parameter view and the column vector of the new symbols, in the
            order of ``names``.
        """
        import casadi as ca

        sym_type = ca.SX if sym_type is None else sym_type
        unknown = [n for n in names if n not in _FLAT_FIELDS]
        if unknown:
            raise KeyError(f"unknown model parameter(s) {unknown}; known: {_FLAT_FIELDS}")
        symbols = [sym_type.sym(n) for n in names]
        values = {n: getattr(self, n) for n in _FLAT_FIELDS}
        values.update(dict(zip(names, symbols, strict=True)))
        return ModelParameters(**values), (ca.vertcat(*symbols) if symbols else sym_type(0, 1))

    @property
    def Fz_front(self) -> Any:  # noqa: N802
        """Static load of one front tire ``m g b / (2 (a+b))`` [N]."""
        return self.mass * GRAVITY * self.b / (2.0 * (self.a + self.b))

    @property
    def Fz_rear(self) -> Any:  # noqa: N802
        """Static load of one rear tire ``m g a / (2 (a+b))`` [N]."""
        return self.mass * GRAVITY * self.a / (2.0 * (self.a + self.b))
