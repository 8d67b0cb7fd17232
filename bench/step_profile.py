"""Where the time of one estimator step goes (prints JSON).

Each piece of the integrated step is generated as C on its own, compiled with the
build's flags and timed in a C loop of ``--calls`` evaluations at a representative
operating point (inputs taken from the ``daily_driving`` scenario): the whole step, the
glitch gate, the lateral plant of Eq. 36 (evaluated four times per sample by RK4), the
Eq. 16 gain (Jacobians of the plant, evaluated once per sample), and the step without
the gate.  CasADi's instruction count of each piece is reported beside its time; "rest"
is what the named pieces do not explain (filters, aligning-moment sensor, window
maximum, both RLS, switching).

Usage: ``python bench/step_profile.py [--gains NAME] [--calls N]``
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np

from frictionlab.commands.codegen import load_estimator_settings
from frictionlab.config import load_gains, load_vehicle
from frictionlab.models.lateral_plant import WheelInputs, lateral_model, wheel_loads
from frictionlab.models.observer_gain import observer_gain_matrix
from frictionlab.runtime.codegen import CFLAGS, find_compiler
from frictionlab.runtime.estimator import build_step
from frictionlab.runtime.gate import gate_memory_names, glitch_gate
from frictionlab.runtime.layout import MEAS_NAMES
from frictionlab.runtime.stability import choose_substeps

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


def _time_c(fn: ca.Function, inputs: list[np.ndarray], calls: int, folder: Path) -> float:
    """Seconds per evaluation of ``fn`` as generated C (best of three loops)."""
    named = ca.Function("piece", fn.sx_in(), fn.call(fn.sx_in()))
    cg = ca.CodeGenerator("piece", {"with_header": True, "casadi_int": "long long int"})
    cg.add(named)
    cg.generate(str(folder) + "/")
    sizes_in = ", ".join(str(named.nnz_in(i)) for i in range(named.n_in()))
    sizes_out = ", ".join(str(named.nnz_out(i)) for i in range(named.n_out()))
    (folder / "harness.c").write_text(HARNESS.replace("N_IN_SIZES", sizes_in)
                                      .replace("N_OUT_SIZES", sizes_out))
    exe = folder / "piece"
    cflags = [f for f in CFLAGS if f not in ("-shared", "-fPIC")]
    subprocess.run([find_compiler(), *cflags, "-o", str(exe), str(folder / "piece.c"),
                    str(folder / "harness.c"), "-lm"], check=True)
    flat = np.concatenate([np.asarray(x, dtype=float).ravel() for x in inputs])
    (folder / "in.bin").write_bytes(flat.tobytes())
    best = min(float(subprocess.run([str(exe), str(calls), str(folder / "in.bin")],
                                    capture_output=True, text=True, check=True).stdout)
               for _ in range(3))
    return best / calls


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gains", default="designed_jaguar_s_type")
    ap.add_argument("--calls", type=int, default=200_000)
    args = ap.parse_args()
    veh, gains = load_vehicle("jaguar_s_type"), load_gains(args.gains)
    cfg = load_estimator_settings(None)
    n_sub = choose_substeps(veh, gains, cfg).n_sub
    step = build_step(veh, gains, cfg, n_sub)
    plain = build_step(veh, gains, replace(cfg, glitch_gate=False), n_sub)

    # a representative sample: 20 m/s in a gentle left turn, memory after a few steps
    meas = np.zeros(len(MEAS_NAMES))
    vals = {"vx": 20.0, "ay": 2.0, "r": 0.1, "delta": 0.03, "tau_s": 10.0, "tau_m": 20.0}
    for name, v in vals.items():
        meas[MEAS_NAMES.index(name)] = v
    for wname in ("omega_fl", "omega_fr", "omega_rl", "omega_rr"):
        meas[MEAS_NAMES.index(wname)] = 20.0 / veh.wheel_radius
    flags = np.array([1, 1, 1, 1, 1, 0, 0, 0], dtype=float)
    mem = step.initial_memory.copy()
    for _ in range(50):
        mem, _out = step.function(mem, meas, flags, 0.01)
        mem = np.asarray(mem).ravel()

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
    gate_mem = mem[-n_gate:]
    gate_in = [meas, gate_mem[:n_m], gate_mem[n_m:2 * n_m], gate_mem[2 * n_m:3 * n_m],
               gate_mem[-1:], [0.01]]

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        pieces = {}
        for name, fn, inputs in (
                ("step", step.function, [mem, meas, flags, [0.01]]),
                ("step_without_gate", plain.function, [plain.initial_memory, meas, flags,
                                                       [0.01]]),
                ("gate", gate, gate_in),
                ("lateral_plant", plant, [[v] for v in plant_in]),
                ("gain_eq16", gain, [[v] for v in plant_in])):
            d = root / name
            d.mkdir()
            pieces[name] = {"us": 1e6 * _time_c(fn, inputs, args.calls, d),
                            "instructions": int(fn.n_instructions())}
    rk4_plant = 4 * n_sub * pieces["lateral_plant"]["us"]
    named = pieces["gate"]["us"] + rk4_plant + pieces["gain_eq16"]["us"]
    result = {"gains": args.gains, "rk4_substeps": n_sub, "calls": args.calls,
              "pieces": pieces,
              "shares_of_step": {
                  "gate": pieces["gate"]["us"] / pieces["step"]["us"],
                  "rk4_plant_evaluations": rk4_plant / pieces["step"]["us"],
                  "gain_eq16": pieces["gain_eq16"]["us"] / pieces["step"]["us"],
                  "rest": max(0.0, 1.0 - named / pieces["step"]["us"])}}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
