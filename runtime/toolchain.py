"""The C compiler and the cache folder every compiled piece of the runtime uses: the
estimator libraries (:mod:`frictionlab.runtime.codegen`) and the per-sample call's
extension (:mod:`frictionlab.runtime.fastcall`)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from frictionlab.errors import FrictionlabFailure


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


def default_cache_dir() -> Path:
    """Folder of cached builds: ``$FRICTIONLAB_CACHE`` or ``~/.cache/frictionlab/estimators``."""
    env = os.environ.get("FRICTIONLAB_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "frictionlab" / "estimators"
