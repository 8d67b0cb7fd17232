"""frictionlab.identification stage."""
