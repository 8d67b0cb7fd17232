"""Where the time of one estimator step goes (prints JSON).

The integrated step is a switch: ``decide`` (the glitch gate and the mode decision)
picks one of the SX branches of :data:`~frictionlab.runtime.estimator.BRANCHES`, which
evaluates what its mode needs (:func:`~frictionlab.runtime.estimator.build_step`).  This
bench generates C for the whole step and for each part on its own, compiles it with the
build's flags and times it:

* ``logs``: the whole step over a scenario log in a C loop (the batch path without
  ctypes), per sample, with the share of samples each branch served (``daily_driving``
  never uses the lateral observer; ``lateral_excitation`` does);
* ``pieces``: each part in a C loop of ``--calls`` evaluations at a sample of the log that
  its branch served (``decide``, the gate alone, each branch), and the two pieces of the
  lateral branch that dominated the step before it was split: the lateral plant of Eq. 36
  (evaluated four times per sample by RK4) and the Eq. 16 gain (its Jacobians, once per
  sample).  CasADi's instruction count of each part is reported beside its time, and of
  an SX part the C library calls it makes per evaluation (``libm``: ``tan``, ``cos``,
  ``tanh``, ... by name; ``sqrt`` is an instruction, counted too);
* ``shares``: per log, the time of ``decide`` and of each branch weighted by how often the
  branch ran, as fractions of the measured step;
* ``ablations``: the step over ``daily_driving`` as built, without the glitch gate, with
  one plant evaluation per sample in place of RK4's four (explicit Euler substituted for
  the measurement only: its outputs differ), and with both, in interleaved rounds: what
  the features cost, and what a step of 3 M samples/s would have to give up.

Usage: ``python bench/step_profile.py [--gains NAME] [--calls N] [--ablation-rounds N]``
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import subprocess
import tempfile
from pathlib import Path
from unittest import mock

import casadi as ca
import numpy as np

from frictionlab.commands.codegen import load_estimator_settings
from frictionlab.config import load_gains, load_vehicle
from frictionlab.models.lateral_plant import WheelInputs, lateral_model, wheel_loads
from frictionlab.models.observer_gain import observer_gain_matrix
from frictionlab.runtime import estimator
from frictionlab.runtime.api import measurement_matrix, method_flags
from frictionlab.runtime.codegen import CFLAGS, find_compiler
from frictionlab.runtime.estimator import BRANCHES, build_step
from frictionlab.runtime.gate import gate_memory_names, glitch_gate
from frictionlab.runtime.layout import MEAS_NAMES
from frictionlab.runtime.stability import choose_substeps
from frictionlab.simulator.api import load_simulator_settings, simulate

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "piece.h"
static const int n_in[] = {N_IN_SIZES}, n_out[] = {N_OUT_SIZES};
int main(int argc, char** argv) {
  static double in[4096], out[4096];
  const casadi_real* arg[piece_SZ_ARG + 1];
  casadi_real* res[piece_SZ_RES + 1];
  casadi_int iw[piece_SZ_IW + 1];
  casadi_real w[piece_SZ_W + 1];
  long n = atol(argv[1]), k;
  int i, off = 0;
  FILE* f = fopen(argv[2], "rb");
  size_t got = fread(in, sizeof(double), 4096, f);
  struct timespec a, b;
  (void)argc; (void)got;
  for (i = 0; i < (int)(sizeof n_in / sizeof n_in[0]); ++i) {
    arg[i] = in + off; off += n_in[i];
  }
  off = 0;
  for (i = 0; i < (int)(sizeof n_out / sizeof n_out[0]); ++i) {
    res[i] = out + off; off += n_out[i];
  }
  clock_gettime(CLOCK_MONOTONIC, &a);
  /* feed a trace of the output back so the loop cannot be optimised away */
  for (k = 0; k < n; ++k) { piece(arg, res, iw, w, 0); in[0] += 1e-15 * out[0]; }
  clock_gettime(CLOCK_MONOTONIC, &b);
  printf("%.9f\n", (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec));
  return 0;
}
"""

LOG_LOOP = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "piece.h"
#define N_MEM N_MEM_SIZE
int main(int argc, char** argv) {
  long long n = atoll(argv[1]), k;
  FILE* f = fopen(argv[2], "rb");
  double* mem0 = malloc(sizeof(double) * N_MEM);
  double* meas = malloc(sizeof(double) * n * 13);
  double* flags = malloc(sizeof(double) * n * 8);
  double* dt = malloc(sizeof(double) * n);
  double* out = malloc(sizeof(double) * n * 7);
  double buf[2][N_MEM];
  const casadi_real* arg[piece_SZ_ARG + 1];
  casadi_real* res[piece_SZ_RES + 1];
  casadi_int iw[piece_SZ_IW + 1];
  casadi_real w[piece_SZ_W + 1];
  struct timespec a, b;
  int i, cur = 0;
  size_t got = fread(mem0, 8, N_MEM, f) + fread(meas, 8, n * 13, f) + fread(flags, 8, n * 8, f)
               + fread(dt, 8, n, f);
  (void)argc; (void)got;
  for (i = 0; i < N_MEM; ++i) buf[0][i] = mem0[i];
  clock_gettime(CLOCK_MONOTONIC, &a);
  for (k = 0; k < n; ++k) {
    arg[0] = buf[cur]; arg[1] = meas + k * 13; arg[2] = flags + k * 8; arg[3] = dt + k;
    res[0] = buf[1 - cur]; res[1] = out + k * 7;
    if (piece(arg, res, iw, w, 0)) return 1;
    cur = 1 - cur;
  }
  clock_gettime(CLOCK_MONOTONIC, &b);
  printf("%.9f %.9g\n", (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec), out[(n - 1) * 7]);
  return 0;
}
"""


LIBM_OPS = ("sin", "cos", "tan", "tanh", "exp", "log", "atan", "atan2", "asin", "acos",
            "sinh", "cosh", "expm1", "log1p", "pow", "sqrt")
"""Operations that the generated C evaluates through the C math library (``sqrt`` is an
instruction on x86-64, counted as well)."""


def _libm_calls(fn: ca.Function) -> dict[str, int]:
    """Calls per evaluation of an SX Function, by C math function name (empty for MX)."""
    if not fn.is_a("SXFunction"):
        return {}
    codes = {getattr(ca, f"OP_{n.upper()}"): n for n in LIBM_OPS if hasattr(ca, f"OP_{n.upper()}")}
    counts: dict[str, int] = {}
    for k in range(fn.n_instructions()):
        name = codes.get(fn.instruction_id(k))
        if name:
            counts[name] = counts.get(name, 0) + 1
    return dict(sorted(counts.items()))


def _generate(fn: ca.Function, folder: Path) -> ca.Function:
    """Write ``fn`` as ``piece.c/.h`` into ``folder`` (an MX step keeps its calls)."""
    args = fn.mx_in() if fn.is_a("MXFunction") else fn.sx_in()
    named = ca.Function("piece", args, fn.call(args, True, False))
    cg = ca.CodeGenerator("piece", {"with_header": True, "casadi_int": "long long int"})
    cg.add(named)
    cg.generate(str(folder) + "/")
    return named


def _compile(folder: Path, main_c: str) -> Path:
    (folder / "main.c").write_text(main_c)
    exe = folder / "piece"
    cflags = [f for f in CFLAGS if f not in ("-shared", "-fPIC")]
    subprocess.run([find_compiler(), *cflags, "-o", str(exe), str(folder / "piece.c"),
                    str(folder / "main.c"), "-lm"], check=True)
    return exe


def _time_c(fn: ca.Function, inputs: list[np.ndarray], calls: int, folder: Path) -> float:
    """Seconds per evaluation of ``fn`` as generated C at fixed inputs (best of three)."""
    named = _generate(fn, folder)
    sizes_in = ", ".join(str(named.nnz_in(i)) for i in range(named.n_in()))
    sizes_out = ", ".join(str(named.nnz_out(i)) for i in range(named.n_out()))
    exe = _compile(folder, HARNESS.replace("N_IN_SIZES", sizes_in)
                   .replace("N_OUT_SIZES", sizes_out))
    flat = np.concatenate([np.asarray(x, dtype=float).ravel() for x in inputs])
    (folder / "in.bin").write_bytes(flat.tobytes())
    best = min(float(subprocess.run([str(exe), str(calls), str(folder / "in.bin")],
                                    capture_output=True, text=True, check=True).stdout)
               for _ in range(3))
    return best / calls


def _log_timer(fn: ca.Function, mem0: np.ndarray, meas: np.ndarray, flags: np.ndarray,
               dt: np.ndarray, folder: Path):
    """A timer of the step ``fn`` run over a log in a C loop: a function giving the
    seconds per sample of one pass."""
    _generate(fn, folder)
    exe = _compile(folder, LOG_LOOP.replace("N_MEM_SIZE", str(len(mem0))))
    data = folder / "log.bin"
    with open(data, "wb") as fh:
        for a in (mem0, meas, flags, dt):
            np.ascontiguousarray(a, dtype=float).tofile(fh)
    cmd = [str(exe), str(len(dt)), str(data)]
    return lambda: float(subprocess.run(cmd, capture_output=True, text=True,
                                        check=True).stdout.split()[0]) / len(dt)


def _time_log(fn: ca.Function, mem0: np.ndarray, meas: np.ndarray, flags: np.ndarray,
              dt: np.ndarray, folder: Path, repeat: int = 3) -> float:
    """Seconds per sample of the step ``fn`` run over a log in a C loop (best of
    ``repeat``)."""
    timer = _log_timer(fn, mem0, meas, flags, dt, folder)
    return min(timer() for _ in range(repeat))


def _explicit_euler(rhs, z, dt, n_sub):
    """One right-hand-side evaluation per sample (``n_sub`` ignored): the ablation's
    stand-in for RK4, not an integrator the estimator offers."""
    return z + dt * rhs(z)


def _ablations(veh, gains, cfg, n_sub: int, scenario: str, rounds: int, root: Path) -> dict:
    """The step of ``scenario`` in a C loop as built, and without what costs most: the
    glitch gate (``glitch_gate: false``, a setting), three of the four plant
    evaluations of RK4 (explicit Euler substituted while the step is built: its outputs
    differ, so it only tells what one plant evaluation per sample would cost), and both.
    The variants run in interleaved rounds (the machine's load moves by up to 2x within
    minutes); min and median us per sample."""
    meas, flags, dt = _scenario(veh, scenario)
    no_gate = dataclasses.replace(cfg, glitch_gate=False)
    variants = {}
    for name, settings, euler in (("as_built", cfg, False), ("glitch_gate_off", no_gate, False),
                                  ("one_plant_evaluation", cfg, True),
                                  ("glitch_gate_off_and_one_plant_evaluation", no_gate, True)):
        with mock.patch.object(estimator, "rk4", _explicit_euler) if euler else \
                contextlib.nullcontext():
            step = build_step(veh, gains, settings, n_sub)
        folder = root / f"ablation_{name}"
        folder.mkdir()
        variants[name] = _log_timer(step.function, step.initial_memory, meas, flags, dt, folder)
    times: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(rounds):
        for name, timer in variants.items():
            times[name].append(1e6 * timer())
    out = {"scenario": scenario, "rounds": rounds}
    for name, ts in times.items():
        out[name] = {"us_min": min(ts), "us_median": float(np.median(ts)),
                     "samples_per_s_at_min": 1e6 / min(ts)}
    return out


def _scenario(veh, name: str):
    """``(meas, flags, dt)`` of a simulated scenario, method ``integrated``."""
    log = simulate(veh, name, load_simulator_settings()).log
    meas, has_w, has_dd = measurement_matrix(log)
    flags = np.tile(method_flags("integrated", has_w, has_dd), (len(meas), 1))
    return meas, flags, np.full(len(meas), 0.01)


def _trace(step, meas, flags, dt):
    """Memory before each sample and the branch that served it (CasADi)."""
    n = len(dt)
    mem = np.asarray(step.function.mapaccum(n)(step.initial_memory, meas.T, flags.T, dt)[0])
    before = np.column_stack([step.initial_memory, mem[:, :-1]])
    index, context = step.parts["decide"].map(n)(before, meas.T, flags.T, dt)
    return before.T, np.asarray(index).ravel().astype(int), np.asarray(context).T


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gains", default="designed_jaguar_s_type")
    ap.add_argument("--calls", type=int, default=200_000)
    ap.add_argument("--ablation-rounds", type=int, default=9,
                    help="interleaved rounds of the ablation timings (0: none)")
    args = ap.parse_args()
    veh, gains = load_vehicle("jaguar_s_type"), load_gains(args.gains)
    cfg = load_estimator_settings(None)
    n_sub = choose_substeps(veh, gains, cfg).n_sub
    step = build_step(veh, gains, cfg, n_sub)

    sx = [ca.SX.sym(n) for n in ("x", "th", "vx", "r", "d", "dd", "ax", "ay")]
    kap = [ca.SX.sym(f"kappa_{i}") for i in range(4)]
    wheels = WheelInputs(tuple(kap), wheel_loads(veh, sx[6], sx[7], cfg.load_transfer))
    f, h = lateral_model(*sx[:6], wheels, veh)
    plant = ca.Function("plant", [*sx, *kap], [f, h], {"cse": True})
    z = ca.vertcat(sx[0], sx[1])
    gain = ca.Function("gain", [*sx, *kap], [observer_gain_matrix(
        gains.l1_form, gains.k1, gains.k2, gains.k3, gains.k4, ca.jacobian(h, z),
        ca.jacobian(f, sx[0]))], {"cse": True})
    plant_in = [0.01, 0.9, 20.0, 0.1, 0.03, 0.0, 0.0, 2.0, 0.0, 0.0, 0.004, 0.004]
    n_m = len(MEAS_NAMES)
    g_m = ca.SX.sym("meas", n_m)
    g_held, g_count, g_scale = (ca.SX.sym(n, n_m) for n in ("held", "count", "scale"))
    g_samples, g_dt = ca.SX.sym("samples"), ca.SX.sym("dt")
    gate = ca.Function("gate", [g_m, g_held, g_count, g_scale, g_samples, g_dt],
                       list(glitch_gate(g_m, g_held, g_count, g_scale, g_samples, g_dt, 0.0,
                                        cfg)), {"cse": True})
    n_gate = len(gate_memory_names())

    result: dict = {"gains": args.gains, "rk4_substeps": n_sub, "calls": args.calls,
                    "branches": list(BRANCHES), "logs": {}, "pieces": {}, "shares": {}}
    samples: dict[str, tuple] = {}  # a served sample of each branch
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for scenario in ("daily_driving", "lateral_excitation"):
            meas, flags, dt = _scenario(veh, scenario)
            before, index, context = _trace(step, meas, flags, dt)
            d = root / f"log_{scenario}"
            d.mkdir()
            us = 1e6 * _time_log(step.function, step.initial_memory, meas, flags, dt, d)
            share = {b: float(np.mean(index == i)) for i, b in enumerate(BRANCHES)}
            result["logs"][scenario] = {"samples": len(dt), "us_per_sample": us,
                                        "branch_share": share}
            for i, b in enumerate(BRANCHES):
                hits = np.flatnonzero(index == i)
                if b not in samples and len(hits):
                    k = hits[len(hits) // 2]
                    samples[b] = (before[k], meas[k], flags[k], dt[k:k + 1], context[k])
        mem, meas1, flags1, dt1, _ctx = samples.get("other", samples["general"])
        gate_mem = mem[-n_gate:]
        timed = [("step", step.function, [mem, meas1, flags1, dt1]),
                 ("decide", step.parts["decide"], [mem, meas1, flags1, dt1]),
                 ("gate", gate, [meas1, gate_mem[:n_m], gate_mem[n_m:2 * n_m],
                                 gate_mem[2 * n_m:3 * n_m], gate_mem[-1:], dt1]),
                 ("lateral_plant", plant, [[v] for v in plant_in]),
                 ("gain_eq16", gain, [[v] for v in plant_in])]
        for b, (mem, _meas, flags1, dt1, ctx) in samples.items():
            timed.append((f"branch_{b}", step.parts[b], [mem, flags1, dt1, ctx]))
        for name, fn, inputs in timed:
            d = root / name
            d.mkdir()
            result["pieces"][name] = {"us": 1e6 * _time_c(fn, inputs, args.calls, d),
                                      "instructions": int(fn.n_instructions()),
                                      "libm": _libm_calls(fn)}
        if args.ablation_rounds > 0:
            result["ablations"] = _ablations(veh, gains, cfg, n_sub, "daily_driving",
                                             args.ablation_rounds, root)
    pieces = result["pieces"]
    for scenario, rec in result["logs"].items():
        served = {b: s * pieces[f"branch_{b}"]["us"] for b, s in rec["branch_share"].items()
                  if s > 0 and f"branch_{b}" in pieces}
        total = rec["us_per_sample"]
        result["shares"][scenario] = {
            "decide": pieces["decide"]["us"] / total,
            "of_which_gate": pieces["gate"]["us"] / total,
            **{f"branch_{b}": t / total for b, t in served.items()},
            "rest": max(0.0, 1.0 - (pieces["decide"]["us"] + sum(served.values())) / total)}
    lateral = pieces.get("branch_lateral")
    if lateral:
        result["shares"]["within_branch_lateral"] = {
            "rk4_plant_evaluations": 4 * n_sub * pieces["lateral_plant"]["us"] / lateral["us"],
            "gain_eq16": pieces["gain_eq16"]["us"] / lateral["us"]}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
