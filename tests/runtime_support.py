"""Shared helpers of the runtime tests: the default build inputs and cached builds.

The default build itself is the session fixture ``estimator_lib`` (``conftest.py``);
:func:`build_dir` is for the few tests that need a build of their own.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

from frictionlab.commands.codegen import load_estimator_settings
from frictionlab.config import load_gains, load_vehicle
from frictionlab.runtime.codegen import BuildInputs, ensure_build

GAINS = "designed_jaguar_s_type"


@cache
def inputs(gains: str = GAINS) -> BuildInputs:
    """Build inputs: ``jaguar_s_type``, `gains`, the default estimator settings."""
    return BuildInputs(load_vehicle("jaguar_s_type"), load_gains(gains),
                       load_estimator_settings(None))


@cache
def build_dir(root: str, gains: str = GAINS) -> Path:
    """Build (or reuse) the estimator for `gains` in ``root/build-<gains>`` (once per root)."""
    return ensure_build(inputs(gains), Path(root) / f"build-{gains}").folder


@cache
def ekf_setup():
    """``(vehicle, estimator settings, EKF settings)`` of the EKF tests (packaged defaults)."""
    from frictionlab.settings_files import load_ekf_settings

    return load_vehicle("jaguar_s_type"), load_estimator_settings(None), load_ekf_settings()
