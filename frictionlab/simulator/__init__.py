"""Maneuver simulator: truth model, scenarios and sensor layer."""
