"""Loading the settings files of the stages by name or path (top layer).

The stages never resolve a packaged name (``default``, ``ekf``, ``paper_eq22``): the
commands and the pipeline do it here and pass the records in (``docs/architecture.md``,
"Layers and imports").
"""

from __future__ import annotations

from frictionlab.config import load_dataclass, load_gains, resolve_config
from frictionlab.design.settings import DesignSettings
from frictionlab.models.parameters import ObserverGains
from frictionlab.runtime.settings import EKFSettings, EstimatorSettings

__all__ = ["load_ekf_settings", "load_estimator_settings", "load_paper_gains"]


def load_estimator_settings(path: str | None) -> EstimatorSettings:
    """Load an estimator file (path or packaged name; default ``estimator/default``)."""
    return load_dataclass(resolve_config(path or "default", "estimator"), EstimatorSettings)


def load_ekf_settings(path: str | None = None) -> EKFSettings:
    """Load an EKF file (path or packaged name; default ``estimator/ekf``)."""
    return load_dataclass(resolve_config(path or "ekf", "estimator"), EKFSettings)


def load_paper_gains(settings: DesignSettings) -> ObserverGains:
    """The gains file the design compares with (``search.paper_gains``, Eq. 22)."""
    return load_gains(settings.search.paper_gains)
