"""The per-sample call through a small compiled CPython extension instead of ctypes.

``NativeEstimator.step`` is a C function of this extension when it can be built: it
takes ``(mem, meas, flags, dt)``, checks them (``mem`` a writeable C-contiguous float64
``ndarray`` of ``n_mem`` entries, ``meas`` and ``flags`` 1-D native float64 buffers of
any strides, ``dt`` a Python or NumPy float; an exact ``ndarray`` is read from its
struct, anything else through the buffer protocol, about 0.1 us more each), copies
``meas``, ``flags`` and ``dt`` into its own buffer and calls the library's
``<prefix>_step1p`` with the GIL held: one C call and no Python frame per sample, where
ctypes needed a Python closure, three memoryview copies and a foreign call
(docs/deploy.md, "The per-sample call").  Any argument it does not take (a list,
another dtype or shape, an int ``dt``, a closed library) goes to the ctypes closure it
was given as ``fallback``, with the same arguments: that path converts what it can and
refuses the rest with the usual :class:`~frictionlab.errors.UserInputError`, so the
results and errors are those of the ctypes path, bit for bit.

The extension does not depend on a build: it calls whatever ``step1p`` address it is
given.  It is compiled once per Python ABI, compiler and source into the build cache
(``<cache>/fastcall-<sha256 of those>/``) with the sha256 of the file in
``fastcall.json`` beside it, both made in a temporary folder renamed into place in one
step (concurrent workers may build it at once: the first folder in place is the one
used); a file whose sha256 differs is never imported.  Without
Python's headers (``Python.h``), a compiler, or on Windows, :func:`load_extension`
returns None and the ctypes call stays in use.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.machinery
import importlib.util
import json
import logging
import os
import platform
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path
from types import ModuleType

import numpy

from frictionlab.errors import FrictionlabFailure
from frictionlab.runtime.toolchain import default_cache_dir, find_compiler

log = logging.getLogger(__name__)

MODULE = "_frictionlab_fastcall"
"""Name of the extension module."""

SOURCE = r"""
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stddef.h>
#include <string.h>
#ifdef FL_NUMPY
/* only the array struct and its inline accessors: no NumPy C-API table is used */
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/ndarraytypes.h>
#endif

typedef int (*step1p_fn)(double* const* p);

typedef struct {
  PyObject_HEAD
  vectorcallfunc vectorcall;
  step1p_fn fn;
  Py_ssize_t n_mem, n_meas, n_flags;
  double* in;              /* meas | flags | dt */
  double* out;             /* data of out_obj */
  PyObject* out_obj;       /* the output array, returned by every call */
  PyObject* ndarray;       /* numpy.ndarray: the only type mem may have */
  PyObject* fallback;      /* called instead when an argument is off the fast path */
  PyObject* failure;       /* raised when the step returns non-zero */
  int closed;
} Caller;

#ifdef FL_NUMPY
/* 1 if obj is an ndarray (exactly, type nd_type) of n native float64 entries in one
   dimension: then its data pointer and stride are read from the array itself, which
   costs a few loads where PyObject_GetBuffer costs about 0.1 us per argument. */
static int is_vector(PyObject* obj, PyObject* nd_type, Py_ssize_t n) {
  PyArrayObject* a = (PyArrayObject*)obj;
  return Py_TYPE(obj) == (PyTypeObject*)nd_type && PyArray_NDIM(a) == 1
         && PyArray_DIMS(a)[0] == n && PyArray_DESCR(a)->type_num == NPY_DOUBLE
         && PyArray_ISNOTSWAPPED(a);
}
#endif

/* Copy obj, a 1-D native float64 buffer of n entries (any strides), into dst; 0 if
   obj is no such buffer. */
static int copy_vector(PyObject* obj, PyObject* nd_type, Py_ssize_t n, double* dst) {
  Py_buffer v;
  const char* p;
  Py_ssize_t i;
  int ok;
#ifdef FL_NUMPY
  if (is_vector(obj, nd_type, n)) {
    PyArrayObject* a = (PyArrayObject*)obj;
    Py_ssize_t stride = PyArray_STRIDES(a)[0];
    p = (const char*)PyArray_DATA(a);
    if (stride == (Py_ssize_t)sizeof(double)) memcpy(dst, p, (size_t)n * sizeof(double));
    else for (i = 0; i < n; ++i) memcpy(dst + i, p + i * stride, sizeof(double));
    return 1;
  }
#else
  (void)nd_type;
#endif
  if (PyObject_GetBuffer(obj, &v, PyBUF_STRIDES | PyBUF_FORMAT) != 0) {
    PyErr_Clear();
    return 0;
  }
  ok = v.ndim == 1 && v.shape[0] == n && v.itemsize == (Py_ssize_t)sizeof(double)
       && v.format != NULL && strcmp(v.format, "d") == 0;
  if (ok) {
    p = (const char*)v.buf;
    for (i = 0; i < n; ++i) memcpy(dst + i, p + i * v.strides[0], sizeof(double));
  }
  PyBuffer_Release(&v);
  return ok;
}

static PyObject* caller_call(PyObject* self, PyObject* const* args, size_t nargsf,
                             PyObject* kwnames) {
  Caller* c = (Caller*)self;
  Py_ssize_t nargs = PyVectorcall_NARGS(nargsf);
  double *meas, *flags, *dt;
  Py_buffer m;
  int rc;
  if (nargs != 4 || kwnames != NULL || c->closed
      || Py_TYPE(args[0]) != (PyTypeObject*)c->ndarray || !PyFloat_Check(args[3])) goto slow;
  meas = c->in; flags = c->in + c->n_meas; dt = flags + c->n_flags;
  if (!copy_vector(args[1], c->ndarray, c->n_meas, meas)
      || !copy_vector(args[2], c->ndarray, c->n_flags, flags))
    goto slow;
#ifdef FL_NUMPY
  {
    PyArrayObject* a = (PyArrayObject*)args[0];
    const int need = NPY_ARRAY_C_CONTIGUOUS | NPY_ARRAY_ALIGNED | NPY_ARRAY_WRITEABLE;
    if (is_vector(args[0], c->ndarray, c->n_mem) && (PyArray_FLAGS(a) & need) == need) {
      double* p[6];
      *dt = PyFloat_AS_DOUBLE(args[3]);
      p[0] = (double*)PyArray_DATA(a); p[1] = meas; p[2] = flags; p[3] = dt;
      p[4] = p[0]; p[5] = c->out;
      rc = c->fn(p);
      goto done;
    }
  }
#endif
  if (PyObject_GetBuffer(args[0], &m, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_WRITABLE)
      != 0) {
    PyErr_Clear();
    goto slow;
  }
  if (m.ndim != 1 || m.shape[0] != c->n_mem || m.itemsize != (Py_ssize_t)sizeof(double)
      || m.format == NULL || strcmp(m.format, "d") != 0) {
    PyBuffer_Release(&m);
    goto slow;
  }
  *dt = PyFloat_AS_DOUBLE(args[3]);
  {
    double* p[6];
    p[0] = (double*)m.buf; p[1] = meas; p[2] = flags; p[3] = dt;
    p[4] = (double*)m.buf; p[5] = c->out;
    rc = c->fn(p);
  }
  PyBuffer_Release(&m);
#ifdef FL_NUMPY
done:
#endif
  if (rc != 0) {
    PyErr_SetString(c->failure, "the estimator step returned an error");
    return NULL;
  }
  Py_INCREF(c->out_obj);
  return c->out_obj;
slow:
  return PyObject_Vectorcall(c->fallback, args, nargsf, kwnames);
}

static int caller_traverse(PyObject* self, visitproc visit, void* arg) {
  Caller* c = (Caller*)self;
  Py_VISIT(c->out_obj); Py_VISIT(c->ndarray); Py_VISIT(c->fallback); Py_VISIT(c->failure);
  return 0;
}

static int caller_clear(PyObject* self) {
  Caller* c = (Caller*)self;
  c->closed = 1;  /* a cleared caller only falls back, and its fallback is gone */
  Py_CLEAR(c->out_obj); Py_CLEAR(c->ndarray); Py_CLEAR(c->fallback); Py_CLEAR(c->failure);
  return 0;
}

static void caller_dealloc(PyObject* self) {
  Caller* c = (Caller*)self;
  PyObject_GC_UnTrack(self);
  caller_clear(self);
  PyMem_Free(c->in);
  PyObject_GC_Del(self);
}

static PyObject* caller_close(PyObject* self, PyObject* unused) {
  ((Caller*)self)->closed = 1;
  Py_RETURN_NONE;
}

static PyMethodDef CALLER_METHODS[] = {
  {"close", caller_close, METH_NOARGS,
   "Route every later call to the fallback (the library is being closed)."},
  {NULL, NULL, 0, NULL}};

static PyTypeObject CallerType = {
  PyVarObject_HEAD_INIT(NULL, 0)
  .tp_name = "_frictionlab_fastcall.Caller",
  .tp_doc = "Caller(mem, meas, flags, dt) -> out: one sample (frictionlab.runtime.fastcall).",
  .tp_basicsize = sizeof(Caller),
  .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC | Py_TPFLAGS_HAVE_VECTORCALL,
  .tp_vectorcall_offset = offsetof(Caller, vectorcall),
  .tp_call = PyVectorcall_Call,
  .tp_traverse = caller_traverse,
  .tp_clear = caller_clear,
  .tp_dealloc = caller_dealloc,
  .tp_methods = CALLER_METHODS,
};

/* caller(address, n_mem, n_meas, n_flags, out, ndarray, fallback, failure) -> Caller */
static PyObject* make_caller(PyObject* module, PyObject* args) {
  PyObject *address, *out_obj, *ndarray, *fallback, *failure;
  Py_ssize_t n_mem, n_meas, n_flags;
  Py_buffer ob;
  Caller* c;
  void* fn;
  if (!PyArg_ParseTuple(args, "OnnnOOOO", &address, &n_mem, &n_meas, &n_flags, &out_obj,
                        &ndarray, &fallback, &failure)) return NULL;
  fn = PyLong_AsVoidPtr(address);
  if (fn == NULL) {
    if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "null function address");
    return NULL;
  }
  if (n_mem < 1 || n_meas < 1 || n_flags < 1 || !PyType_Check(ndarray)
      || !PyCallable_Check(fallback) || !PyExceptionClass_Check(failure)) {
    PyErr_SetString(PyExc_ValueError, "bad caller arguments");
    return NULL;
  }
  if (PyObject_GetBuffer(out_obj, &ob, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_WRITABLE)
      != 0) return NULL;
  if (ob.ndim != 1 || ob.format == NULL || strcmp(ob.format, "d") != 0) {
    PyBuffer_Release(&ob);
    PyErr_SetString(PyExc_ValueError, "out: need a 1-D float64 array");
    return NULL;
  }
  c = PyObject_GC_New(Caller, &CallerType);
  if (c == NULL) { PyBuffer_Release(&ob); return NULL; }
  c->vectorcall = caller_call;
  c->fn = (step1p_fn)fn;
  c->n_mem = n_mem; c->n_meas = n_meas; c->n_flags = n_flags;
  c->out = (double*)ob.buf;  /* out_obj is kept alive, and a NumPy array never moves */
  PyBuffer_Release(&ob);
  c->closed = 0;
  Py_INCREF(out_obj); c->out_obj = out_obj;
  Py_INCREF(ndarray); c->ndarray = ndarray;
  Py_INCREF(fallback); c->fallback = fallback;
  Py_INCREF(failure); c->failure = failure;
  c->in = (double*)PyMem_Calloc((size_t)(n_meas + n_flags + 1), sizeof(double));
  PyObject_GC_Track((PyObject*)c);
  if (c->in == NULL) { Py_DECREF(c); return PyErr_NoMemory(); }
  return (PyObject*)c;
}

static PyMethodDef METHODS[] = {
  {"caller", make_caller, METH_VARARGS, "caller(address, n_mem, n_meas, n_flags, out, "
   "ndarray, fallback, failure) -> Caller"},
  {NULL, NULL, 0, NULL}};

static struct PyModuleDef MODULE_DEF = {PyModuleDef_HEAD_INIT, "_frictionlab_fastcall",
  "The per-sample call of frictionlab's estimator libraries.", -1, METHODS};

PyMODINIT_FUNC PyInit__frictionlab_fastcall(void) {
  if (PyType_Ready(&CallerType) < 0) return NULL;
  return PyModule_Create(&MODULE_DEF);
}
"""
"""The extension's C source (C99; a garbage-collected ``Caller`` type, since its
fallback refers back to the estimator that holds it)."""

CFLAGS = ("-O2", "-fPIC", "-std=c99")
"""Compiler flags of the extension (plus the platform's link flags)."""


def _link_flags() -> tuple[str, ...]:
    if platform.system() == "Darwin":  # symbols resolved from the interpreter at import
        return ("-bundle", "-undefined", "dynamic_lookup")
    return ("-shared",)


def numpy_flags() -> tuple[str, ...]:
    """Compiler flags of the NumPy fast path: ``-DFL_NUMPY`` and NumPy's include folder,
    or none where NumPy's headers are not installed (then every argument goes through
    the buffer protocol)."""
    include = Path(numpy.get_include())
    if not (include / "numpy" / "ndarraytypes.h").is_file():
        return ()
    return ("-DFL_NUMPY", f"-I{include}")


def _build_key(cc: str, include: str) -> str:
    digest = hashlib.sha256()
    for part in (SOURCE, " ".join(CFLAGS + _link_flags() + numpy_flags()), numpy.__version__,
                 cc, include,
                 sys.implementation.cache_tag or "", sysconfig.get_config_var("EXT_SUFFIX") or "",
                 platform.machine()):
        digest.update(part.encode())
        digest.update(b"\0")
    return digest.hexdigest()


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _build(folder: Path, target_name: str, cc: str, include: str) -> None:
    """Compile :data:`SOURCE` into ``folder/target_name`` with its sha256 in
    ``folder/fastcall.json``: both are made in a folder of this process's own, which is
    then renamed to ``folder`` in one step.  If another process got there first (its
    folder is in place), that one is kept and this one removed."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".tmp", dir=folder.parent))
    try:
        src = tmp / f"{MODULE}.c"
        src.write_text(SOURCE)
        lib = tmp / target_name
        cmd = [cc, *CFLAGS, f"-I{include}", *numpy_flags(), *_link_flags(), "-o", str(lib),
               str(src)]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise FrictionlabFailure(f"compiling the per-sample call failed ({' '.join(cmd)}):"
                                     f"\n{proc.stderr.strip()[:2000]}")
        src.unlink()
        (tmp / "fastcall.json").write_text(json.dumps({"file": target_name,
                                                       "sha256": _sha256(lib)}))
        try:
            os.rename(tmp, folder)
        except OSError:  # another process's build is in place: it is the one used
            if not (folder / "fastcall.json").is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _import(path: Path) -> ModuleType:
    loader = importlib.machinery.ExtensionFileLoader(MODULE, str(path))
    spec = importlib.util.spec_from_file_location(MODULE, path, loader=loader)
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    loader.exec_module(module)
    return module


@functools.cache
def _load(cache: Path) -> ModuleType | None:
    if platform.system() == "Windows":
        return None
    include = sysconfig.get_paths().get("include") or ""
    if not (Path(include) / "Python.h").is_file():
        log.debug("no Python.h in %r: the per-sample call stays on ctypes", include)
        return None
    try:
        cc = find_compiler()
    except FrictionlabFailure:
        return None
    folder = cache / f"fastcall-{_build_key(cc, include)[:16]}"
    target = folder / f"{MODULE}{sysconfig.get_config_var('EXT_SUFFIX') or '.so'}"
    record = folder / "fastcall.json"
    try:
        if not record.is_file():
            _build(folder, target.name, cc, include)
        entry = json.loads(record.read_text())
        expected = entry.get("sha256") if isinstance(entry, dict) else None
        if not target.is_file() or _sha256(target) != expected:
            log.warning("%s: its sha256 differs from %s (modified after it was built); it is "
                        "not loaded, the per-sample call stays on ctypes", target, record)
            return None
        return _import(target)
    except (OSError, ValueError, ImportError, FrictionlabFailure) as exc:
        log.debug("the per-sample call stays on ctypes: %s", exc)
        return None


def load_extension(cache: Path | None = None) -> ModuleType | None:
    """The extension module (built into ``cache``, default the build cache, on first
    use; once per process), or None where it cannot be built or its file was modified
    (then the ctypes call is used; see the module notes)."""
    return _load(Path(cache if cache is not None else default_cache_dir()).resolve())


__all__ = ["MODULE", "SOURCE", "load_extension"]
