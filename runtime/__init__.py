"""frictionlab.runtime stage."""
