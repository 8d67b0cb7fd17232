"""frictionlab.design stage."""
