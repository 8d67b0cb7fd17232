"""The five estimators of Table 3 and their codes in the estimator output."""

from __future__ import annotations

MODES = ("lateral", "aligning_peak", "long_small_slip", "long_large_slip", "open_loop")
"""Mode names (pinned: the ``mode`` column of an estimate file); index = numeric code.

- ``lateral``: combined-slip slip-angle/friction observer (Eq. 36), medium lateral excitation;
- ``aligning_peak``: friction from the aligning-moment peak over a window (Eqs. 25-26);
- ``long_small_slip``: RLS on Eq. 30, mu from the K(mu) map (kappa 0-2 %);
- ``long_large_slip``: RLS on Eq. 33 (kappa 30-100 %);
- ``open_loop``: open-loop slip-angle observer, mu held (Eq. 37).
"""

LATERAL, ALIGNING_PEAK, LONG_SMALL_SLIP, LONG_LARGE_SLIP, OPEN_LOOP = range(5)


def mode_name(code: float) -> str:
    """Name of a numeric mode code (rounded)."""
    return MODES[int(round(code))]
