"""Settings of ``frictionlab run`` (``configs/run/*.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass, field

from frictionlab.models.parameters import quantity as _num


@dataclass(frozen=True)
class TruthPerturbation:
    """The "true" vehicle of a run: the base vehicle with these factors applied."""

    cp: float = _num("-", "factor on tire.cp", ge=0.01, le=100.0)
    l: float = _num("-", "factor on tire.l", ge=0.01, le=100.0)  # noqa: E741
    J_eff: float = _num("-", "factor on steering.J_eff", ge=0.01, le=100.0)
    b_eff: float = _num("-", "factor on steering.b_eff", ge=0.01, le=100.0)
    k: float = _num("-", "factor on steering.k", ge=0.01, le=100.0)
    coulomb_friction: float = _num("-", "factor on steering.coulomb_friction", ge=0.01, le=100.0)
    stiffness: float = _num("-", "factor on every K of the stiffness map", ge=0.01, le=100.0)


@dataclass(frozen=True)
class RunSettings:
    """One pipeline run: truth, maneuvers, configs of the stages, methods compared."""

    truth: TruthPerturbation = field(metadata={"doc": "true vehicle = base x factors"})
    identification_scenarios: tuple[str, ...] = field(metadata={
        "doc": "maneuvers simulated for identification", "min_items": 1})
    evaluation_scenarios: tuple[str, ...] = field(metadata={
        "doc": "maneuvers the estimators are evaluated on", "min_items": 1})
    methods: tuple[str, ...] = field(metadata={"doc": "estimators compared", "min_items": 1})
    design_config: str = field(metadata={"doc": "design settings (path or packaged name)"})
    identification_config: str = field(metadata={"doc": "identification settings"})
    estimator_config: str = field(metadata={"doc": "estimator settings"})
    seed: int = field(metadata={"doc": "sensor-noise seed of the simulated logs", "ge": 0})
    design_grid: str = field(default="config", metadata={
        "doc": "design grid: the design config's speeds and mu_max ('config'), or spanning "
               "the identification logs as `design --log` does ('logs')",
        "choices": ("config", "logs")})
    lateral_channel: str | None = field(default=None, metadata={
        "doc": "estimator of the integrated estimator's lateral mode, overriding the "
               "estimator config's lateral_channel: 'observer' the paper's Eq. 36 observer, "
               "'ekf' the EKF inside the same switching; left out: the estimator config's",
        "choices": ("observer", "ekf")})
