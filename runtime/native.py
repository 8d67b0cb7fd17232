"""The ctypes layer: the only module that loads native code (the per-sample call's
extension is built and imported by :mod:`frictionlab.runtime.fastcall`, and called from here).

:class:`NativeEstimator` loads a published build only after checking that its
manifest matches the configs in use (content hash), that the library file is the
one the manifest names (sha256) and lies inside the build folder, and that the
dimensions the library reports equal the manifest's layout.  Every symbol is bound
once with its argtypes/restype; arrays are made C-contiguous float64 of checked
shape before a pointer is taken, and kept alive for the duration of the call.  It
loads a build of any step (the integrated estimator or the EKF: ``manifest["kind"]``),
since both have the same C API.

The per-sample call (:meth:`NativeEstimator.step`) is bound once: ``meas``, ``flags``
and ``dt`` are copied into one buffer owned by the object through memoryviews (whose
slice assignment checks the format and shape and copies in one step), and
``<prefix>_step1p`` gets a single prebuilt reference to an array of the six argument
pointers, so ctypes converts one argument per call instead of six; that one symbol is
called without releasing the GIL (docs/deploy.md, "The per-sample call").  Where the
compiled extension of :mod:`frictionlab.runtime.fastcall` can be built, ``step`` is its
call of the same ``step1p`` instead, with this closure as its fallback for every input
it does not take.
"""

from __future__ import annotations

import ctypes
import json
from pathlib import Path

import numpy as np

from frictionlab.errors import FrictionlabFailure, UserInputError
from frictionlab.runtime.fastcall import load_extension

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


def one_pointer_call(lib: ctypes.CDLL, name: str):
    """The function ``int name(double* const* p)`` of the loaded ``lib``, bound for the
    per-sample call: to be called with one prebuilt ``ctypes.byref`` of a pointer array.

    It is taken from a :class:`ctypes.PyDLL` view of the same handle (no second
    ``dlopen``), so the GIL stays held during the call (a one-sample step takes about
    1 us), which saves ctypes' release and re-acquisition of the GIL; and it has no
    ``argtypes``, so ctypes passes the prebuilt ``byref`` as it is, with no conversion.
    Together about 0.16 us less per call than ``CDLL`` with ``argtypes=[c_void_p]`` and
    an integer address (0.26 against 0.42 us for a no-op function; docs/deploy.md, "The
    per-sample call").  Only for that use: an argument of any other type would be
    converted by ctypes' defaults, unchecked.
    """
    fn = getattr(ctypes.PyDLL(lib._name, handle=lib._handle), name)
    fn.restype, fn.argtypes = ctypes.c_int, None
    return fn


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
        # Per-sample calls copy into one buffer owned here, {meas | flags | dt}, whose
        # addresses sit in one prebuilt argument array {mem, meas, flags, &dt, mem_next,
        # out}: ctypes then converts a single prebuilt reference per call, and numpy's
        # .ctypes (about 1 us per array) is never called per sample.
        n_in = self.n_meas + self.n_flags
        self._in1 = np.zeros(n_in + 1)
        self._meas1, self._flags1 = self._in1[:self.n_meas], self._in1[self.n_meas:n_in]
        self._out1 = np.zeros(self.n_out)
        view = memoryview(self._in1)  # format "d", 1-D: slice assignment checks both
        self._mv_meas, self._mv_flags, self._mv_dt = (view[:self.n_meas],
                                                      view[self.n_meas:n_in], view[n_in:])
        base, size = self._in1.ctypes.data, self._in1.itemsize
        self._args = (ctypes.c_void_p * 6)(None, base, base + size * self.n_meas,
                                           base + size * n_in, None, self._out1.ctypes.data)
        self._p_args = ctypes.byref(self._args)  # keeps _args alive
        self._mem1: np.ndarray | None = None  # the memory array whose address is in _args
        if isinstance(fns.get("step1p"), str):
            self._call1 = self._bind_step1p(fns["step1p"])
        else:  # a build without the one-argument entry: step1 with the same buffers
            args, in1, i_dt, step1 = self._args, self._in1, n_in, self._step1

            def call1(_p, args=args, in1=in1, i_dt=i_dt, step1=step1):
                return step1(args[0], args[1], args[2], float(in1[i_dt]), args[4], args[5])

            self._call1 = call1
        self.step = self._bound_step()
        self._close_fast = None
        if isinstance(fns.get("step1p"), str):
            self._bind_fast_step(fns["step1p"])

    def _bind_fast_step(self, name: str) -> None:
        """Make :meth:`step` the compiled per-sample call of
        :mod:`frictionlab.runtime.fastcall` on ``<prefix>_step1p``, with the ctypes
        closure as its fallback; left as it is where the extension cannot be built."""
        ext = load_extension()
        if ext is None:
            return
        address = ctypes.cast(getattr(self._lib, name), ctypes.c_void_p).value
        self.step = ext.caller(address, self.n_mem, self.n_meas, self.n_flags, self._out1,
                               np.ndarray, self.step, FrictionlabFailure)
        self._close_fast = self.step.close

    def _bind_step1p(self, name: str):
        """``<prefix>_step1p`` for the per-sample call (:func:`one_pointer_call`)."""
        self._bind(name, ctypes.c_int, [ctypes.c_void_p])  # refuses a missing symbol
        return one_pointer_call(self._lib, name)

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
        (1-D float64 arrays take the fast path), ``dt`` a real number [s].  Each
        instance replaces this method by the compiled call of
        :mod:`frictionlab.runtime.fastcall` where it can be built, otherwise by the
        same code as this with its buffers bound as closure variables
        (:meth:`_bound_step`), which is also the compiled call's fallback.

        Raises
        ------
        UserInputError
            For a ``mem``, ``meas`` or ``flags`` of another shape or a non-real dtype,
            or a ``dt`` that is not a real number, before anything reaches C.
        FrictionlabFailure
            If the step returns an error code, or the library was closed.
        """
        return self._bound_step()(mem, meas, flags, dt)

    def _bound_step(self):
        """:meth:`step` with every buffer and function looked up once.

        The fast path is three memoryview assignments: a slice assignment copies only
        a buffer of the same format (``d``: native float64) and shape, so it is the
        shape and dtype check and the copy in one (about 0.33 us for both arrays and
        ``dt``, against 1 us for the ndarray checks and copies before); anything else
        (another dtype, a list, a wrong shape, a ``dt`` that is not a number) raises
        there and goes to :meth:`_copy_inputs`, which converts it or refuses it with a
        clear error.  :meth:`close` releases the memoryviews, so that after it every
        call takes that path, which raises: the closed library is never called.
        """
        mv_meas, mv_flags, mv_dt, whole = (self._mv_meas, self._mv_flags, self._mv_dt,
                                           slice(None))
        out1, p_args, call1, copy_inputs = (self._out1, self._p_args, self._call1,
                                            self._copy_inputs)
        this = self

        def step(mem, meas, flags, dt):
            if mem is not this._mem1:
                this._bind_memory(mem)
            try:
                mv_meas[whole] = meas
                mv_flags[whole] = flags
                mv_dt[0] = dt
            except (TypeError, ValueError):
                copy_inputs(meas, flags, dt)
            if call1(p_args):
                raise FrictionlabFailure("the estimator step returned an error")
            return out1

        step.__doc__ = NativeEstimator.step.__doc__
        return step

    def _copy_inputs(self, meas, flags, dt) -> None:
        """The per-sample inputs off the fast path: checked (clear errors), converted
        to float64 and copied into the buffers of the call."""
        if self._lib is None:
            _closed()
        self._meas1[...] = self._vector("meas", meas, self.n_meas)
        self._flags1[...] = self._vector("flags", flags, self.n_flags)
        try:
            self._mv_dt[0] = dt
        except (TypeError, ValueError, OverflowError):
            raise UserInputError(f"dt: {dt!r} is not a number") from None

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
            close_fast = getattr(self, "_close_fast", None)
            if close_fast is not None:  # the compiled call takes its fallback now
                close_fast()
            self._call1 = self._run = self._init = _closed
            for view in (self._mv_meas, self._mv_flags, self._mv_dt):
                view.release()  # the per-sample fast path fails, its slow path raises
            import _ctypes

            try:
                _ctypes.dlclose(lib._handle)
            except (AttributeError, OSError):  # not on every platform
                pass

    def __enter__(self) -> NativeEstimator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
