"""Moved to :mod:`frictionlab.io.input_files`; this name is kept for existing code.

``frictionlab.input_files`` *is* that module (one module object under two names), so
attributes, isinstance checks and monkeypatching behave as before.
"""

import sys

from frictionlab.io import input_files

sys.modules[__name__] = input_files
