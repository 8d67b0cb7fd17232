"""Shared fixtures: packaged configs and cached simulations (each scenario simulated once)."""

from __future__ import annotations

from functools import cache

import pytest

from frictionlab.config import load_vehicle
from frictionlab.simulator.api import load_simulator_settings, simulate


@cache
def _simulated(vehicle_name: str, scenario: str, load_transfer: bool = True):
    from dataclasses import replace

    veh = load_vehicle(vehicle_name)
    settings = load_simulator_settings()
    if not load_transfer:
        settings = replace(settings, truth=replace(settings.truth, load_transfer=False))
    return veh, simulate(veh, scenario, settings)


@pytest.fixture(scope="session")
def simulated():
    """``simulated(scenario, vehicle='jaguar_s_type', load_transfer=True) -> (veh, result)``."""

    def get(scenario: str, vehicle: str = "jaguar_s_type", load_transfer: bool = True):
        return _simulated(vehicle, scenario, load_transfer)

    return get
