"""The estimator as users call it: ``Estimator.step`` and ``Estimator.run(log)``.

One runner for every step (:mod:`frictionlab.runtime.step`): the integrated estimator
(methods ``integrated``, ``lateral``, ``longitudinal``) and the EKF baseline (method
``ekf``).  Backends: ``c`` (default; the generated code of the step in a shared library
through :mod:`frictionlab.runtime.native`) and ``casadi`` (the same step Function
evaluated by CasADi -- the reference the C backend is tested against).
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from frictionlab.errors import UserInputError
from frictionlab.io.validation import check_time_base
from frictionlab.models.parameters import ObserverGains, VehicleParameters
from frictionlab.models.signals import METHOD_SENSORS, missing_for
from frictionlab.runtime.codegen import BuildInfo, BuildInputs, ensure_build
from frictionlab.runtime.layout import FLAG_NAMES, MEAS_NAMES, OUT_NAMES
from frictionlab.runtime.modes import MODES
from frictionlab.runtime.native import NativeEstimator
from frictionlab.runtime.settings import EKFSettings, EstimatorSettings
from frictionlab.runtime.step import EKF_KINDS, METHODS, StepInputs, StepSpec, step_kind

if TYPE_CHECKING:  # the casadi backend's Functions come from the step itself
    import casadi as ca

log = logging.getLogger(__name__)

LATERAL_COLUMNS = ("t", "vx", "ax", "ay", "r", "delta", "tau_s", "tau_m")
"""The columns of the paper's lateral estimator (method ``lateral``)."""
WHEEL_COLUMNS = ("omega_fl", "omega_fr", "omega_rl", "omega_rr")
TORQUE_COLUMNS = ("tau_s", "tau_m")
CHUNK = 4096
"""Samples per call of the CasADi batch (``mapaccum``) in the ``casadi`` backend."""
MATRIX_ROWS = 4096
"""Rows of the measurement matrix assembled at a time (:func:`measurement_matrix`): the
block's columns and rows (0.6 MB) stay in the cache while they are interleaved."""


@dataclass(frozen=True)
class EstimateResult:
    """Estimates over a log: arrays of equal length; ``mode`` holds the numeric codes."""

    t: np.ndarray
    mu_hat: np.ndarray
    alpha_f_hat: np.ndarray
    mode: np.ndarray
    mu_lower: np.ndarray
    rejected: np.ndarray | None = None
    """Bit mask per sample of the measurements the glitch gate replaced
    (:func:`frictionlab.runtime.gate.rejected_channels`); None for files without it."""
    mu_std: np.ndarray | None = None
    """Standard deviation of ``mu_hat`` [-] per sample; None for files without it."""
    beta_hat: np.ndarray | None = None
    """Body sideslip angle ``atan(vy / vx)`` at the centre of gravity [rad], ISO sign
    (positive when the velocity points to the vehicle's left); None for files without it."""

    def rejection_counts(self) -> dict[str, int]:
        """Samples replaced by the glitch gate, per channel (only channels with any)."""
        if self.rejected is None:
            return {}
        bits = np.asarray(np.round(self.rejected), dtype=np.int64)
        counts = {n: int(np.count_nonzero(bits >> i & 1)) for i, n in enumerate(MEAS_NAMES)}
        return {n: c for n, c in counts.items() if c}

    @property
    def mode_names(self) -> list[str]:
        """Mode of each sample by name (:data:`frictionlab.runtime.modes.MODES`)."""
        return [MODES[int(round(m))] for m in self.mode]


def method_flags(method: str, has_wheel_speeds: bool, has_delta_dot: bool,
                 has_torques: bool = True) -> np.ndarray:
    """Flag vector (:data:`FLAG_NAMES`) of an estimator variant and the available channels.

    Without steering torques the integrated step's aligning-moment estimators (the Eq. 21
    observer and the aligning-moment peak) are switched off: they would read zeros.
    """
    if method not in METHODS:
        raise UserInputError(f"unknown method {method!r}; expected one of {sorted(METHODS)}")
    on = set(METHODS[method])
    if not has_torques and step_kind(method) == "integrated":
        on -= {"enable_lateral", "enable_aligning_peak"}
    vals = {n: float(n in on) for n in FLAG_NAMES}
    vals.update(has_wheel_speeds=float(has_wheel_speeds), has_delta_dot=float(has_delta_dot),
                reset=0.0, hold=0.0)
    return np.array([vals[n] for n in FLAG_NAMES])


def measurement_matrix(log: Mapping[str, np.ndarray], method: str = "integrated"
                       ) -> tuple[np.ndarray, bool, bool]:
    """``(meas (n, n_meas), has_wheel_speeds, has_delta_dot)`` from canonical log columns.

    The columns `method` requires (:data:`~frictionlab.models.signals.METHOD_SENSORS`)
    must be present; missing optional channels are zero-filled and flagged (no wheel
    speeds: no slip ratios and no longitudinal estimators, with a warning for a method
    that has them).  Zero-filled steering torques are never read: the methods that
    would read them (``lateral``) require them, the integrated step is run with its
    aligning-moment estimators switched off (:func:`method_flags`).

    Raises
    ------
    UserInputError
        A required column is missing (named, with the method), or a value is not finite.
    """
    if method not in METHODS:
        raise UserInputError(f"unknown method {method!r}; expected one of {sorted(METHODS)}")
    missing = missing_for(method, log)
    if missing:
        raise UserInputError(f"the log lacks {list(missing)}: method {method!r} needs "
                             f"{list(METHOD_SENSORS[method].required)}")
    n = len(log["t"])
    has_w = all(c in log for c in WHEEL_COLUMNS)
    if not has_w and method in ("integrated", "longitudinal"):
        warnings.warn("no wheel speeds in the log: longitudinal estimators disabled, lateral "
                      "estimation only", stacklevel=2)
    has_dd = "delta_dot" in log
    zeros = np.zeros(n)
    cols = [np.asarray(log[name], dtype=float)
            if name in log and (name not in WHEEL_COLUMNS or has_w) else zeros
            for name in MEAS_NAMES]
    meas = np.empty((n, len(MEAS_NAMES)))
    # interleaved a block of rows at a time, checked while it is in the cache: a whole
    # stack and transposing copy moved the 49 MB of a 1-hour 100 Hz log twice (50-200 ms
    # on the loaded 2-core machine of 2026-12-17, 17-50 ms in blocks)
    for i0 in range(0, n, MATRIX_ROWS):
        block = meas[i0:i0 + MATRIX_ROWS]
        np.stack([c[i0:i0 + MATRIX_ROWS] for c in cols], axis=1, out=block)
        if not np.isfinite(block).all():
            raise UserInputError("the log has non-finite values; the estimator needs finite "
                                 "inputs")
    return meas, has_w, has_dd


def has_torques(columns) -> bool:
    """Whether a log (its column names) has both steering torques ``tau_s``, ``tau_m``."""
    cols = set(columns)
    return all(c in cols for c in TORQUE_COLUMNS)


def resolve_method(requested: str | None, columns) -> tuple[str, list[str]]:
    """The method that runs on a log with these columns, and notices saying why.

    ``None`` (nothing asked for) means ``integrated``.  Without the steering torques the
    aligning-moment estimators cannot run: ``integrated`` and ``ekf`` then run the
    force-only EKF (``force``); ``lateral`` (the paper's observer alone) is refused.

    Raises
    ------
    UserInputError
        For an unknown method, or one whose required columns the log lacks (the message
        names the columns and a method that can run).
    """
    method = requested or "integrated"
    if method not in METHODS:
        raise UserInputError(f"unknown method {method!r}; expected one of {sorted(METHODS)}")
    notices: list[str] = []
    cols = set(columns)
    if method in ("integrated", "ekf") and not has_torques(cols):
        lost = ("" if method == "ekf" or not all(w in cols for w in WHEEL_COLUMNS) else
                "; the wheel-speed estimators are not part of it (--method longitudinal "
                "runs them alone)")
        notices.append(f"no steering torques (tau_s, tau_m) in the log: the aligning-moment "
                       f"estimators (Eq. 5, Eq. 21) cannot run, so --method {method} runs "
                       f"the force-only estimator (--method force: EKF on m ay and Iz r_dot, "
                       f"Eq. 38){lost}")
        method = "force"
    missing = missing_for(method, cols)
    if missing:
        can = [m for m in METHODS if not missing_for(m, cols)]
        hint = (f"; methods this log supports: {', '.join(can)}" if can else
                "; no estimation method can run on it")
        raise UserInputError(f"missing required column(s) {', '.join(map(repr, missing))} "
                             f"(needed for --method {method}){hint}")
    return method, notices


def _fill_held(values: np.ndarray, hold: np.ndarray) -> np.ndarray:
    """Non-finite values at held samples replaced by the last finite one (else 0)."""
    bad = hold & ~np.isfinite(values)
    if not bad.any():
        return values
    ok = ~bad
    idx = np.where(ok, np.arange(len(values)), 0)
    np.maximum.accumulate(idx, out=idx)
    filled = values[idx]
    filled[~np.isfinite(filled) & hold] = 0.0
    return filled


def run_inputs(log: Mapping[str, np.ndarray], quality, method: str, rate: float):
    """``(t, meas, flags, dt)`` of a whole log for a step Function (see :meth:`Estimator.run`).

    ``quality.hold`` sets the ``hold`` flag (held samples may be NaN: they are replaced by
    the last valid value); ``quality.reset`` sets ``reset`` and the nominal interval
    ``1 / rate`` [s] for that sample, so the gap before it is not integrated over.
    """
    n = len(log["t"])
    hold = reset = None
    if quality is not None:
        hold = np.asarray(quality.hold, dtype=bool)
        reset = np.asarray(quality.reset, dtype=bool)
        if hold.shape != (n,) or reset.shape != (n,):
            raise UserInputError(f"quality flags of shape {hold.shape}/{reset.shape} for "
                                 f"a log of {n} samples")
        if hold.any():  # else nothing to fill: the log (and its source) as it is
            log = {k: (_fill_held(np.asarray(v, dtype=float), hold) if k != "t" else v)
                   for k, v in log.items()}
    meas, has_w, has_dd = measurement_matrix(log, method)
    torques = has_torques(log)
    if not torques and method == "ekf":
        raise UserInputError("the log lacks 'tau_s', 'tau_m': the EKF with the aligning-moment "
                             "measurement needs them; method 'force' measures Iz r_dot instead")
    if not torques and step_kind(method) == "integrated":
        warnings.warn("no steering torques (tau_s, tau_m) in the log: the aligning-moment "
                      "estimators are off, so mu_hat comes from the wheel-speed estimators "
                      "only; method 'force' estimates mu from the lateral forces",
                      stacklevel=2)
    t = np.asarray(log["t"], dtype=float)
    # the CLI checks this on reading; a log handed over in code gets the same check (t in
    # ms or h would otherwise give mu_hat = mu_max and open_loop everywhere, silently)
    check_time_base(t, getattr(log, "source", None))
    dt = sample_intervals(t, 1.0 / rate)
    flags = np.tile(method_flags(method, has_w, has_dd, torques), (len(t), 1))
    if hold is not None:
        flags[:, FLAG_NAMES.index("hold")] = hold
        flags[:, FLAG_NAMES.index("reset")] = reset & ~hold
        dt = np.where(reset, 1.0 / rate, dt)
    return t, meas, flags, dt


def estimate_result(t: np.ndarray, out: np.ndarray) -> EstimateResult:
    """An :class:`EstimateResult` from the ``(n, n_out)`` output rows of a step Function
    (:data:`~frictionlab.runtime.layout.OUT_NAMES`)."""
    return EstimateResult(t, out[:, 0].copy(), out[:, 1].copy(), out[:, 2].copy(),
                          out[:, 3].copy(), out[:, 4].copy(), out[:, 5].copy(),
                          out[:, 6].copy())


def sample_intervals(t: np.ndarray, nominal: float) -> np.ndarray:
    """``dt`` per sample [s]: the first is the nominal interval."""
    t = np.asarray(t, dtype=float)
    return np.concatenate([[nominal], np.diff(t)]) if len(t) else np.zeros(0)


class Estimator:
    """Any estimator step (:class:`~frictionlab.runtime.step.StepSpec`) on either backend.

    Parameters
    ----------
    vehicle, gains, settings : the configs (their content hash keys the build; the EKF
        uses no ``gains``, they may be None there)
    backend : ``"c"`` (the generated step in a shared library) or ``"casadi"``
    build_dir : build folder for the C backend (default: the cache, keyed by the hash)
    method : ``integrated``, ``lateral``, ``longitudinal`` (the integrated step with the
        flags of :data:`METHODS`) or ``ekf`` (the EKF step)
    ekf_settings : the EKF's noise settings (``ekf`` only; default: the packaged
        ``estimator/ekf.yaml``); they enter the build key of the EKF

    The C backend builds nothing in Python when a matching build exists: the step
    Function is built only by the ``casadi`` backend or when a C build is needed. See
    :meth:`from_step` to run a step built elsewhere.
    """

    def __init__(self, vehicle: VehicleParameters, gains: ObserverGains | None,
                 settings: EstimatorSettings, backend: str = "c",
                 build_dir: str | Path | None = None, method: str = "integrated",
                 ekf_settings: EKFSettings | None = None, *, step: StepSpec | None = None):
        if backend not in ("c", "casadi"):
            raise UserInputError(f"unknown backend {backend!r}; expected 'c' or 'casadi'")
        kind = step_kind(method)
        if step is not None:
            if step.kind != kind:
                raise UserInputError(f"method {method!r} runs the {kind} step, not the "
                                     f"{step.kind} step")
            inputs = step.inputs
        else:
            inputs = StepInputs(vehicle, gains, settings, kind, ekf_settings)
        self.backend, self.method, self.kind = backend, method, kind
        self.settings = inputs.settings
        self.ekf_settings = inputs.ekf
        self._inputs = BuildInputs.of(inputs)
        self.build: BuildInfo | None = None
        self._native: NativeEstimator | None = None
        self._batch: dict[int, ca.Function] = {}
        if backend == "c":
            self.build = ensure_build(self._inputs, Path(build_dir) if build_dir else None,
                                      step=step)
            # the key does not depend on the compiler: a prebuilt library loads without one
            self._native = NativeEstimator(self.build.folder, self._inputs.key())
            self.memory_names = tuple(self.build.manifest["layout"]["memory"])
            self._initial = self._native.initial_memory()
            self.step = self._bound_native_step()
        else:
            self._step = step if step is not None else self._inputs.build_step()
            self.memory_names = self._step.memory
            self._initial = np.array(self._step.initial_memory, dtype=float)
        self._initial.setflags(write=False)
        self._mem = self._initial.copy()

    @classmethod
    def from_step(cls, step: StepSpec, backend: str = "casadi",
                  build_dir: str | Path | None = None, method: str | None = None) -> Estimator:
        """Run an already built step (``method``: default ``integrated`` or ``ekf`` by the
        step's kind); the C backend generates C from this very Function if it builds."""
        i = step.inputs
        default = {"ekf_force": "force"}.get(step.kind, step.kind)
        return cls(i.vehicle, i.gains, i.settings, backend, build_dir,
                   method or default, i.ekf, step=step)

    # -- state -------------------------------------------------------------------
    @property
    def memory(self) -> np.ndarray:
        """A copy of the estimator memory (names: ``memory_names``)."""
        return self._mem.copy()

    def reset(self) -> None:
        """Forget everything (back to the memory before the first sample)."""
        self._mem = self._initial.copy()

    # -- evaluation ----------------------------------------------------------------
    def step(self, meas: np.ndarray, dt: float, flags: np.ndarray | None = None) -> np.ndarray:
        """One sample: ``meas`` in the order of :data:`MEAS_NAMES`, ``dt`` [s]; returns
        ``(mu_hat, alpha_f_hat, mode, mu_lower, rejected, mu_std, beta_hat)`` (a new array).

        ``flags`` (:data:`FLAG_NAMES`) default to the method's with wheel speeds and
        without a logged ``delta_dot``.
        """
        if flags is None:
            flags = self._default_flags()
        if self._native is not None:
            return self._native.step(self._mem, meas, flags, dt).copy()
        mem, out = self._step.function(self._mem, meas, flags, dt)
        self._mem = np.asarray(mem).ravel()
        return np.asarray(out).ravel()

    def _bound_native_step(self):
        """:meth:`step` of the C backend with the native call and the default flags
        looked up once (an instance attribute: about 0.1 us less per call than the
        method).  It reads ``_mem`` per call, so :meth:`reset` takes effect; after
        :meth:`close` it raises (the library was closed)."""
        native_step, default, this = self._native.step, self._default_flags(), self

        def step(meas: np.ndarray, dt: float, flags: np.ndarray | None = None) -> np.ndarray:
            return native_step(this._mem, meas, default if flags is None else flags,
                               dt).copy()

        step.__doc__ = Estimator.step.__doc__
        return step

    def _default_flags(self) -> np.ndarray:
        flags = getattr(self, "_flags_default", None)
        if flags is None:
            flags = self._flags_default = method_flags(self.method, True, False)
        return flags

    def run_arrays(self, meas: np.ndarray, flags: np.ndarray, dt: np.ndarray,
                   return_memory: bool = False):
        """Many samples: ``meas`` (n, n_meas), ``flags`` (n, n_flags), ``dt`` (n,) [s].

        Returns
        -------
        out : ndarray (n, n_out)
        memory : ndarray (n, n_mem), only with ``return_memory`` (the memory after each
            sample; on the C backend this runs the samples one call each)
        """
        if self._native is not None:
            if not return_memory:
                return self._native.run(self._mem, meas, flags, dt)
            return self._native_with_memory(meas, flags, dt)
        n = len(dt)
        outs, mems = [], []
        for i0 in range(0, n, CHUNK):
            i1 = min(n, i0 + CHUNK)
            m = i1 - i0
            if m not in self._batch:
                self._batch[m] = self._step.function.mapaccum(m)
            mem, out = self._batch[m](self._mem, np.asarray(meas[i0:i1]).T,
                                      np.asarray(flags[i0:i1]).T, np.asarray(dt[i0:i1]))
            mem = np.asarray(mem)
            self._mem = mem[:, -1].ravel()
            outs.append(np.asarray(out).T)
            if return_memory:
                mems.append(mem.T)
        out = np.vstack(outs) if outs else np.zeros((0, len(OUT_NAMES)))
        if return_memory:
            return out, (np.vstack(mems) if mems else np.zeros((0, len(self.memory_names))))
        return out

    def _native_with_memory(self, meas, flags, dt):
        n = len(dt)
        out = np.empty((n, len(OUT_NAMES)))
        mems = np.empty((n, len(self.memory_names)))
        for i in range(n):
            out[i] = self._native.step(self._mem, meas[i], flags[i], dt[i])
            mems[i] = self._mem
        return out, mems

    def run(self, log: Mapping[str, np.ndarray], quality=None) -> EstimateResult:
        """Estimate over a whole log (canonical columns) from the current memory.

        Parameters
        ----------
        log : Mapping[str, ndarray]
            Canonical columns (SI units).
        quality : object with bool arrays ``hold``, ``reset`` (and ``bridged``), optional
            Per-sample flags, e.g. :class:`frictionlab.ingest.Quality`.  ``hold`` sets
            the ``hold`` flag (estimates frozen, mode ``open_loop``; the log may be NaN
            there, such values are replaced by the last valid one); ``reset`` sets the
            ``reset`` flag (filters restart, mu_hat kept) and replaces that sample's
            interval by the nominal one (the gap before it is not integrated over).
            None: every sample valid (the behaviour without flags).
        """
        t, meas, flags, dt = run_inputs(log, quality, self.method, self.settings.rate)
        return estimate_result(t, self.run_arrays(meas, flags, dt))

    def close(self) -> None:
        """Release the native library."""
        if self._native is not None:
            self._native.close()
            self._native = None

    def __enter__(self) -> Estimator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class EKFEstimator(Estimator):
    """The EKF baseline (:mod:`frictionlab.runtime.ekf`): an :class:`Estimator` with
    ``method="ekf"`` and the covariance helper.

    Parameters
    ----------
    vehicle : vehicle parameters
    settings : the integrated estimator's settings (filters, guards, clamps, rate)
    ekf : noise covariances (default: the packaged ``estimator/ekf.yaml``)
    backend : ``"casadi"`` (default) or ``"c"``
    build_dir : build folder of the C backend (default: the cache)
    method : ``"ekf"`` (second measurement: the Eq. 5 aligning moment) or ``"force"``
        (second measurement: ``Iz r_dot``; no steering torques needed)

    Examples
    --------
    >>> with EKFEstimator(load_vehicle("jaguar_s_type"),
    ...                   load_estimator_settings(None)) as est:   # doctest: +SKIP
    ...     result = est.run(read_log("d.csv"))
    """

    def __init__(self, vehicle: VehicleParameters, settings: EstimatorSettings,
                 ekf: EKFSettings | None = None, backend: str = "casadi",
                 build_dir: str | Path | None = None, method: str = "ekf"):
        if step_kind(method) not in EKF_KINDS:
            raise UserInputError(f"method {method!r} is not an EKF (expected 'ekf' or "
                                 "'force')")
        super().__init__(vehicle, None, settings, backend, build_dir, method, ekf)

    @property
    def ekf(self) -> EKFSettings:
        """The EKF's noise settings in use."""
        return self.ekf_settings

    @property
    def covariance(self) -> np.ndarray:
        """The present covariance ``P`` (2 x 2) of ``(alpha_f [rad], mu [-])``."""
        i = self.memory_names.index("P_aa")
        return self._mem[i:i + 4].reshape(2, 2).copy()


def create_estimator(vehicle: VehicleParameters, gains: ObserverGains,
                     settings: EstimatorSettings, backend: str = "c",
                     build_dir: str | Path | None = None, method: str = "integrated",
                     ekf_settings=None):
    """An :class:`Estimator` for ``method``; for ``method="ekf"`` an :class:`EKFEstimator`
    (the same runner, with :attr:`EKFEstimator.covariance`).

    Parameters
    ----------
    vehicle, gains, settings, backend, build_dir, method : as for :class:`Estimator`
        (the EKF ignores ``gains``; its C build has its own key, so give it its own
        ``build_dir`` -- a folder holding the integrated build would be rebuilt)
    ekf_settings : EKFSettings, optional
        EKF noise covariances (default: the packaged ``estimator/ekf.yaml``); also the
        integrated step's with ``lateral_channel: ekf``.
    """
    if step_kind(method) in EKF_KINDS:
        return EKFEstimator(vehicle, settings, ekf_settings, backend=backend,
                            build_dir=build_dir, method=method)
    # the integrated step reads the EKF's settings too with lateral_channel: ekf
    return Estimator(vehicle, gains, settings, backend, build_dir, method, ekf_settings)
