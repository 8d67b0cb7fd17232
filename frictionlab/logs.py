"""Vehicle logs: the names of :mod:`frictionlab.io` under their earlier module.

The code lives in the base layer, split by job: the record (:mod:`frictionlab.io.record`:
:class:`Log`, :class:`LogError`), the column checks (:mod:`frictionlab.io.validation`),
the readers (:mod:`frictionlab.io.readers`) and the writer (:mod:`frictionlab.io.writer`).
This module re-exports their public names so that ``from frictionlab.logs import ...``
keeps working; new code imports from :mod:`frictionlab.io`.
"""

from frictionlab.io.readers import (
    MAX_HEADER_BYTES,
    check_log_path,
    log_header,
    read_log,
    read_table,
)
from frictionlab.io.record import (
    LOG_FORMATS,
    ExtraColumnsWarning,
    Log,
    LogError,
    MissingColumnError,
    log_format,
)
from frictionlab.io.validation import (
    MAX_RATE,
    MIN_RATE,
    check_finite,
    check_range,
    check_time,
    check_time_base,
    first_run,
    format_value,
    nominal_rate,
    rows_in_total,
    validate_columns,
)
from frictionlab.io.writer import write_log

__all__ = [
    "LOG_FORMATS",
    "MAX_HEADER_BYTES",
    "MAX_RATE",
    "MIN_RATE",
    "ExtraColumnsWarning",
    "Log",
    "LogError",
    "MissingColumnError",
    "check_finite",
    "check_log_path",
    "check_range",
    "check_time",
    "check_time_base",
    "first_run",
    "format_value",
    "log_format",
    "log_header",
    "nominal_rate",
    "read_log",
    "read_table",
    "rows_in_total",
    "validate_columns",
    "write_log",
]
