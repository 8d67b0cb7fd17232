"""Entry points of the simulator used by the CLI and the pipeline."""

from __future__ import annotations

import os

from frictionlab.config import load_dataclass, resolve_config
from frictionlab.errors import UserInputError
from frictionlab.models.parameters import VehicleParameters
from frictionlab.simulator.engine import SimulationResult, simulate_scenario
from frictionlab.simulator.scenarios import build_scenario
from frictionlab.simulator.settings import SimulatorSettings


def load_simulator_settings(path: str | os.PathLike[str] | None = None) -> SimulatorSettings:
    """Load a simulator file (a path or a packaged name; default ``simulator/default``)."""
    source = resolve_config(path if path is not None else "default", "simulator")
    return load_dataclass(source, SimulatorSettings)


def simulate(vehicle: VehicleParameters, scenario: str,
             settings: SimulatorSettings) -> SimulationResult:
    """Simulate the named scenario for a vehicle.

    Raises
    ------
    UserInputError
        For an unknown scenario name.
    SimulationError
        When the integration fails.
    """
    try:
        scn = build_scenario(scenario, vehicle)
    except KeyError as exc:
        raise UserInputError(exc.args[0]) from None
    return simulate_scenario(vehicle, scn, settings)
