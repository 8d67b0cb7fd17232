"""Symbolic CasADi models shared by every frictionlab stage.

Every builder here is a pure function of CasADi expressions (SX, MX or DM) and
physical parameters passed as arguments -- parameters are never float literals
inside a model, so they can be identified.  ``docs/conventions.md`` states the
sign and axis convention (ISO 8855) used throughout.
"""
