"""The integrated step's switch: each specialised branch computes, on the samples it
serves, exactly what the whole algorithm (the ``general`` branch) computes there."""

from __future__ import annotations

import numpy as np
import pytest
from runtime_support import inputs

from frictionlab.runtime.api import measurement_matrix, method_flags
from frictionlab.runtime.estimator import BRANCHES
from frictionlab.runtime.layout import FLAG_NAMES


@pytest.fixture(scope="module")
def served(simulated):
    """Memory, inputs, decision context and branch of every sample of two scenarios that
    reach the lateral, small-slip, large-slip and open-loop modes, with held samples and
    resets put in (CasADi backend)."""
    step = inputs().build_step()
    rows = []
    for scenario in ("combined", "wheel_spin"):
        _, res = simulated(scenario)
        meas, has_w, has_dd = measurement_matrix(res.log)
        flags = np.tile(method_flags("integrated", has_w, has_dd), (len(meas), 1))
        flags[100:150, FLAG_NAMES.index("hold")] = 1.0
        flags[[400, 1500], FLAG_NAMES.index("reset")] = 1.0
        dt = np.full(len(meas), 0.01)
        n = len(dt)
        mem = np.asarray(step.function.mapaccum(n)(step.initial_memory, meas.T, flags.T,
                                                    dt)[0])
        before = np.column_stack([step.initial_memory, mem[:, :-1]])
        index, context = step.parts["decide"].map(n)(before, meas.T, flags.T, dt)
        rows.append((before, flags.T, dt, np.asarray(context),
                     np.asarray(index).ravel().astype(int)))
    return step, [np.hstack(parts) for parts in zip(*rows, strict=True)]


@pytest.mark.slow  # two simulations (cached for the session) and ~5000 CasADi steps
def test_every_branch_equals_the_whole_algorithm_on_its_samples(served):
    step, (mem, flags, dt, context, index) = served
    counts = {b: int(np.sum(index == i)) for i, b in enumerate(BRANCHES)}
    # every branch is served, so that the equality below covers each of them
    assert all(counts[b] > 0 for b in BRANCHES), counts
    general = step.parts["general"]
    for i, b in enumerate(BRANCHES[:-1]):
        k = np.flatnonzero(index == i)
        args = (mem[:, k], flags[:, k], dt[k], context[:, k])
        got = step.parts[b].map(len(k))(*args)
        want = general.map(len(k))(*args)
        for g, w, what in zip(got, want, ("mem_next", "out"), strict=True):
            # tolerance 0: the branch is the same expression graph with known values put in
            np.testing.assert_array_equal(np.asarray(g), np.asarray(w), err_msg=f"{b} {what}")
