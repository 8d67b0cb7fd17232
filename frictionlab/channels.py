"""Moved to :mod:`frictionlab.io.channels`; this name is kept for existing code.

``frictionlab.channels`` *is* that module (one module object under two names), so
attributes, isinstance checks and monkeypatching behave as before.
"""

import sys

from frictionlab.io import channels

sys.modules[__name__] = channels
