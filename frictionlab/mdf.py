"""Moved to :mod:`frictionlab.io.mdf`; this name is kept for existing code.

``frictionlab.mdf`` *is* that module (one module object under two names), so
attributes, isinstance checks and monkeypatching behave as before.
"""

import sys

from frictionlab.io import mdf

sys.modules[__name__] = mdf
