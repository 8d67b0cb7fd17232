"""The installed version of frictionlab (``0+unknown`` in a source tree not installed)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("frictionlab")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"
