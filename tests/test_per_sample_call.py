"""The per-sample call (``NativeEstimator.step``, ``Estimator.step``): its fast path and
its checked path give the same bits, bad input is refused before C, a closed library is
never called (docs/deploy.md, "The per-sample call")."""

from __future__ import annotations

import numpy as np
import pytest
from runtime_support import inputs

from frictionlab.errors import FrictionlabFailure, UserInputError
from frictionlab.runtime import codegen
from frictionlab.runtime.api import Estimator, measurement_matrix, method_flags
from frictionlab.runtime.native import NativeEstimator


@pytest.fixture(scope="module")
def lib(estimator_lib):
    """The default build the whole test run shares (conftest.py); read-only."""
    return estimator_lib


@pytest.fixture(scope="module")
def samples(simulated):
    """300 samples of ``combined`` with jittered ``dt``, holds, resets and a NaN."""
    _, res = simulated("combined")
    meas, has_w, has_dd = measurement_matrix(res.log)
    n = 300
    meas = np.ascontiguousarray(meas[:n])
    meas[150, 2] = np.nan  # handled in C (the glitch gate), as in the batch
    flags = np.tile(method_flags("integrated", has_w, has_dd), (n, 1))
    flags[100, 6] = flags[200:210, 7] = 1.0  # a reset, a hold
    dt = 0.01 + np.random.default_rng(5).uniform(-1e-3, 1e-3, n)
    return meas, flags, dt


def _native(lib) -> NativeEstimator:
    return NativeEstimator(lib, inputs().key(codegen.find_compiler()))


def _outputs(nat, rows, dts) -> np.ndarray:
    """The outputs of per-sample calls from the initial memory; ``rows``: (meas, flags)."""
    mem = nat.initial_memory()
    return np.array([nat.step(mem, m, f, d).copy()
                     for m, f, d in zip(*rows, dts, strict=True)])


def test_every_accepted_input_form_gives_the_bits_of_the_batch(lib, samples):
    meas, flags, dt = samples
    with _native(lib) as nat:
        mem = nat.initial_memory()
        batch = nat.run(mem, meas, flags, dt)
        forms = {  # fast path: 1-D native float64 of any strides; the rest is converted
            "rows": (list(meas), list(flags)),
            "reversed twice": ([r[::-1][::-1] for r in meas], list(flags)),
            "strided": (list(np.asfortranarray(meas)), list(np.asfortranarray(flags))),
            "big-endian": ([r.astype(">f8") for r in meas], [r.astype(">f8") for r in flags]),
            "lists": ([r.tolist() for r in meas], [r.tolist() for r in flags]),
            "int8 flags": (list(meas), [r.astype(np.int8) for r in flags]),
        }
        for name, rows in forms.items():
            out = _outputs(nat, rows, dt)
            assert out.tobytes() == batch.tobytes(), name
        # dt as a NumPy scalar, a 0-d array or an int goes the same way as a float
        ref = _outputs(nat, (meas[:3], flags[:3]), [0.01, 0.01, 1])
        for form in (np.float64(0.01), np.array(0.01)):
            out = _outputs(nat, (meas[:3], flags[:3]), [form, form, np.int64(1)])
            assert out.tobytes() == ref.tobytes()


def test_bad_input_is_refused_before_c_and_leaves_the_memory(lib, samples):
    meas, flags, _ = samples
    with _native(lib) as nat:
        mem = nat.initial_memory()
        nat.step(mem, meas[0], flags[0], 0.01)
        before = mem.copy()
        bad = [((meas[0][:-1], flags[0], 0.01), "meas: shape"),
               ((meas[:2], flags[0], 0.01), "meas: shape"),
               ((meas[0], flags[0][None], 0.01), "flags: shape"),
               ((meas[0].astype(complex), flags[0], 0.01), "meas: dtype"),
               ((np.array(["x"] * nat.n_meas), flags[0], 0.01), "meas: dtype"),
               ((meas[0], flags[0], "0.01"), "dt: .* not a number"),
               ((meas[0], flags[0], None), "dt: .* not a number"),
               ((meas[0], flags[0], np.array([0.01, 0.02])), "dt: .* not a number"),
               ((meas[0], flags[0], 10**400), "dt: .* not a number")]
        for args, match in bad:
            with pytest.raises(UserInputError, match=match):
                nat.step(mem, *args)
        np.testing.assert_array_equal(mem, before)
        with pytest.raises(UserInputError, match="mem"):
            nat.step(mem.astype(np.float32), meas[0], flags[0], 0.01)


def test_another_memory_array_is_bound_and_kept_apart(lib, samples):
    meas, flags, dt = samples
    with _native(lib) as nat:
        a, b = nat.initial_memory(), nat.initial_memory()
        for i in range(50):  # two vehicles through one library, interleaved
            nat.step(a, meas[i], flags[i], dt[i])
            nat.step(b, meas[i], flags[i], dt[i])
        np.testing.assert_array_equal(a, b)
        nat.step(a, meas[50], flags[50], dt[50])
        assert not np.array_equal(a, b)


def test_a_closed_library_is_never_called(lib, samples):
    meas, flags, _ = samples
    nat = _native(lib)
    step, mem = nat.step, nat.initial_memory()  # a reference kept past close()
    step(mem, meas[0], flags[0], 0.01)
    nat.close()
    for call in (step, nat.step):
        with pytest.raises(FrictionlabFailure, match="closed"):
            call(mem, meas[0], flags[0], 0.01)
        with pytest.raises(FrictionlabFailure, match="closed"):  # the checked path too
            call(mem, meas[0].tolist(), flags[0], 0.01)


def test_estimator_step_returns_new_arrays_and_follows_reset(lib, samples):
    meas, flags, dt = samples
    i = inputs()
    with Estimator(i.vehicle, i.gains, i.settings, "c", build_dir=lib) as est:
        first = [est.step(meas[k], dt[k], flags[k]) for k in range(20)]
        assert len({id(o) for o in first}) == 20 and not np.shares_memory(first[0], first[1])
        est.reset()
        again = [est.step(meas[k], dt[k], flags[k]) for k in range(20)]
        assert np.array(again).tobytes() == np.array(first).tobytes()
        est.reset()  # default flags: the method's with wheel speeds, no delta_dot
        default = est.step(meas[0], dt[0])
        est.reset()
        explicit = est.step(meas[0], dt[0], method_flags("integrated", True, False))
        assert default.tobytes() == explicit.tobytes()
    with pytest.raises(FrictionlabFailure, match="closed"):
        est.step(meas[0], dt[0], flags[0])
