"""Shared helpers of the runtime tests (one C build per session)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

from frictionlab.commands.codegen import load_estimator_settings
from frictionlab.config import load_gains, load_vehicle
from frictionlab.runtime.codegen import BuildInputs, ensure_build

GAINS = "designed_jaguar_s_type"


@cache
def inputs(gains: str = GAINS) -> BuildInputs:
    return BuildInputs(load_vehicle("jaguar_s_type"), load_gains(gains),
                       load_estimator_settings(None))


@cache
def build_dir(root: str, gains: str = GAINS) -> Path:
    return ensure_build(inputs(gains), Path(root) / f"build-{gains}").folder
