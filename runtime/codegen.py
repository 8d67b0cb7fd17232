"""Generate -> build -> publish the C estimator, with a content-hash manifest.

Three separate steps, each callable on its own:

* :func:`generate` writes ``<prefix>_step.c/.h`` (CasADi code generation of the
  step Function) and ``<prefix>_batch.c`` (a small C loop over samples plus a
  one-sample wrapper and the memory initialiser) into a folder;
* :func:`build` compiles them into a shared library with the system C compiler;
* :func:`ensure_build` reuses a published build whose manifest matches the inputs
  (content hash of vehicle, gains, estimator settings, versions, compiler flags)
  and otherwise generates and builds into a temporary folder that is renamed into
  place (atomic publication).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import platform
import shutil
import subprocess
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from frictionlab.errors import FrictionlabFailure
from frictionlab.models.parameters import ObserverGains, VehicleParameters
from frictionlab.runtime.estimator import FLAG_NAMES, MEAS_NAMES, OUT_NAMES, build_step
from frictionlab.runtime.modes import MODES
from frictionlab.runtime.settings import EstimatorSettings
from frictionlab.runtime.stability import choose_substeps

log = logging.getLogger(__name__)

MANIFEST = "manifest.json"
MANIFEST_FORMAT = 1
PREFIX = "frictionlab_estimator"
CFLAGS = ("-O3", "-fPIC", "-fno-semantic-interposition", "-shared", "-std=c99")
"""-fno-semantic-interposition: with -fPIC alone GCC may not inline or optimise calls
between the exported functions (measured 1.7 vs 1.1 us per step, bench/runtime.py)."""
CASADI_INT = "long long int"
CASADI_REAL = "double"


def _version() -> str:
    from frictionlab import __version__

    return __version__


def _plain(obj: Any) -> Any:
    if hasattr(obj, "__dataclass_fields__"):  # not asdict: it deep-copies mapping proxies
        return {k: _plain(getattr(obj, k)) for k in obj.__dataclass_fields__}
    if isinstance(obj, dict) or hasattr(obj, "items"):
        return {str(k): _plain(v) for k, v in dict(obj).items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def content_hash(obj: Any) -> str:
    """sha256 of the canonical JSON of a config record (independent of its file)."""
    text = json.dumps(_plain(obj), sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def code_fingerprint() -> str:
    """sha256 of the Python sources the generated C is made from (models, runtime,
    design observer): a code change invalidates cached builds even at the same version."""
    import frictionlab.design.observer as observer_module
    import frictionlab.models as models_pkg
    import frictionlab.runtime as runtime_pkg

    files = sorted(Path(models_pkg.__file__).parent.glob("*.py"))
    files += sorted(Path(runtime_pkg.__file__).parent.glob("*.py"))
    files.append(Path(observer_module.__file__))
    digest = hashlib.sha256()
    for f in files:
        digest.update(f.name.encode())
        digest.update(f.read_bytes())
    return digest.hexdigest()


def _sha256_file(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def find_compiler() -> str:
    """The C compiler: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on PATH.

    Raises
    ------
    FrictionlabFailure
        If none is found.
    """
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return shutil.which(cand)  # type: ignore[return-value]
    raise FrictionlabFailure("no C compiler found (set CC or install gcc/clang): the estimator "
                             "is compiled to a shared library")


def _compiler_version(cc: str) -> str:
    out = subprocess.run([cc, "--version"], capture_output=True, text=True, check=False)
    return (out.stdout or out.stderr).splitlines()[0] if (out.stdout or out.stderr) else "?"


@dataclass(frozen=True)
class BuildInputs:
    """Everything a build depends on, and its key."""

    vehicle: VehicleParameters
    gains: ObserverGains
    settings: EstimatorSettings

    def hashes(self) -> dict[str, str]:
        """sha256 of each input."""
        return {"vehicle": content_hash(self.vehicle), "gains": content_hash(self.gains),
                "estimator": content_hash(self.settings)}

    def key(self, compiler: str) -> str:
        """Build key: inputs, versions, compiler and flags."""
        text = json.dumps({"inputs": self.hashes(), "frictionlab": _version(),
                           "code": code_fingerprint(),
                           "casadi": ca.__version__, "compiler": compiler,
                           "cflags": list(CFLAGS), "format": MANIFEST_FORMAT}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


def _batch_source(prefix: str, fn: ca.Function, init: np.ndarray) -> str:
    n_mem, n_meas, n_flags, n_out = (len(init), len(MEAS_NAMES), len(FLAG_NAMES),
                                     len(OUT_NAMES))
    init_c = ", ".join(repr(float(v)) for v in init)
    return f"""/* Generated by frictionlab {_version()}: batch loop around {prefix}_step. */
#include "{prefix}_step.h"

#define N_MEM {n_mem}
#define N_MEAS {n_meas}
#define N_FLAGS {n_flags}
#define N_OUT {n_out}

static const double {prefix}_initial_memory[N_MEM] = {{{init_c}}};

/* Sizes: n_mem, n_meas, n_flags, n_out. */
void {prefix}_dims(long long* dims) {{
  dims[0] = N_MEM; dims[1] = N_MEAS; dims[2] = N_FLAGS; dims[3] = N_OUT;
}}

/* Write the memory before the first sample. */
void {prefix}_init(double* mem) {{
  int i;
  for (i = 0; i < N_MEM; ++i) mem[i] = {prefix}_initial_memory[i];
}}

/* One sample: mem_next may alias mem. Returns 0 on success. */
int {prefix}_step1(const double* mem, const double* meas, const double* flags, double dt,
                   double* mem_next, double* out) {{
  const casadi_real* arg[{prefix}_step_SZ_ARG];
  casadi_real* res[{prefix}_step_SZ_RES];
  casadi_int iw[{prefix}_step_SZ_IW + 1];
  casadi_real w[{prefix}_step_SZ_W + 1];
  double next[N_MEM];
  int i, rc;
  arg[0] = mem; arg[1] = meas; arg[2] = flags; arg[3] = &dt;
  res[0] = next; res[1] = out;
  rc = {prefix}_step(arg, res, iw, w, 0);
  for (i = 0; i < N_MEM; ++i) mem_next[i] = next[i];
  return rc;
}}

/* n samples; meas is n x N_MEAS and flags n x N_FLAGS (row-major), dt has n entries,
   out is n x N_OUT; mem is updated in place. Returns 0 on success. */
int {prefix}_run(long long n, const double* meas, const double* flags, const double* dt,
                 double* mem, double* out) {{
  const casadi_real* arg[{prefix}_step_SZ_ARG];
  casadi_real* res[{prefix}_step_SZ_RES];
  casadi_int iw[{prefix}_step_SZ_IW + 1];
  casadi_real w[{prefix}_step_SZ_W + 1];
  double buf[2][N_MEM];
  long long k;
  int i, cur = 0;
  for (i = 0; i < N_MEM; ++i) buf[0][i] = mem[i];
  for (k = 0; k < n; ++k) {{
    arg[0] = buf[cur]; arg[1] = meas + k * N_MEAS; arg[2] = flags + k * N_FLAGS;
    arg[3] = dt + k;
    res[0] = buf[1 - cur]; res[1] = out + k * N_OUT;
    if ({prefix}_step(arg, res, iw, w, 0)) return 1;
    cur = 1 - cur;
  }}
  for (i = 0; i < N_MEM; ++i) mem[i] = buf[cur][i];
  return 0;
}}
"""


def _header_source(prefix: str) -> str:
    return f"""/* Generated by frictionlab {_version()}: public API of the integrated estimator. */
#ifndef {prefix.upper()}_H
#define {prefix.upper()}_H
#ifdef __cplusplus
extern "C" {{
#endif
void {prefix}_dims(long long* dims);
void {prefix}_init(double* mem);
int {prefix}_step1(const double* mem, const double* meas, const double* flags, double dt,
                   double* mem_next, double* out);
int {prefix}_run(long long n, const double* meas, const double* flags, const double* dt,
                 double* mem, double* out);
#ifdef __cplusplus
}}
#endif
#endif
"""


@dataclass(frozen=True)
class GeneratedSource:
    """Files written by :func:`generate` and the layout they implement."""

    folder: Path
    sources: tuple[str, ...]
    header: str
    memory: tuple[str, ...]
    initial_memory: tuple[float, ...]
    substeps: dict


def generate(inputs: BuildInputs, folder: Path, prefix: str = PREFIX) -> GeneratedSource:
    """Write the C sources of the estimator into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    choice = choose_substeps(inputs.vehicle, inputs.gains, inputs.settings)
    step = build_step(inputs.vehicle, inputs.gains, inputs.settings, choice.n_sub)
    fn = step.function
    named = ca.Function(f"{prefix}_step", fn.sx_in(), fn.call(fn.sx_in()),
                        fn.name_in(), fn.name_out())
    cg = ca.CodeGenerator(f"{prefix}_step", {"with_header": True, "casadi_int": CASADI_INT,
                                             "casadi_real": CASADI_REAL})
    cg.add(named)
    cg.generate(str(folder) + os.sep)
    (folder / f"{prefix}_batch.c").write_text(_batch_source(prefix, named, step.initial_memory))
    (folder / f"{prefix}.h").write_text(_header_source(prefix))
    return GeneratedSource(folder, (f"{prefix}_step.c", f"{prefix}_batch.c"), f"{prefix}.h",
                           step.memory, tuple(float(v) for v in step.initial_memory),
                           asdict(choice))


def library_name(prefix: str = PREFIX) -> str:
    """File name of the shared library on this platform."""
    ext = {"Darwin": ".dylib", "Windows": ".dll"}.get(platform.system(), ".so")
    return f"lib{prefix}{ext}"


def build(src: GeneratedSource, prefix: str = PREFIX) -> Path:
    """Compile the generated sources into ``folder/lib<prefix>.so``.

    Raises
    ------
    FrictionlabFailure
        If no compiler is found or compilation fails (with the compiler's message).
    """
    cc = find_compiler()
    out = src.folder / library_name(prefix)
    cmd = [cc, *CFLAGS, "-o", str(out), *[str(src.folder / s) for s in src.sources], "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise FrictionlabFailure(f"compiling the estimator failed ({' '.join(cmd)}):\n"
                                 f"{proc.stderr.strip()[:2000]}")
    return out


def _manifest(inputs: BuildInputs, src: GeneratedSource, lib: Path, cc: str,
              timings: dict) -> dict:
    prefix = src.sources[0].removesuffix("_step.c")
    return {
        "format": MANIFEST_FORMAT,
        "build_key": inputs.key(cc),
        "inputs_sha256": inputs.hashes(),
        "frictionlab_version": _version(),
        "code_sha256": code_fingerprint(),
        "casadi_version": ca.__version__,
        "compiler": {"path": cc, "version": _compiler_version(cc), "flags": list(CFLAGS)},
        "types": {"casadi_int": CASADI_INT, "casadi_real": CASADI_REAL},
        "platform": f"{platform.system()}-{platform.machine()}",
        "library": {"file": lib.name, "sha256": _sha256_file(lib)},
        "sources": list(src.sources) + [src.header, f"{prefix}_step.h"],
        "functions": {name: f"{prefix}_{name}" for name in ("step", "step1", "run", "init",
                                                           "dims")},
        "layout": {"memory": list(src.memory), "measurements": list(MEAS_NAMES),
                   "flags": list(FLAG_NAMES), "outputs": list(OUT_NAMES),
                   "modes": list(MODES)},
        "initial_memory": list(src.initial_memory),
        "substeps": src.substeps,
        "timings_s": timings,
    }


def read_manifest(folder: Path) -> dict | None:
    """The manifest of a build folder, or None if there is none or it is unreadable."""
    path = Path(folder) / MANIFEST
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def manifest_matches(manifest: dict | None, inputs: BuildInputs, cc: str,
                     folder: Path) -> bool:
    """True if a manifest describes a build of these inputs whose library is intact."""
    if not manifest or manifest.get("build_key") != inputs.key(cc):
        return False
    lib = Path(folder) / manifest.get("library", {}).get("file", "")
    return lib.is_file() and _sha256_file(lib) == manifest["library"].get("sha256")


@dataclass(frozen=True)
class BuildInfo:
    """A published build: its folder, manifest and whether it was reused."""

    folder: Path
    manifest: dict
    reused: bool

    @property
    def library(self) -> Path:
        """Path of the shared library."""
        return self.folder / self.manifest["library"]["file"]


def default_cache_dir() -> Path:
    """Folder of cached builds: ``$FRICTIONLAB_CACHE`` or ``~/.cache/frictionlab/estimators``."""
    env = os.environ.get("FRICTIONLAB_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "frictionlab" / "estimators"


def ensure_build(inputs: BuildInputs, folder: Path | None = None) -> BuildInfo:
    """Reuse the build in ``folder`` if its manifest matches, else generate and build it.

    Without ``folder`` the build goes to :func:`default_cache_dir` under its key.
    Publication is atomic: everything is built in a temporary sibling folder that
    replaces ``folder`` by a rename only once the library and manifest exist.
    """
    cc = find_compiler()
    if folder is None:
        folder = default_cache_dir() / inputs.key(cc)[:16]
    folder = Path(folder)
    manifest = read_manifest(folder)
    if manifest_matches(manifest, inputs, cc, folder):
        log.info("reusing estimator build %s", folder)
        return BuildInfo(folder, manifest, True)
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    tmp.chmod(0o755)  # mkdtemp makes it private; a published build is readable
    try:
        t0 = time.perf_counter()
        src = generate(inputs, tmp)
        t1 = time.perf_counter()
        lib = build(src)
        t2 = time.perf_counter()
        manifest = _manifest(inputs, src, lib, cc, {"generate": t1 - t0, "compile": t2 - t1})
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
        if folder.exists():
            trash = Path(tempfile.mkdtemp(prefix=f".{folder.name}.old.", dir=folder.parent))
            os.replace(folder, trash / "old")
            os.replace(tmp, folder)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.replace(tmp, folder)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    log.info("built estimator in %s (generate %.2f s, compile %.2f s)", folder,
             manifest["timings_s"]["generate"], manifest["timings_s"]["compile"])
    return BuildInfo(folder, manifest, False)
