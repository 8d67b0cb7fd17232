"""frictionlab: tire-road friction estimation workbench on CasADi.

Implements, and aims to surpass, Ahn, Peng & Tseng (2012), "Robust estimation of
road friction coefficient using lateral and longitudinal vehicle dynamics".
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("frictionlab")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
