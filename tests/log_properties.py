"""Properties every successfully loaded log has (shared by the property tests).

A loader that returns must return a usable log: canonical columns in canonical order,
equal lengths, read-only float64 arrays, ``t`` finite and strictly increasing, values
finite (or NaN where :func:`~frictionlab.ingest.load_measurements` documents a gap)
and inside each channel's plausible range, and quality flags that agree with the data.
"""

from __future__ import annotations

import numpy as np

from frictionlab.ingest import QUALITY_COLUMNS
from frictionlab.logs import MAX_RATE, MIN_RATE
from frictionlab.models.signals import CANONICAL_COLUMNS, channel, required_columns


def assert_valid_log(log, *, allow_nan: bool = False) -> None:
    """`log` (a :class:`~frictionlab.logs.Log`) is canonical, aligned and plausible."""
    names = list(log)
    assert names == [c for c in CANONICAL_COLUMNS if c in log] and "t" in names, names
    assert set(log.extra_columns).isdisjoint(CANONICAL_COLUMNS), log.extra_columns
    n = log.n_samples
    assert n >= 1
    for name in names:
        v = log[name]
        assert v.dtype == np.float64 and v.shape == (n,) and not v.flags.writeable, name
        assert not np.isinf(v).any(), name
        if name == "t" or not allow_nan:
            assert np.isfinite(v).all(), name
        ch, ok = channel(name), v[np.isfinite(v)]
        if ch.symmetric:
            assert np.all(np.abs(ok) <= ch.plausible_max), name
        else:
            assert np.all((ok >= ch.plausible_min) & (ok <= ch.plausible_max)), name
    assert np.all(np.diff(log.t) > 0)


def assert_valid_ingest(res, uses=("any",)) -> None:
    """`res` (an :class:`~frictionlab.ingest.IngestResult`) keeps the documented policy."""
    assert_valid_log(res.log, allow_nan=True)
    log, q, n = res.log, res.quality, res.log.n_samples
    for flags in (q.bridged, q.hold, q.reset):
        assert flags.dtype == bool and flags.shape == (n,)
    assert not (q.bridged & q.hold).any() and not (q.reset & q.hold).any() and not q.reset[0]
    for c in QUALITY_COLUMNS:  # a measured channel is NaN only where the estimator holds
        if c in log:
            assert np.all(np.isfinite(log[c]) | q.hold), c
    for c in required_columns(("any", *uses)):
        assert c in log and np.isfinite(log[c]).any(), c
    assert {i.column for i in res.channels} == set(log) - {"t"}
    assert set(res.channel_map.channels) <= set(log)
    assert res.rate is None or MIN_RATE * (1 - 1e-6) <= res.rate <= MAX_RATE * (1 + 1e-6)
