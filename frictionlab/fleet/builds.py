"""Shipping the compiled estimator to the workers of a fleet run.

The client builds (or finds in its cache) every C build the run may need
(:func:`needed_kinds`) and sends each to the workers as a :class:`BuildPackage`: the
manifest and the library's bytes.  A worker uses, in this order (:func:`install_build`):

1. the client's build folder itself, if the worker sees it (same machine or a shared
   file system) and it verifies (:func:`frictionlab.runtime.codegen.inspect_build`:
   manifest key, library sha256);
2. its own cache folder for that build key, if it holds the build and it verifies;
3. the shipped bytes: their sha256 must equal the manifest's before anything is
   written; they are written into a temporary folder beside the cache folder, which is
   renamed into place once complete (manifest last).

In every case the key is first checked against the worker's own: the build key covers
the configs, frictionlab's model and runtime code, CasADi's version, the compiler
flags and the platform, so a worker with other code or another platform refuses the
package instead of loading a library built for something else.  The library is then
loaded by :class:`frictionlab.runtime.native.NativeEstimator`, which verifies the sha256
once more: a worker never loads an unverified library, and compiles nothing that was
shipped.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from frictionlab.errors import FrictionlabFailure, UserInputError
from frictionlab.estimate_job import EstimateConfigs
from frictionlab.io.output_files import make_temp_dir, write_marker
from frictionlab.models.signals import CANONICAL_COLUMNS
from frictionlab.runtime.api import resolve_method
from frictionlab.runtime.codegen import (
    MANIFEST,
    BuildInfo,
    BuildInputs,
    default_cache_dir,
    ensure_build,
    inspect_build,
)
from frictionlab.runtime.native import LibraryModifiedError, check_manifest
from frictionlab.runtime.step import StepInputs, step_kind

_TORQUES = ("tau_s", "tau_m")
_WHEELS = ("omega_fl", "omega_fr", "omega_rl", "omega_rr")


@dataclass(frozen=True)
class BuildPackage:
    """A C build as sent to the workers.

    Attributes
    ----------
    kind : the step kind (``integrated``, ``ekf``, ``ekf_force``)
    folder : the client's build folder (a worker that sees it uses it directly)
    manifest : the build's manifest (its ``build_key`` and ``library.sha256``)
    library : the shared library's bytes
    """

    kind: str
    folder: str
    manifest: dict
    library: bytes

    @property
    def key(self) -> str:
        """The build key."""
        return str(self.manifest["build_key"])


def needed_kinds(method: str | None) -> list[str]:
    """The step kinds a run of ``method`` may need: the method itself and every
    fallback :func:`~frictionlab.runtime.api.resolve_method` picks for a log without
    steering torques or wheel speeds (asked of it, so that the two never disagree)."""
    full = set(CANONICAL_COLUMNS)
    kinds: list[str] = []
    for missing in ((), _TORQUES, _WHEELS, _TORQUES + _WHEELS):
        try:
            chosen, _ = resolve_method(method, full - set(missing))
        except UserInputError:  # that log would fail alone; no build needed for it
            continue
        if step_kind(chosen) not in kinds:
            kinds.append(step_kind(chosen))
    return kinds


def step_inputs(configs: EstimateConfigs, kind: str) -> BuildInputs:
    """The build inputs of a step kind under ``configs`` (their key names the build)."""
    return BuildInputs.of(StepInputs(configs.vehicle, configs.gains, configs.settings, kind,
                                     configs.ekf))


def prepare_builds(configs: EstimateConfigs, method: str | None) -> dict[str, BuildInfo]:
    """Build, or find, every C build the run needs (:func:`needed_kinds`), on the client.

    The requested method's kind goes to ``configs.build_dir`` if given (``--lib``), the
    others (and all without ``--lib``) to the cache.
    """
    kinds = needed_kinds(method)
    main = step_kind(method or "integrated")
    return {kind: ensure_build(step_inputs(configs, kind),
                               configs.build_dir if kind == main else None)
            for kind in kinds}


def package_build(kind: str, build: BuildInfo) -> BuildPackage:
    """The package of a published build (its library read once, here)."""
    return BuildPackage(kind, str(build.folder), dict(build.manifest),
                        build.library.read_bytes())


def _matches(folder: Path, key: str) -> bool:
    try:
        return inspect_build(folder, key).state == "match"
    except (UserInputError, FrictionlabFailure, OSError):
        return False


def install_build(package: BuildPackage, configs: EstimateConfigs,
                  cache: Path | None = None) -> Path:
    """A verified build folder of ``package`` on this machine (see the module notes).

    Parameters
    ----------
    package : the shipped build
    configs : the configs of the run (the worker's own key of them is checked)
    cache : the cache folder (default :func:`~frictionlab.runtime.codegen.default_cache_dir`)

    Raises
    ------
    FrictionlabFailure
        The package is for another key than this worker computes (other code, versions
        or platform), or its cache folder holds something else.
    LibraryModifiedError
        The shipped bytes do not match the manifest's sha256 (nothing is written).
    """
    key = step_inputs(configs, package.kind).key()
    if package.key != key:
        raise FrictionlabFailure(
            f"the {package.kind} build sent by the client (key {package.key[:12]}...) is not "
            f"for this worker (key {key[:12]}...): the worker runs other frictionlab code, "
            "CasADi or platform; install the client's versions on the workers")
    client_folder = Path(package.folder)
    if _matches(client_folder, key):
        return client_folder
    target = Path(cache if cache is not None else default_cache_dir()) / key[:16]
    if _matches(target, key):
        return target
    manifest = check_manifest(package.manifest, target / MANIFEST)
    digest = hashlib.sha256(package.library).hexdigest()
    if digest != manifest["library"]["sha256"]:
        raise LibraryModifiedError(
            f"the {package.kind} library sent by the client has sha256 {digest[:12]}..., its "
            f"manifest says {manifest['library']['sha256'][:12]}...: not loaded")
    if os.path.lexists(target):
        raise FrictionlabFailure(f"{target}: holds no verified build for key {key[:12]}...; "
                                 "remove the folder (a cache entry) and run again")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = make_temp_dir(target)
    try:
        lib = tmp / manifest["library"]["file"]
        with open(lib, "wb") as fh:
            fh.write(package.library)
            fh.flush()
            os.fsync(fh.fileno())
        write_marker(tmp, "build")
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
        try:
            os.rename(tmp, target)
        except OSError:
            if not _matches(target, key):  # not another worker of this machine, first
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if not _matches(target, key):
        raise FrictionlabFailure(f"{target}: the installed build does not verify")
    return target
