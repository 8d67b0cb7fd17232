"""frictionlab: tire-road friction estimation workbench on CasADi.

Implements, and aims to surpass, Ahn, Peng & Tseng (2012), "Robust estimation of
road friction coefficient using lateral and longitudinal vehicle dynamics".
"""

from frictionlab.io.version import __version__

__all__ = ["__version__"]
