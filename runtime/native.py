"""The ctypes layer: the only module that touches native code.

:class:`NativeEstimator` loads a published build only after checking that its
manifest matches the configs in use (content hash), that the library file is the
one the manifest names (sha256) and lies inside the build folder, and that the
dimensions the library reports equal the manifest's layout.  Every symbol is bound
once with its argtypes/restype; arrays are made C-contiguous float64 of checked
shape before a pointer is taken, and kept alive for the duration of the call.  It
loads a build of any step (the integrated estimator or the EKF: ``manifest["kind"]``),
since both have the same C API.

The per-sample call (:meth:`NativeEstimator.step`) is bound once: ``meas``, ``flags``
and ``dt`` are copied into buffers owned by the object, and ``<prefix>_step1p`` gets a
single pointer to a prebuilt array of the six argument pointers, so ctypes converts
one argument per call instead of six (docs/deploy.md, "The per-sample call").
"""

from __future__ import annotations

import ctypes
import json
from pathlib import Path

import numpy as np

from frictionlab.errors import FrictionlabFailure, UserInputError

_DOUBLE_P = ctypes.POINTER(ctypes.c_double)
_LL_P = ctypes.POINTER(ctypes.c_longlong)


class LibraryMismatchError(UserInputError):
    """A build folder does not hold a library for the configs in use: no or a malformed
    manifest, a build for other configs, a library outside the folder (exit code 2)."""


class LibraryModifiedError(FrictionlabFailure):
    """A library whose sha256 differs from its manifest: modified after the build.

    A failure of the build's integrity (exit code 1), raised alike by
    :class:`NativeEstimator` and :func:`frictionlab.runtime.codegen.ensure_build`; the
    library is neither loaded nor replaced.
    """


def library_modified(lib: Path, manifest_path: Path) -> LibraryModifiedError:
    """The error for a library ``lib`` that does not match ``manifest_path``."""
    return LibraryModifiedError(
        f"{lib}: library modified after build (its sha256 differs from {manifest_path}); "
        "frictionlab neither loads nor replaces it: delete the folder or pass another --lib")


_FUNCTIONS = ("dims", "init", "step1", "run")
_LAYOUT = ("memory", "measurements", "flags", "outputs")
_F64 = np.dtype(np.float64)


def _malformed(path: Path, problem: str) -> LibraryMismatchError:
    return LibraryMismatchError(
        f"{path}: malformed manifest ({problem}); it was not written by 'frictionlab "
        "codegen' or was edited: delete the folder or pass another --lib")


def check_manifest(manifest: object, path: Path, full: bool = True) -> dict:
    """``manifest`` if it has the shape ``frictionlab codegen`` writes, else an error.

    The core (always checked): a JSON object with a string ``build_key`` and a
    ``library`` object holding a plain file name ``file`` and a string ``sha256``.
    With ``full`` also ``functions`` (symbol names), ``layout`` (name lists) and
    ``substeps.n_sub``, i.e. everything loading and reporting a build reads.

    Raises
    ------
    LibraryMismatchError
        Naming ``path`` and what is malformed (never a KeyError/AttributeError later).
    """
    if not isinstance(manifest, dict):
        raise _malformed(path, f"a JSON {type(manifest).__name__}, not an object")
    if not isinstance(manifest.get("build_key"), str):
        raise _malformed(path, "no string 'build_key'")
    lib = manifest.get("library")
    if not (isinstance(lib, dict) and isinstance(lib.get("file"), str)
            and isinstance(lib.get("sha256"), str)):
        raise _malformed(path, "'library' is not an object with string 'file' and 'sha256'")
    name = lib["file"]
    if not name or name in (".", "..") or "/" in name or "\\" in name or "\0" in name:
        raise LibraryMismatchError(f"{path}: the library {name!r} is not inside the build "
                                   "folder (a plain file name is required)")
    if not full:
        return manifest
    fns = manifest.get("functions")
    if not (isinstance(fns, dict) and all(isinstance(fns.get(k), str) for k in _FUNCTIONS)):
        raise _malformed(path, f"'functions' lacks string entries {list(_FUNCTIONS)}")
    layout = manifest.get("layout")
    if not (isinstance(layout, dict) and all(isinstance(layout.get(k), list) for k in _LAYOUT)):
        raise _malformed(path, f"'layout' lacks lists {list(_LAYOUT)}")
    sub = manifest.get("substeps")
    if not (isinstance(sub, dict) and isinstance(sub.get("n_sub"), int)):
        raise _malformed(path, "'substeps' lacks an integer 'n_sub'")
    return manifest


def read_manifest_file(path: Path) -> dict:
    """The checked manifest at ``path`` (:func:`check_manifest`).

    Raises
    ------
    LibraryMismatchError
        If it is missing, unreadable, not JSON or malformed.
    """
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as exc:
        raise LibraryMismatchError(f"{path}: missing or unreadable manifest ({exc})") from None
    return check_manifest(data, Path(path))


def _closed(*_args):
    raise FrictionlabFailure("the estimator library was closed")


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_DOUBLE_P)


class NativeEstimator:
    """A loaded estimator library (one per build; close it or use ``with``).

    Parameters
    ----------
    folder : build folder holding ``manifest.json`` and the library
    expected_key : the build key of the configs in use; the manifest must carry it
    """

    def __init__(self, folder: Path, expected_key: str):
        import hashlib

        folder = Path(folder).resolve()
        mpath = folder / "manifest.json"
        manifest = read_manifest_file(mpath)
        if manifest.get("build_key") != expected_key:
            raise LibraryMismatchError(
                f"{folder}: the build is for other configs or versions (manifest key "
                f"{str(manifest.get('build_key'))[:12]}..., expected {expected_key[:12]}...); "
                "rebuild it with 'frictionlab codegen'")
        lib_path = (folder / manifest["library"]["file"]).resolve()
        if lib_path.parent != folder:
            raise LibraryMismatchError(f"{lib_path}: the library is not inside {folder}")
        if not lib_path.is_file():
            raise LibraryMismatchError(f"{lib_path}: library file missing")
        digest = hashlib.sha256(lib_path.read_bytes()).hexdigest()
        if digest != manifest["library"]["sha256"]:
            raise library_modified(lib_path, mpath)
        self.manifest = manifest
        self._lib = ctypes.CDLL(str(lib_path))
        fns = manifest["functions"]
        self._dims = self._bind(fns["dims"], None, [_LL_P])
        self._init = self._bind(fns["init"], None, [_DOUBLE_P])
        # void* + integer addresses: the cheapest argument conversion ctypes offers
        # (POINTER(c_double) arguments cost about 0.6 us each per call)
        vp = ctypes.c_void_p
        self._step1 = self._bind(fns["step1"], ctypes.c_int, [vp, vp, vp, ctypes.c_double, vp, vp])
        self._run = self._bind(fns["run"], ctypes.c_int,
                               [ctypes.c_longlong, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P,
                                _DOUBLE_P])
        dims = np.zeros(4, dtype=np.longlong)
        self._dims(dims.ctypes.data_as(_LL_P))
        layout = manifest["layout"]
        expected = [len(layout[k]) for k in ("memory", "measurements", "flags", "outputs")]
        if [int(d) for d in dims] != expected:
            raise LibraryMismatchError(f"{lib_path}: library dimensions "
                                       f"{[int(d) for d in dims]} differ "
                                       f"from the manifest {expected}")
        self.n_mem, self.n_meas, self.n_flags, self.n_out = (int(d) for d in dims)
        self.kind = str(manifest.get("kind", "integrated"))
        # Per-sample calls copy into buffers owned here, whose addresses sit in one
        # prebuilt argument array {mem, meas, flags, &dt, mem_next, out}: ctypes then
        # converts a single pointer per call (about 0.17 us) instead of six (0.45-0.6
        # us), and numpy's .ctypes (about 1 us per array) is never called per sample.
        self._out1 = np.zeros(self.n_out)
        self._meas1 = np.zeros(self.n_meas)
        self._flags1 = np.zeros(self.n_flags)
        self._shape_meas, self._shape_flags = (self.n_meas,), (self.n_flags,)
        self._dt1 = ctypes.c_double(0.0)
        self._args = (ctypes.c_void_p * 6)(None, self._meas1.ctypes.data,
                                           self._flags1.ctypes.data,
                                           ctypes.addressof(self._dt1), None,
                                           self._out1.ctypes.data)
        self._p_args = ctypes.addressof(self._args)
        self._mem1: np.ndarray | None = None  # the memory array whose address is in _args
        self.step = self._bound_step()
        if isinstance(fns.get("step1p"), str):
            self._call1 = self._bind(fns["step1p"], ctypes.c_int, [ctypes.c_void_p])
        else:  # a build without the one-argument entry: step1 with the same buffers
            args = self._args
            step1 = self._step1

            def call1(_p, args=args, step1=step1):
                return step1(args[0], args[1], args[2], self._dt1.value, args[4], args[5])

            self._call1 = call1

    def _bind(self, name: str, restype, argtypes):
        try:
            fn = getattr(self._lib, name)
        except AttributeError:
            raise LibraryMismatchError(f"symbol {name} missing from the library") from None
        fn.restype = restype
        fn.argtypes = argtypes
        return fn

    def _check(self, name: str, a: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
        kind = np.asarray(a).dtype.kind
        if kind not in "biuf":  # no complex, text or objects: never cast those silently
            raise UserInputError(f"{name}: dtype {np.asarray(a).dtype} is not real numeric")
        a = np.ascontiguousarray(a, dtype=np.float64)
        if a.shape != shape:
            raise UserInputError(f"{name}: shape {a.shape}, expected {shape}")
        return a

    def initial_memory(self) -> np.ndarray:
        """The memory before the first sample (written by the library)."""
        mem = np.zeros(self.n_mem)
        self._init(_ptr(mem))
        return mem

    def _bind_memory(self, mem: np.ndarray) -> None:
        """Put the address of ``mem`` (checked) into the per-sample argument array."""
        if not (isinstance(mem, np.ndarray) and mem.dtype == np.float64
                and mem.flags.c_contiguous and mem.flags.writeable
                and mem.shape == (self.n_mem,)):
            raise UserInputError(
                f"mem: need a writeable C-contiguous float64 array of shape ({self.n_mem},)")
        self._args[0] = self._args[4] = mem.ctypes.data
        self._mem1 = mem  # kept alive: its address is in _args

    @staticmethod
    def _vector(name: str, a, n: int) -> np.ndarray:
        a = np.asarray(a)
        if a.shape != (n,):
            raise UserInputError(f"{name}: shape {a.shape}, expected ({n},)")
        if a.dtype.kind not in "biuf":  # no complex, text or objects: never cast silently
            raise UserInputError(f"{name}: dtype {a.dtype} is not real numeric")
        return a

    def step(self, mem: np.ndarray, meas: np.ndarray, flags: np.ndarray, dt: float) -> np.ndarray:
        """One sample: updates ``mem`` in place, returns the output vector (a view, copy it).

        ``mem`` must be a writeable C-contiguous float64 array of ``n_mem`` entries;
        ``meas`` and ``flags`` any real arrays of ``n_meas`` and ``n_flags`` entries
        (float64 ndarrays take the fast path).  Each instance replaces this method by
        the same code with its buffers bound as closure variables (:meth:`_bound_step`).
        """
        return self._bound_step()(mem, meas, flags, dt)

    def _bound_step(self):
        """:meth:`step` with every buffer and function looked up once (closure variables
        are read faster than attributes: about 0.1 us of a 1.8 us call)."""
        meas1, flags1, dt1, out1 = self._meas1, self._flags1, self._dt1, self._out1
        shape_meas, shape_flags, n_meas, n_flags = (self._shape_meas, self._shape_flags,
                                                    self.n_meas, self.n_flags)
        p_args, vector, ndarray, f64 = self._p_args, self._vector, np.ndarray, _F64
        this = self

        def step(mem, meas, flags, dt):
            if mem is not this._mem1:
                this._bind_memory(mem)
            if type(meas) is ndarray and meas.dtype is f64 and meas.shape == shape_meas:
                meas1[...] = meas
            else:
                meas1[...] = vector("meas", meas, n_meas)
            if type(flags) is ndarray and flags.dtype is f64 and flags.shape == shape_flags:
                flags1[...] = flags
            else:
                flags1[...] = vector("flags", flags, n_flags)
            try:
                dt1.value = dt
            except TypeError:
                raise UserInputError(f"dt: {dt!r} is not a number") from None
            if this._call1(p_args) != 0:
                raise FrictionlabFailure("the estimator step returned an error")
            return out1

        step.__doc__ = NativeEstimator.step.__doc__
        return step

    def run(self, mem: np.ndarray, meas: np.ndarray, flags: np.ndarray,
            dt: np.ndarray) -> np.ndarray:
        """Many samples in one call: ``meas`` (n, n_meas), ``flags`` (n, n_flags), ``dt`` (n,).

        ``mem`` (float64, C-contiguous) is updated in place; returns ``out`` (n, n_out).
        """
        n = int(np.shape(dt)[0])
        if not (isinstance(mem, np.ndarray) and mem.dtype == np.float64 and mem.flags.c_contiguous
                and mem.shape == (self.n_mem,)):
            raise UserInputError(f"mem: need a C-contiguous float64 array of shape ({self.n_mem},)")
        meas = self._check("meas", meas, (n, self.n_meas))
        flags = self._check("flags", flags, (n, self.n_flags))
        dt = self._check("dt", dt, (n,))
        out = np.empty((n, self.n_out))
        if self._run(n, _ptr(meas), _ptr(flags), _ptr(dt), _ptr(mem), _ptr(out)) != 0:
            raise FrictionlabFailure("the estimator batch returned an error")
        return out

    def close(self) -> None:
        """Release the library handle (the object is unusable afterwards: calls raise)."""
        lib, self._lib = getattr(self, "_lib", None), None
        if lib is not None:
            self._call1 = self._run = self._init = _closed
            import _ctypes

            try:
                _ctypes.dlclose(lib._handle)
            except (AttributeError, OSError):  # not on every platform
                pass

    def __enter__(self) -> NativeEstimator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
