"""The step description: what one estimator step is, and what it is made from.

Every estimator of :mod:`frictionlab.runtime` is one CasADi Function
``step(mem, meas, flags, dt) -> (mem_next, out)`` with the measurement, flag and
output layout of :mod:`frictionlab.runtime.layout`; only the memory differs.  A
:class:`StepSpec` is that Function together with its layout (memory names, initial
memory, the RK4 sub-step choice) and the :class:`StepInputs` it was built from, whose
content hashes key a C build.  :class:`frictionlab.runtime.api.Estimator` runs any
StepSpec on either backend (CasADi, or C through :mod:`frictionlab.runtime.native`),
:mod:`frictionlab.runtime.codegen` generates C for any StepSpec.

Two kinds of step exist:

* ``integrated``: the paper's integrated estimator (Table 3, Fig. 13;
  :func:`frictionlab.runtime.estimator.build_step`); the methods ``integrated``,
  ``lateral`` and ``longitudinal`` are this one step with different ``enable_*`` flags;
  with the setting ``lateral_channel: ekf`` it contains the EKF as its lateral channel
  (:func:`frictionlab.runtime.fusion.build_fused_step`; the EKF's settings then key it too);
* ``ekf``: the EKF baseline (:func:`frictionlab.runtime.ekf.build_ekf_step`), method
  ``ekf``; it does not use the observer gains but its own noise settings;
* ``ekf_force``: the same EKF measuring ``(m ay, Iz r_dot)`` instead of the aligning
  moment (method ``force``: a log without steering torques, Eq. 38).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from frictionlab.errors import UserInputError
from frictionlab.models.parameters import ObserverGains, VehicleParameters
from frictionlab.runtime.layout import FLAG_NAMES, MEAS_NAMES, OUT_NAMES
from frictionlab.runtime.modes import MODES
from frictionlab.runtime.settings import EKFSettings, EstimatorSettings, default_ekf_settings

if TYPE_CHECKING:
    import casadi as ca

STEP_KINDS = ("integrated", "ekf", "ekf_force")
"""The step Functions there are (``kind`` of a :class:`StepSpec` and of a manifest)."""

METHODS = {
    "integrated": ("enable_lateral", "enable_aligning_peak", "enable_long_small_slip",
                   "enable_long_large_slip"),
    "lateral": ("enable_lateral", "enable_aligning_peak"),
    "longitudinal": ("enable_long_small_slip", "enable_long_large_slip"),
    "ekf": ("enable_lateral",),
    "force": ("enable_lateral",),
}
"""Estimator variants: the ``enable_*`` flags each sets.  ``integrated``, ``lateral`` and
``longitudinal`` run the integrated step (which of the Table 3 estimators may be
selected); ``ekf`` runs the EKF step (``enable_lateral`` allows its measurement update),
``force`` the force-only EKF step (no steering torques needed)."""

EKF_KINDS = {"ekf": "aligning_moment", "ekf_force": "yaw_moment"}
"""The EKF step kinds and the second measurement each uses
(:data:`frictionlab.runtime.ekf.MEASUREMENTS`)."""


def step_kind(method: str) -> str:
    """The kind of step (:data:`STEP_KINDS`) a method (:data:`METHODS`) runs.

    Raises
    ------
    UserInputError
        For an unknown method.
    """
    if method not in METHODS:
        raise UserInputError(f"unknown method {method!r}; expected one of {sorted(METHODS)}")
    return {"ekf": "ekf", "force": "ekf_force"}.get(method, "integrated")


def _plain(obj: Any) -> Any:
    if hasattr(obj, "__dataclass_fields__"):  # not asdict: it deep-copies mapping proxies
        # an optional block left out (None) hashes as before the block existed, so adding
        # one to the schema does not invalidate every build
        return {k: _plain(v) for k in obj.__dataclass_fields__
                if (v := getattr(obj, k)) is not None}
    if isinstance(obj, dict) or hasattr(obj, "items"):
        return {str(k): _plain(v) for k, v in dict(obj).items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def content_hash(obj: Any) -> str:
    """sha256 of the canonical JSON of a config record (independent of its file)."""
    text = json.dumps(_plain(obj), sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class StepInputs:
    """What a step is made from: the configs and the kind of step.

    Parameters
    ----------
    vehicle, gains, settings : the vehicle, observer gains and estimator settings
        (``gains`` is not used by the ``ekf`` step and may be None there)
    kind : ``"integrated"``, ``"ekf"`` or ``"ekf_force"`` (:data:`STEP_KINDS`)
    ekf : the EKF's noise settings (EKF kinds, and the integrated step with
        ``lateral_channel: ekf``; default: the packaged ``estimator/ekf.yaml``); ignored
        (set to None) for the integrated step with the paper's observer
    """

    vehicle: VehicleParameters
    gains: ObserverGains | None
    settings: EstimatorSettings
    kind: str = "integrated"
    ekf: EKFSettings | None = None

    def __post_init__(self) -> None:
        if self.kind not in STEP_KINDS:
            raise UserInputError(f"unknown step kind {self.kind!r}; expected one of "
                                 f"{list(STEP_KINDS)}")
        if self.uses_ekf and self.ekf is None:
            object.__setattr__(self, "ekf", default_ekf_settings())
        elif not self.uses_ekf:
            object.__setattr__(self, "ekf", None)
        if self.kind not in EKF_KINDS and self.gains is None:
            raise UserInputError("the integrated estimator needs observer gains")

    @property
    def uses_ekf(self) -> bool:
        """Whether the step contains the EKF: the EKF kinds, and the integrated step with
        ``lateral_channel: ekf`` (:mod:`frictionlab.runtime.fusion`)."""
        return self.kind in EKF_KINDS or (self.kind == "integrated"
                                          and self.settings.lateral_channel == "ekf")

    def hashes(self) -> dict[str, str]:
        """sha256 of each input the step depends on (integrated: vehicle, gains, estimator;
        ekf: vehicle, estimator, ekf -- the EKF uses no observer gains)."""
        if self.kind in EKF_KINDS:
            return {"vehicle": content_hash(self.vehicle),
                    "estimator": content_hash(self.settings), "ekf": content_hash(self.ekf)}
        hashes = {"vehicle": content_hash(self.vehicle), "gains": content_hash(self.gains),
                  "estimator": content_hash(self.settings)}
        if self.uses_ekf:
            hashes["ekf"] = content_hash(self.ekf)
        return hashes

    def build_step(self) -> StepSpec:
        """Build the step Function (CasADi; about 0.1-1 s)."""
        # here, not at the top: running a C build needs the inputs and their hashes only
        from frictionlab.runtime.ekf import build_ekf_step
        from frictionlab.runtime.estimator import build_step
        from frictionlab.runtime.stability import choose_substeps

        if self.kind in EKF_KINDS:
            ekf = build_ekf_step(self.vehicle, self.settings, self.ekf,
                                 measurement=EKF_KINDS[self.kind])
            substeps = {"n_sub": int(ekf.n_sub), "lambda_max": float(ekf.lambda_max),
                        "dt_nominal": 1.0 / self.settings.rate, "dt_max": float(ekf.dt_max)}
            return StepSpec(self.kind, ekf.function, tuple(ekf.memory),
                            np.asarray(ekf.initial_memory, dtype=float), int(ekf.n_sub),
                            substeps, self, detail=ekf)
        choice = choose_substeps(self.vehicle, self.gains, self.settings)
        step = build_step(self.vehicle, self.gains, self.settings, choice.n_sub)
        substeps = asdict(choice)
        if self.uses_ekf:  # lateral_channel: ekf
            from frictionlab.runtime.fusion import build_fused_step

            ekf = build_ekf_step(self.vehicle, self.settings, self.ekf)
            step = build_fused_step(step, ekf)
            substeps.update(ekf_n_sub=int(ekf.n_sub), ekf_lambda_max=float(ekf.lambda_max),
                            ekf_dt_max=float(ekf.dt_max))
        return StepSpec("integrated", step.function, tuple(step.memory),
                        np.asarray(step.initial_memory, dtype=float), int(step.n_sub),
                        substeps, self, detail=step)


@dataclass(frozen=True, eq=False)
class StepSpec:
    """One built estimator step and its layout.

    Attributes
    ----------
    kind : ``"integrated"`` or ``"ekf"``
    function : ``step(mem, meas, flags, dt) -> (mem_next, out)`` (SX, glitch gate included)
    memory : names of the memory entries, in order
    initial_memory : memory before the first sample
    n_sub : RK4 sub-steps per sample
    substeps : the sub-step choice as recorded in a build manifest (``n_sub``,
        ``lambda_max``, ``dt_nominal``, ``dt_max``, ...)
    inputs : what the step was built from (its hashes key a C build)
    measurements, flags, outputs : the layout of ``meas``, ``flags`` and ``out``
    detail : the builder's own record (:class:`~frictionlab.runtime.estimator.StepFunction`
        or :class:`~frictionlab.runtime.ekf.EKFStep`); its attributes (the EKF's
        ``model`` and ``dt_max``) are also readable on the StepSpec itself
    """

    kind: str
    function: ca.Function
    memory: tuple[str, ...]
    initial_memory: np.ndarray
    n_sub: int
    substeps: Mapping[str, Any]
    inputs: StepInputs
    measurements: tuple[str, ...] = MEAS_NAMES
    flags: tuple[str, ...] = FLAG_NAMES
    outputs: tuple[str, ...] = OUT_NAMES
    detail: Any = field(default=None, repr=False, compare=False)

    def __getattr__(self, name: str):
        if name.startswith("__") or name == "detail":  # not yet set (copy, pickle)
            raise AttributeError(name)
        try:
            return getattr(self.detail, name)
        except AttributeError:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute "
                                 f"{name!r}") from None

    def layout(self) -> dict[str, list[str]]:
        """The manifest's ``layout``: every input and output by name."""
        return {"memory": list(self.memory), "measurements": list(self.measurements),
                "flags": list(self.flags), "outputs": list(self.outputs),
                "modes": list(MODES)}


def build_step_for(method: str, vehicle: VehicleParameters, gains: ObserverGains | None,
                   settings: EstimatorSettings,
                   ekf_settings: EKFSettings | None = None) -> StepSpec:
    """The step a method runs (:data:`METHODS`), built.

    ``integrated``, ``lateral`` and ``longitudinal`` give the same integrated step (the
    method sets only its flags, :func:`frictionlab.runtime.api.method_flags`); ``ekf``
    the EKF step with ``ekf_settings`` (default: the packaged ``estimator/ekf.yaml``).
    """
    return StepInputs(vehicle, gains, settings, step_kind(method), ekf_settings).build_step()


__all__ = ["EKF_KINDS", "METHODS", "STEP_KINDS", "StepInputs", "StepSpec", "build_step_for",
           "content_hash", "step_kind"]
