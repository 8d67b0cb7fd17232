"""Throughput of the integrated estimator and the EKF (prints JSON).

A 1-hour 100 Hz log (360 000 samples, the daily_driving scenario repeated) through:
the C batch path (one ctypes call), per-sample ctypes calls (``NativeEstimator.step``,
the thin layer, and ``Estimator.step``, the public call that also copies its output),
the ``casadi`` backend (``mapaccum`` in chunks, and one ``casadi.Function`` call per
sample), and a plain C program looping over the same generated step (the practical
limit), all in one run so that ratios are meaningful on a noisy machine; the C batch and
the plain C loop alternate in each of ``--repeat`` rounds (``rounds``: each round's times
and ratio; the headline figures are the best of the rounds).  The EKF's C
build goes through the same runner: its C batch, per-sample call and ``casadi``
``mapaccum`` are under ``ekf``.  Also: codegen + compile time of a fresh build and the
reuse time of a second one, and ``cli_single_log``: the wall time of the whole command
``frictionlab estimate`` on the log as a Parquet file to a Parquet estimate (start-up,
imports, reading, estimating, writing; target 1.0 s for 1 hour; bytecode cached, and
also in the environment as it is) and of
``frictionlab --version`` (target 0.3 s).  ``ekf_lateral_channel``: the C batch of the
integrated step with ``lateral_channel: ekf`` (runtime/fusion.py) and its time over the
plain integrated batch, alternating in each round.

``noop_call``: a no-op C function of the per-sample signature (``int f(double* const*
p)``) called through the binding of the per-sample call (``one_pointer_call``: the floor
of any ctypes call of it), through the conventional one (``CDLL``, ``argtypes``
``[c_void_p]``, an integer address) and, where cffi happens to be installed, through
cffi's ABI mode (``noop_call_cffi_abi_us``, for comparison), in the same rounds as the
per-sample loop and the C batch over the same samples (``per_step_rounds``, with the
per-sample time beyond the batch's), so that the per-sample figure can be read against
the machine.  ``per_step`` is the loop ``nat.step(mem, meas[i], flags[i], 0.01)`` (the
caller's row views included, as before), through the call the runtime uses
(``per_step_binding``: ``compiled``, the extension of :mod:`frictionlab.runtime.fastcall`,
or ``ctypes`` where it cannot be built); ``per_step_prebuilt_rows`` the same calls on
rows taken beforehand (the call alone); ``ctypes_per_step`` the loop through the ctypes
path (the compiled call's fallback), in the same rounds.

Usage: ``python bench/runtime.py [--samples N] [--gains NAME] [--repeat R]``
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from frictionlab.config import load_gains, load_vehicle
from frictionlab.runtime.api import EKFEstimator, Estimator, measurement_matrix, method_flags
from frictionlab.runtime.codegen import CFLAGS, BuildInputs, ensure_build, find_compiler
from frictionlab.runtime.native import one_pointer_call
from frictionlab.settings_files import load_ekf_settings, load_estimator_settings
from frictionlab.simulator.api import load_simulator_settings, simulate

C_TIMER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "frictionlab_estimator.h"
int main(int argc, char** argv) {
  long long dims[4], n = atoll(argv[2]);
  FILE* f = fopen(argv[1], "rb");
  frictionlab_estimator_dims(dims);
  double* meas = malloc(sizeof(double) * n * dims[1]);
  double* flags = malloc(sizeof(double) * n * dims[2]);
  double* dt = malloc(sizeof(double) * n);
  double* out = malloc(sizeof(double) * n * dims[3]);
  double mem[512];
  if (fread(meas, sizeof(double), n * dims[1], f) != (size_t)(n * dims[1])) return 3;
  if (fread(flags, sizeof(double), n * dims[2], f) != (size_t)(n * dims[2])) return 3;
  if (fread(dt, sizeof(double), n, f) != (size_t)n) return 3;
  frictionlab_estimator_init(mem);
  struct timespec a, b;
  clock_gettime(CLOCK_MONOTONIC, &a);
  if (frictionlab_estimator_run(n, meas, flags, dt, mem, out)) return 1;
  clock_gettime(CLOCK_MONOTONIC, &b);
  printf("%.9f %.6f\n", (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec),
         out[(n - 1) * dims[3]]);
  return 0;
}
"""


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def m_cas_n(n: int) -> int:
    """Samples run through the (slow) ``casadi`` backend; its time is scaled to ``n``."""
    return min(n, 60_000)


def cli_single_log(log, n: int, gains: str, tmp: Path, repeat: int) -> dict:
    """Wall time of ``frictionlab estimate`` on an ``n``-sample Parquet log (the
    ``daily_driving`` log repeated, one time base) to a Parquet estimate, best of
    ``repeat``, with the build of ``tmp/build``; and of ``frictionlab --version``."""
    import shutil

    from frictionlab.io.writer import write_log

    reps = -(-n // len(log["t"]))
    cols = {k: np.tile(np.asarray(v), reps)[:n] for k, v in log.items()}
    cols["t"] = np.arange(n) * 0.01
    hour = write_log(cols, tmp / "hour.parquet")
    beside = Path(sys.executable).with_name("frictionlab")  # not a shim (pyenv: +0.1 s)
    exe = str(beside) if beside.is_file() else shutil.which("frictionlab")
    cmd = [exe, "estimate", str(hour), "--gains", gains, "--lib", str(tmp / "build"),
           "--out", str(tmp / "est.parquet")]
    # with the bytecode cached, as for an installed tool (pip compiles it); also in the
    # caller's environment as it is: with PYTHONDONTWRITEBYTECODE set, an editable install
    # compiles its ~50 modules on every start (0.2 s on the loaded 2-core machine)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = str(tmp / "pycache")
    subprocess.run(cmd, check=True, capture_output=True, env=env)  # writes the bytecode
    wall = _best(lambda: subprocess.run(cmd, check=True, capture_output=True, env=env), repeat)
    # the CPU time of the command (user + system, all its threads), less sensitive than the
    # wall time to the other processes of a shared machine
    cpu = []
    for _ in range(repeat):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run(cmd, check=True, capture_output=True, env=env)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu.append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
    wall_as_is = _best(lambda: subprocess.run(cmd, check=True, capture_output=True), repeat)
    version = _best(lambda: subprocess.run([exe, "--version"], check=True,
                                           capture_output=True, env=env), repeat)
    return {"samples": n, "estimate_parquet_wall_s": wall, "estimate_parquet_cpu_s": min(cpu),
            "estimate_parquet_wall_environment_as_is_s": wall_as_is,
            "version_wall_s": version, "target_le_1_s": wall <= 1.0,
            "version_le_0.3_s": version <= 0.3}


def _plain_c_loop(build: Path, meas: np.ndarray, flags: np.ndarray, dt: np.ndarray,
                  tmp: Path):
    """A timer of the build's C batch loop in a plain C program (no Python, no ctypes),
    compiled from the build's sources with the library's own optimisation flags; returns
    a function giving the seconds of one pass over the samples."""
    data = tmp / "data.bin"
    with open(data, "wb") as fh:
        meas.tofile(fh)
        flags.tofile(fh)
        dt.tofile(fh)
    src = tmp / "timer.c"
    src.write_text(C_TIMER)
    exe = tmp / "timer"
    cflags = [f for f in CFLAGS if f not in ("-shared", "-fPIC")]
    subprocess.run([find_compiler(), *cflags, "-I", str(build), str(src),
                    str(build / "frictionlab_estimator_step.c"),
                    str(build / "frictionlab_estimator_batch.c"), "-lm", "-o", str(exe)],
                   check=True)
    cmd = [str(exe), str(data), str(len(dt))]
    return lambda: float(subprocess.run(cmd, capture_output=True, text=True,
                                        check=True).stdout.split()[0])


NOOP_C = "int frictionlab_noop(double* const* p) { (void)p; return 0; }\n"


def _noop_timers(tmp: Path, m: int):
    """Timers of ``m`` calls of a no-op C function of the per-sample signature, compiled
    with the library's flags: through :func:`one_pointer_call` with a prebuilt ``byref``
    (how the per-sample call is made), through ``CDLL`` with ``argtypes=[c_void_p]``
    and an integer address (the conventional binding) and, if cffi is importable, through
    cffi's ABI mode with a prebuilt ``double*[6]`` (else None); each returns seconds per
    call."""
    src, lib_path = tmp / "noop.c", tmp / "libnoop.so"
    src.write_text(NOOP_C)
    subprocess.run([find_compiler(), *CFLAGS, str(src), "-o", str(lib_path)], check=True)
    lib = ctypes.CDLL(str(lib_path))
    args = (ctypes.c_void_p * 6)()
    fast, ref = one_pointer_call(lib, "frictionlab_noop"), ctypes.byref(args)
    plain = lib.frictionlab_noop
    plain.restype, plain.argtypes = ctypes.c_int, [ctypes.c_void_p]
    addr = ctypes.addressof(args)

    def t_fast():
        t0 = time.perf_counter()
        for _ in range(m):
            fast(ref)
        return (time.perf_counter() - t0) / m

    def t_plain():
        t0 = time.perf_counter()
        for _ in range(m):
            plain(addr)
        return (time.perf_counter() - t0) / m

    try:  # for comparison only: cffi is no dependency of frictionlab
        import cffi
    except ImportError:
        return t_fast, t_plain, None
    ffi = cffi.FFI()
    ffi.cdef("int frictionlab_noop(double* const* p);")
    c_fn, c_args = ffi.dlopen(str(lib_path)).frictionlab_noop, ffi.new("double*[6]")

    def t_cffi():
        t0 = time.perf_counter()
        for _ in range(m):
            c_fn(c_args)
        return (time.perf_counter() - t0) / m

    return t_fast, t_plain, t_cffi


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=360_000)
    ap.add_argument("--gains", default="eq22_x10")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    veh = load_vehicle("jaguar_s_type")
    gains = load_gains(args.gains)
    settings = load_estimator_settings(None)
    inputs = BuildInputs(veh, gains, settings)
    log = simulate(veh, "daily_driving", load_simulator_settings()).log
    meas1, has_w, has_dd = measurement_matrix(log)
    reps = -(-args.samples // len(meas1))
    meas = np.ascontiguousarray(np.tile(meas1, (reps, 1))[: args.samples])
    n = len(meas)
    flags = np.ascontiguousarray(np.tile(method_flags("integrated", has_w, has_dd), (n, 1)))
    dt = np.full(n, 0.01)
    result: dict = {"samples": n, "gains": args.gains, "python": platform.python_version(),
                    "machine": platform.machine()}

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        info = ensure_build(inputs, tmp / "build")
        result["codegen_and_compile_s"] = time.perf_counter() - t0
        result["codegen_s"] = info.manifest["timings_s"]["generate"]
        result["compile_s"] = info.manifest["timings_s"]["compile"]
        t0 = time.perf_counter()
        assert ensure_build(inputs, tmp / "build").reused
        result["reuse_check_s"] = time.perf_counter() - t0
        result["rk4_substeps"] = info.manifest["substeps"]["n_sub"]
        result["cli_single_log"] = cli_single_log(log, n, args.gains, tmp, args.repeat)
        plain_c = _plain_c_loop(info.folder, meas, flags, dt, tmp)

        with Estimator(veh, gains, settings, "c", build_dir=tmp / "build") as est:
            def batch():
                est.reset()
                est.run_arrays(meas, flags, dt)

            # the batch and the plain C loop alternate, so that both see the same load of
            # a shared machine: their ratio is taken within a round
            rounds = []
            for _ in range(args.repeat):
                rounds.append((_best(batch, 1), plain_c()))
            t_batch = min(r[0] for r in rounds)
            t_c = min(r[1] for r in rounds)
            m = min(n, 100_000)
            est.reset()
            nat, mem = est._native, est._mem  # the runtime's per-sample call itself
            ctypes_step = nat._bound_step()  # its ctypes path (the compiled call's fallback)

            def per_step():
                for i in range(m):
                    nat.step(mem, meas[i], flags[i], 0.01)

            def ctypes_per_step():
                for i in range(m):
                    ctypes_step(mem, meas[i], flags[i], 0.01)

            rows, flag_rows = list(meas[:m]), list(flags[:m])

            def per_step_rows():
                for r, f in zip(rows, flag_rows, strict=True):
                    nat.step(mem, r, f, 0.01)

            def batch_rows():  # the C batch over the same samples, for the round's load
                est.run_arrays(meas[:m], flags[:m], dt[:m])

            # the per-sample loops, the batch over the same samples and the no-op calls
            # alternate: each round sees one load
            noop_fast, noop_plain, noop_cffi = _noop_timers(tmp, m)
            step_rounds = []
            for _ in range(args.repeat):
                step_rounds.append((_best(per_step, 1) / m, _best(per_step_rows, 1) / m,
                                    noop_fast(), noop_plain(),
                                    noop_cffi() if noop_cffi else float("nan"),
                                    _best(batch_rows, 1) / m, _best(ctypes_per_step, 1) / m))
            t_step = min(r[0] for r in step_rounds) * n
            t_step_ctypes = min(r[6] for r in step_rounds) * n
            binding = "compiled" if type(nat.step).__name__ == "Caller" else "ctypes"
            t_step_rows = min(r[1] for r in step_rounds) * n
            t_noop, t_noop_plain, t_noop_cffi = (min(r[k] for r in step_rounds)
                                                 for k in (2, 3, 4))
            est.reset()

            def api_step():
                for i in range(m):
                    est.step(meas[i], 0.01, flags[i])

            t_api = _best(api_step, 1) / m * n

        ekf_flags = np.ascontiguousarray(np.tile(method_flags("ekf", has_w, has_dd), (n, 1)))
        ekf_settings = load_ekf_settings(None)
        t0 = time.perf_counter()
        with EKFEstimator(veh, settings, ekf_settings, "c", build_dir=tmp / "ekf") as ekf:
            ekf_build_s = time.perf_counter() - t0

            def ekf_batch():
                ekf.reset()
                ekf.run_arrays(meas, ekf_flags, dt)

            t_ekf_batch = _best(ekf_batch, args.repeat)
            ekf.reset()
            nat_e, mem_e = ekf._native, ekf._mem

            def ekf_step():
                for i in range(m):
                    nat_e.step(mem_e, meas[i], ekf_flags[i], 0.01)

            t_ekf_step = _best(ekf_step, 1) / m * n
            ekf_substeps = ekf.build.manifest["substeps"]["n_sub"]
        # the integrated step with the EKF as its lateral channel (lateral_channel: ekf),
        # timed against the plain integrated batch in the same rounds
        fused_settings = replace(settings, lateral_channel="ekf")
        t0 = time.perf_counter()
        with Estimator(veh, gains, fused_settings, "c", build_dir=tmp / "fused") as fused, \
                Estimator(veh, gains, settings, "c", build_dir=tmp / "build") as plain:
            fused_build_s = time.perf_counter() - t0
            fused_rounds = []
            for _ in range(args.repeat):
                fused_rounds.append((
                    _best(lambda: (fused.reset(), fused.run_arrays(meas, flags, dt)), 1),
                    _best(lambda: (plain.reset(), plain.run_arrays(meas, flags, dt)), 1)))
        ekf_ref = EKFEstimator(veh, settings, ekf_settings, "casadi")
        t_ekf_cas = _best(lambda: (ekf_ref.reset(), ekf_ref.run_arrays(
            meas[:m_cas_n(n)], ekf_flags[:m_cas_n(n)], dt[:m_cas_n(n)])), 1) / m_cas_n(n) * n

        ref = Estimator(veh, gains, settings, "casadi")
        m_cas = m_cas_n(n)
        t_cas = _best(lambda: (ref.reset(), ref.run_arrays(meas[:m_cas], flags[:m_cas],
                                                           dt[:m_cas])), 1) / m_cas * n
        fn = ref._step.function
        m_call = 2000
        mem0 = ref._step.initial_memory

        def per_call():
            mm = mem0
            for i in range(m_call):
                mm, _ = fn(mm, meas[i], flags[i], 0.01)

        t_call = _best(per_call, 1) / m_call * n


    def timing(t: float) -> dict:
        return {"seconds": t, "samples_per_s": n / t, "us_per_step": 1e6 * t / n}

    for key, t in (("c_batch", t_batch), ("per_step", t_step),
                   ("per_step_prebuilt_rows", t_step_rows), ("ctypes_per_step", t_step_ctypes),
                   ("estimator_step", t_api), ("casadi_mapaccum", t_cas),
                   ("casadi_function_per_step", t_call), ("plain_c_loop", t_c)):
        result[key] = timing(t)
    result["noop_call_us"] = 1e6 * t_noop
    result["noop_call_cdll_argtypes_us"] = 1e6 * t_noop_plain
    result["noop_call_cffi_abi_us"] = None if noop_cffi is None else 1e6 * t_noop_cffi
    result["per_step_rounds"] = {
        key: [None if r[k] != r[k] else 1e6 * r[k] for r in step_rounds]
        for k, key in enumerate(("per_step_us", "per_step_prebuilt_rows_us",
                                 "noop_call_us", "noop_call_cdll_argtypes_us",
                                 "noop_call_cffi_abi_us", "c_batch_us", "ctypes_per_step_us"))}
    # what the per-sample loop costs beyond the C step (the batch of the same round)
    result["per_step_rounds"]["per_step_minus_c_batch_us"] = [
        1e6 * (r[0] - r[5]) for r in step_rounds]
    result["per_step_rounds"]["ctypes_per_step_minus_c_batch_us"] = [
        1e6 * (r[6] - r[5]) for r in step_rounds]
    result["per_step_binding"] = binding
    result["ratio_batch_over_plain_c"] = t_batch / t_c
    result["rounds"] = {
        "c_batch_us_per_step": [1e6 * r[0] / n for r in rounds],
        "plain_c_loop_us_per_step": [1e6 * r[1] / n for r in rounds],
        "ratio_batch_over_plain_c": [r[0] / r[1] for r in rounds]}
    result["ekf"] = {"rk4_substeps": ekf_substeps, "codegen_and_compile_s": ekf_build_s,
                     "c_batch": timing(t_ekf_batch), "per_step": timing(t_ekf_step),
                     "casadi_mapaccum": timing(t_ekf_cas)}
    t_fused = min(r[0] for r in fused_rounds)
    result["ekf_lateral_channel"] = {
        "codegen_and_compile_s": fused_build_s, "c_batch": timing(t_fused),
        "ratio_over_integrated_batch": min(r[0] / r[1] for r in fused_rounds),
        "rounds_ratio": [r[0] / r[1] for r in fused_rounds]}
    result["targets"] = {
        "batch_ge_3M_samples_per_s": n / t_batch >= 3e6,
        "batch_within_1.2x_of_plain_c": t_batch / t_c <= 1.2,
        "per_step_le_2_us": 1e6 * t_step / n <= 2.0,
        "codegen_and_compile_le_10_s": result["codegen_and_compile_s"] <= 10.0,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
