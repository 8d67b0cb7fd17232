"""Moved to :mod:`frictionlab.io.output_files`; this name is kept for existing code.

``frictionlab.output_files`` *is* that module (one module object under two names), so
attributes, isinstance checks and monkeypatching behave as before.
"""

import sys

from frictionlab.io import output_files

sys.modules[__name__] = output_files
