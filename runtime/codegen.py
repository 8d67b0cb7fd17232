"""Generate -> build -> publish the C estimator, with a content-hash manifest.

Three separate steps, each callable on its own:

* :func:`generate` writes ``<prefix>_step.c/.h`` (CasADi code generation of the
  step Function of any :class:`~frictionlab.runtime.step.StepSpec`: the integrated
  estimator or the EKF) and ``<prefix>_batch.c`` (a small C loop over samples plus a
  one-sample wrapper and the memory initialiser) into a folder;
* :func:`build` compiles them into a shared library with the system C compiler;
* :func:`ensure_build` reuses a published build whose manifest matches the inputs
  (the kind of step, content hash of vehicle, gains or EKF settings, estimator
  settings, versions, compiler flags, platform -- not the compiler, so reuse needs
  none) and otherwise generates and builds into a temporary folder, published once
  complete: renamed into place if the folder is missing, else its files moved into
  the existing folder, manifest last.

Folder policy (docs/deploy.md): a build folder carries the marker
:data:`frictionlab.output_files.MARKER`.  A missing or empty folder is built; a folder
with a matching manifest and intact library is reused; a library whose sha256 differs
from its manifest is refused (:class:`~frictionlab.runtime.native.LibraryModifiedError`,
a :class:`FrictionlabFailure`: exit code 1, as when loading it), a malformed manifest
too (:class:`~frictionlab.runtime.native.LibraryMismatchError`, exit code 2); the
tool's own build for other inputs (or without manifest) is rebuilt with a notice
(:attr:`BuildInfo.notice`), keeping any file the tool did not write; any other
non-empty folder is refused (:class:`~frictionlab.output_files.OutputFolderError`)
and left untouched.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import platform
import shutil
import subprocess
import time
from dataclasses import dataclass, fields
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _dist_version
from pathlib import Path

from frictionlab.errors import FrictionlabFailure
from frictionlab.io.output_files import (
    MARKER,
    OutputFolderError,
    clean_stale_temps,
    make_temp_dir,
    owner_kind,
    write_marker,
    write_text_atomic,
)
from frictionlab.io.version import __version__
from frictionlab.runtime.layout import FLAG_NAMES, MEAS_NAMES, OUT_NAMES
from frictionlab.runtime.modes import MODES
from frictionlab.runtime.native import LibraryMismatchError, check_manifest, library_modified
from frictionlab.runtime.step import StepInputs, StepSpec, content_hash  # noqa: F401 - re-export
from frictionlab.runtime.toolchain import default_cache_dir, find_compiler  # noqa: F401 - re-export

log = logging.getLogger(__name__)

MANIFEST = "manifest.json"
MANIFEST_FORMAT = 1
PREFIX = "frictionlab_estimator"
CFLAGS = ("-O3", "-fPIC", "-fno-semantic-interposition", "-ffinite-math-only", "-shared",
          "-std=c99")
"""-fno-semantic-interposition: with -fPIC alone GCC may not inline or optimise calls
between the exported functions (measured 1.7 vs 1.1 us per step, bench/runtime.py).
-ffinite-math-only: the step's inputs are clipped to finite ranges and every division
in it is guarded, so no NaN or infinity arises inside (the C API requires finite
inputs); the flag lets the compiler turn CasADi's 250 ``fmin``/``fmax`` calls into the
processor's min/max instructions instead of NaN-aware libm calls (0.75 -> 0.48 us per
step, ``bench/step_profile.py``).  Outputs equal the CasADi backend's within 1e-9
(tested; in fact bit for bit on the packaged configs).  Measured and not added:
``-fno-math-errno``, ``-fno-trapping-math``, ``-fno-signed-zeros`` (no gain beyond the
noise, and every flag enters the build key); ``-ffast-math`` (about 9 % faster, but its
reassociation makes C differ from CasADi, by 5e-15 relative on ``daily_driving``); no
``-march``/``-mtune``: a build is keyed by platform, not by processor, and must run on
any machine of its platform (docs/deploy.md, "Speed of the step")."""
CASADI_INT = "long long int"
CASADI_REAL = "double"


def _version() -> str:
    return __version__


def _casadi_version() -> str:
    """CasADi's version without importing it (a reused build needs no CasADi); the
    module's own version when no distribution metadata says it (a source build on the
    path)."""
    try:
        return _dist_version("casadi")
    except PackageNotFoundError:
        import casadi

        return casadi.__version__


def code_fingerprint() -> str:
    """sha256 of the Python sources the generated C is made from (models, runtime): a
    code change invalidates cached builds even at the same version."""
    import frictionlab.models as models_pkg
    import frictionlab.runtime as runtime_pkg

    files = sorted(Path(models_pkg.__file__).parent.glob("*.py"))
    files += sorted(Path(runtime_pkg.__file__).parent.glob("*.py"))
    digest = hashlib.sha256()
    for f in files:
        digest.update(f.name.encode())
        digest.update(f.read_bytes())
    return digest.hexdigest()


def _sha256_file(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _platform() -> str:
    return f"{platform.system()}-{platform.machine()}"


def _compiler_version(cc: str) -> str:
    out = subprocess.run([cc, "--version"], capture_output=True, text=True, check=False)
    return (out.stdout or out.stderr).splitlines()[0] if (out.stdout or out.stderr) else "?"


@dataclass(frozen=True)
class BuildInputs(StepInputs):
    """Everything a build depends on, and its key.

    The fields of :class:`~frictionlab.runtime.step.StepInputs`: ``vehicle``, ``gains``,
    ``settings``, ``kind`` (``"integrated"``, the default, or ``"ekf"``) and ``ekf``
    (the EKF's noise settings; they enter the key of an ``ekf`` build).
    """

    @classmethod
    def of(cls, inputs: StepInputs) -> BuildInputs:
        """The build inputs of a step's inputs (the same fields)."""
        if isinstance(inputs, cls):
            return inputs
        return cls(**{f.name: getattr(inputs, f.name) for f in fields(StepInputs)})

    def key(self, compiler: str | None = None) -> str:
        """Build key: kind of step, inputs, versions, model code, flags, types, platform.

        Not the compiler (``compiler`` is accepted and ignored, for old callers): a
        prebuilt library is reused on a machine without a compiler, and ``CC=gcc``
        reuses a ``cc`` build. The compiler is recorded in the manifest as information.
        """
        text = json.dumps({"kind": self.kind, "inputs": self.hashes(),
                           "frictionlab": _version(),
                           "code": code_fingerprint(), "casadi": _casadi_version(),
                           "cflags": list(CFLAGS), "format": MANIFEST_FORMAT,
                           "types": [CASADI_INT, CASADI_REAL], "platform": _platform()},
                          sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


def _batch_source(prefix: str, spec: StepSpec) -> str:
    n_mem, n_meas, n_flags, n_out = (len(spec.initial_memory), len(spec.measurements),
                                     len(spec.flags), len(spec.outputs))
    init_c = ", ".join(repr(float(v)) for v in spec.initial_memory)
    return f"""/* Generated by frictionlab {_version()}: batch loop around {prefix}_step
   ({_KIND_TEXT[spec.kind]}). */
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

/* {prefix}_step1 with its arguments in one array p = {{mem, meas, flags, &dt, mem_next,
   out}}: for bindings whose cost grows with the argument count (Python ctypes). */
int {prefix}_step1p(double* const* p) {{
  return {prefix}_step1(p[0], p[1], p[2], *p[3], p[4], p[5]);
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


_KIND_TEXT = {"integrated": "the integrated estimator", "ekf": "the EKF baseline",
              "ekf_force": "the force-only EKF"}


def _header_source(prefix: str, kind: str = "integrated") -> str:
    return f"""/* Generated by frictionlab {_version()}: public API of {_KIND_TEXT[kind]}. */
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
int {prefix}_step1p(double* const* p);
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
    kind: str = "integrated"


def generate(inputs: StepInputs, folder: Path, prefix: str = PREFIX,
             step: StepSpec | None = None) -> GeneratedSource:
    """Write the C sources of a step into ``folder``.

    ``step``: the step built from ``inputs`` if the caller has it (else it is built here).
    """
    import casadi as ca

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if step is None:
        step = inputs.build_step()
    elif step.kind != inputs.kind:
        raise ValueError(f"a {step.kind} step for {inputs.kind} inputs")
    fn = step.function
    # the step under the library's name; an MX step (the integrated one: a switch over
    # SX branches) keeps its calls, which evaluating it on SX would inline into one
    # expression that computes every branch
    args = fn.mx_in() if fn.is_a("MXFunction") else fn.sx_in()
    named = ca.Function(f"{prefix}_step", args, fn.call(args, True, False),
                        fn.name_in(), fn.name_out())
    cg = ca.CodeGenerator(f"{prefix}_step", {"with_header": True, "casadi_int": CASADI_INT,
                                             "casadi_real": CASADI_REAL})
    cg.add(named)
    cg.generate(str(folder) + os.sep)
    (folder / f"{prefix}_batch.c").write_text(_batch_source(prefix, step))
    (folder / f"{prefix}.h").write_text(_header_source(prefix, step.kind))
    return GeneratedSource(folder, (f"{prefix}_step.c", f"{prefix}_batch.c"), f"{prefix}.h",
                           step.memory, tuple(float(v) for v in step.initial_memory),
                           dict(step.substeps), step.kind)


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
        "kind": inputs.kind,
        "build_key": inputs.key(),
        "inputs_sha256": inputs.hashes(),
        "frictionlab_version": _version(),
        "code_sha256": code_fingerprint(),
        "casadi_version": _casadi_version(),
        "compiler": {"path": cc, "version": _compiler_version(cc), "flags": list(CFLAGS)},
        "types": {"casadi_int": CASADI_INT, "casadi_real": CASADI_REAL},
        "platform": _platform(),
        "library": {"file": lib.name, "sha256": _sha256_file(lib)},
        "sources": list(src.sources) + [src.header, f"{prefix}_step.h"],
        "functions": {name: f"{prefix}_{name}" for name in ("step", "step1", "run", "init",
                                                           "dims", "step1p")},
        "layout": {"memory": list(src.memory), "measurements": list(MEAS_NAMES),
                   "flags": list(FLAG_NAMES), "outputs": list(OUT_NAMES),
                   "modes": list(MODES)},
        "initial_memory": list(src.initial_memory),
        "substeps": src.substeps,
        "timings_s": timings,
    }


MAX_MANIFEST_BYTES = 16 << 20
"""Largest manifest read [bytes] (a real one is about 10 KB)."""


def _read_manifest_json(path: Path):
    """The parsed JSON of a manifest file (any JSON value).

    Raises
    ------
    LibraryMismatchError
        If it is not a regular file, too large, unreadable or not JSON.
    """
    try:
        st = path.stat()
        if not path.is_file():
            raise LibraryMismatchError(f"{path}: not a regular file; delete the folder or "
                                       "pass another --lib")
        if st.st_size > MAX_MANIFEST_BYTES:
            raise LibraryMismatchError(f"{path}: {st.st_size} bytes, not a frictionlab "
                                       "manifest; delete the folder or pass another --lib")
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as exc:
        if isinstance(exc, LibraryMismatchError):
            raise
        raise LibraryMismatchError(f"{path}: unreadable manifest ({exc}); delete the folder "
                                   "or pass another --lib") from None


def read_manifest(folder: Path) -> dict | None:
    """The manifest of a build folder, or None if there is none or it is unreadable or
    malformed (:func:`inspect_build` says which)."""
    path = Path(folder) / MANIFEST
    try:
        return check_manifest(_read_manifest_json(path), path, full=False)
    except LibraryMismatchError:
        return None


def manifest_matches(manifest: dict | None, inputs: BuildInputs, cc: str | None = None,
                     folder: Path | None = None) -> bool:
    """True if a manifest describes a build of these inputs whose library is intact
    (``cc`` is ignored: the build key does not depend on the compiler)."""
    if not isinstance(manifest, dict) or manifest.get("build_key") != inputs.key():
        return False
    folder = Path(folder) if folder is not None else Path(".")
    try:
        check_manifest(manifest, folder / MANIFEST)
    except LibraryMismatchError:
        return False
    lib = folder / manifest["library"]["file"]
    return lib.is_file() and _sha256_file(lib) == manifest["library"]["sha256"]


@dataclass(frozen=True)
class BuildInfo:
    """A published build: its folder, manifest, whether it was reused, and the notice of
    a rebuild (why the tool's earlier build in the folder was replaced; else empty)."""

    folder: Path
    manifest: dict
    reused: bool
    notice: str = ""

    @property
    def library(self) -> Path:
        """Path of the shared library."""
        return self.folder / self.manifest["library"]["file"]


@dataclass(frozen=True)
class BuildState:
    """What a folder holds for a build (:func:`inspect_build`).

    ``state``: ``absent`` (no folder), ``empty``, ``match`` (reusable as it is) or
    ``stale`` (the tool's build of other inputs, or without manifest or library: it may
    be rebuilt; ``reason`` says why).
    """

    state: str
    manifest: dict | None = None
    reason: str = ""


def build_file_names(prefix: str = PREFIX) -> frozenset[str]:
    """Names of the files a build writes into its folder."""
    return frozenset({MANIFEST, MARKER, library_name(prefix), f"{prefix}_step.c",
                      f"{prefix}_step.h", f"{prefix}_batch.c", f"{prefix}.h"})


def _differences(manifest: dict, inputs: BuildInputs | None) -> str:
    """What differs between a manifest and the present inputs, in words."""
    if inputs is None:
        return "other inputs"
    kind = manifest.get("kind", "integrated")
    if kind != inputs.kind:
        return f"{_KIND_TEXT.get(kind, repr(kind))}, not {_KIND_TEXT[inputs.kind]}"
    diff = []
    old = manifest.get("inputs_sha256")
    old = old if isinstance(old, dict) else {}
    for name, sha in inputs.hashes().items():
        if old.get(name) != sha:
            diff.append(f"another {name} config")
    if manifest.get("code_sha256") != code_fingerprint():
        diff.append("other model code")
    for key, now, what in (("frictionlab_version", _version(), "frictionlab"),
                           ("casadi_version", _casadi_version(), "CasADi"),
                           ("platform", _platform(), "platform")):
        if manifest.get(key) != now:
            diff.append(f"{what} {str(manifest.get(key))[:40]}")
    return ", ".join(diff) or "another build format or compiler flags"


def inspect_build(folder: Path, key: str, inputs: BuildInputs | None = None) -> BuildState:
    """What ``folder`` holds for a build with key ``key``; reads only, needs no compiler.

    ``inputs`` (optional) only make the reason of a ``stale`` state precise.

    Raises
    ------
    OutputFolderError
        ``folder`` is a file, another kind of frictionlab folder (a run folder), or a
        non-empty folder that is no frictionlab build (no marker and no manifest).
    LibraryMismatchError
        The manifest is unreadable or malformed (not a JSON object, ``library`` not an
        object with ``file`` and ``sha256``, missing keys), or names a library outside
        the folder.
    LibraryModifiedError
        (a :class:`FrictionlabFailure`, exit code 1) The library's sha256 differs from
        the manifest: it was modified after the build.
    """
    folder = Path(folder)
    if not folder.exists():
        if folder.is_symlink():
            raise OutputFolderError(f"{folder}: a broken symbolic link, not a build folder")
        return BuildState("absent")
    if not folder.is_dir():
        raise OutputFolderError(f"{folder}: is a file, not a build folder")
    kind = owner_kind(folder)
    if kind not in (None, "build"):
        raise OutputFolderError(f"{folder}: is a frictionlab {kind} folder, not a build folder; "
                                "choose another folder")
    if not [n for n in os.listdir(folder) if n != MARKER]:
        return BuildState("empty")
    mpath = folder / MANIFEST
    if not os.path.lexists(mpath):
        if kind == "build":
            return BuildState("stale", None, f"{MANIFEST} is missing")
        raise OutputFolderError(
            f"{folder}: the folder is not empty and holds no frictionlab build (no {MANIFEST}, "
            f"no {MARKER} marker); frictionlab never writes into or deletes from such a "
            "folder: pass a new or empty folder, or a frictionlab build folder")
    manifest = check_manifest(_read_manifest_json(mpath), mpath, full=False)
    lib = folder / manifest["library"]["file"]
    if os.path.lexists(lib):
        if not lib.is_file() or lib.resolve().parent != folder.resolve():
            raise LibraryMismatchError(f"{lib}: the library is not a regular file inside "
                                       f"{folder}; delete the folder or pass another --lib")
        if _sha256_file(lib) != manifest["library"]["sha256"]:
            raise library_modified(lib, mpath)
    if manifest["build_key"] != key:
        return BuildState("stale", manifest, f"it was built for {_differences(manifest, inputs)}")
    if not lib.is_file():
        return BuildState("stale", manifest, f"the library {lib.name} is missing")
    check_manifest(manifest, mpath, full=True)
    return BuildState("match", manifest)


def _holds_only(folder: Path, names: frozenset[str]) -> bool:
    """True if every entry of ``folder`` (and of its sub-folder ``old``) is in ``names``."""
    try:
        for entry in os.scandir(folder):
            if entry.name == "old" and entry.is_dir(follow_symlinks=False):
                if not _holds_only(Path(entry.path), names):
                    return False
            elif entry.name not in names:
                return False
    except OSError:
        return False
    return True


def _lock(folder: Path, exclusive: bool) -> int | None:
    """Lock ``folder`` itself (``flock`` on the folder, no lock file is added to it).

    Returns the descriptor to close (which unlocks), or None where ``flock`` does not
    exist (Windows). On a file system without ``flock`` the descriptor is returned
    unlocked. Raises FileNotFoundError if the folder is gone.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return None
    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
    except OSError:  # e.g. ENOLCK on some network file systems: go on unlocked
        log.debug("no lock on %s", folder)
    except BaseException:
        os.close(fd)
        raise
    return fd


def _unlock(fd: int | None) -> None:
    if fd is not None:
        os.close(fd)


def _inspect_locked(folder: Path, key: str, inputs: BuildInputs | None = None) -> BuildState:
    """:func:`inspect_build` under a shared lock of the folder (if it is one), so that it
    never sees a build half moved in by :func:`_fill`."""
    fd = None
    if folder.is_dir():
        with contextlib.suppress(FileNotFoundError):
            fd = _lock(folder, exclusive=False)
    try:
        return inspect_build(folder, key, inputs)
    finally:
        _unlock(fd)


def _fill(tmp: Path, folder: Path) -> None:
    """Move the finished build in ``tmp`` into the existing ``folder`` (empty, or the
    tool's own build), keeping the folder itself (a shell inside it stays valid) and
    every file in it that the tool did not write. The caller holds the folder's lock.

    Order: the marker first (an interrupted fill leaves the tool's folder, which the next
    build rebuilds, never a foreign-looking one); the old manifest removed (from then on
    the folder is no build); each build file renamed in (one atomic rename each); the
    new manifest last, so a folder is taken as a build only once all of it is there.
    """
    if owner_kind(folder) != "build":
        write_marker(folder, "build")
    with contextlib.suppress(FileNotFoundError):
        os.unlink(folder / MANIFEST)
    for name in sorted(os.listdir(tmp)):
        if name not in (MANIFEST, MARKER):
            os.replace(tmp / name, folder / name)
    os.replace(tmp / MANIFEST, folder / MANIFEST)


def _publish(tmp: Path, folder: Path, key: str) -> dict | None:
    """Publish the finished build ``tmp`` as ``folder``.

    A missing ``folder`` is created by renaming ``tmp`` (whole, in one step); an existing
    one (empty, or the tool's stale build) is kept and filled (:func:`_fill`) under its
    lock. Returns None once published, or the manifest of an equal build another process
    published meanwhile (``tmp`` is then left to the caller to discard).
    """
    for _ in range(50):
        if not os.path.lexists(folder):
            try:
                os.rename(tmp, folder)
                return None
            except OSError:
                if not os.path.lexists(folder):
                    raise
                continue  # another process published meanwhile: look again
        try:
            fd = _lock(folder, exclusive=True)
        except FileNotFoundError:
            continue
        try:
            state = inspect_build(folder, key)
            if state.state == "match":
                return state.manifest
            if state.state == "absent":
                continue
            _fill(tmp, folder)
            return None
        finally:
            _unlock(fd)
    raise FrictionlabFailure(f"{folder}: could not publish the build (the folder keeps "
                             "changing under concurrent builds)")


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def ensure_build(inputs: StepInputs, folder: Path | None = None,
                 step: StepSpec | None = None) -> BuildInfo:
    """Reuse the build in ``folder`` if its manifest matches, else generate and build it.

    ``inputs`` say which step (integrated estimator or EKF) of which configs;
    ``step`` is that step if the caller has built it already (else it is built only
    when a build is needed). Without ``folder`` the build goes to
    :func:`default_cache_dir` under its key.
    Reuse calls no compiler. Everything is built in a temporary sibling folder
    (``.<name>.frictionlab-tmp-<hex>``, removed on any exit) and published only once
    the library and manifest exist: a missing ``folder`` by renaming the temporary
    folder; an existing one (empty, or the tool's earlier build) is kept -- never
    replaced -- and the build files are renamed into it one by one under a lock of the
    folder, the manifest last (:func:`_fill`), so a folder is never taken as a build
    before it is complete, and files the tool did not write stay where they are. See
    the module notes for which folders are refused (:func:`inspect_build`).
    """
    inputs = BuildInputs.of(inputs)
    key = inputs.key()
    if folder is None:
        folder = default_cache_dir() / key[:16]
    folder = Path(folder)
    if folder.is_symlink() and folder.is_dir():  # a rename would replace the link, not its target
        folder = Path(os.path.realpath(folder))
    state = _inspect_locked(folder, key, inputs)
    if state.state == "match":
        log.info("reusing estimator build %s", folder)
        return BuildInfo(folder, state.manifest, True)
    notice = ""
    if state.state == "stale":
        notice = (f"{folder}: rebuilding the estimator ({state.reason}); the earlier build "
                  "is replaced, other files in the folder are kept")
        log.info("%s", notice)
    try:
        cc = find_compiler()
    except FrictionlabFailure as exc:
        why = (f"{folder} holds no build for these inputs ({state.reason})"
               if state.state == "stale" else f"{folder} holds no build yet")
        raise FrictionlabFailure(f"{why}; building one needs a C compiler: {exc}") from None
    names = build_file_names()
    folder.parent.mkdir(parents=True, exist_ok=True)
    clean_stale_temps(folder, keep_dir=lambda d: not _holds_only(d, names))
    tmp = make_temp_dir(folder)
    try:  # tmp only ever holds files of this build: removed whole on any exit
        t0 = time.perf_counter()
        src = generate(inputs, tmp) if step is None else generate(inputs, tmp, step=step)
        t1 = time.perf_counter()
        lib = build(src)
        t2 = time.perf_counter()
        _fsync(lib)  # the manifest records its sha256: it must reach the disk first
        manifest = _manifest(inputs, src, lib, cc, {"generate": t1 - t0, "compile": t2 - t1})
        write_marker(tmp, "build")
        write_text_atomic(tmp / MANIFEST, json.dumps(manifest, indent=2) + "\n")
        other = _publish(tmp, folder, key)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if other is not None:  # an equal build published meanwhile by another process
        return BuildInfo(folder, other, False, notice)
    log.info("built estimator in %s (generate %.2f s, compile %.2f s)", folder,
             manifest["timings_s"]["generate"], manifest["timings_s"]["compile"])
    return BuildInfo(folder, manifest, False, notice)
