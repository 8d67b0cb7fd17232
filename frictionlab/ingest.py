"""Moved to :mod:`frictionlab.io.ingest`; this name is kept for existing code.

``frictionlab.ingest`` *is* that module (one module object under two names), so
attributes, isinstance checks and monkeypatching behave as before.
"""

import sys

from frictionlab.io import ingest

sys.modules[__name__] = ingest
