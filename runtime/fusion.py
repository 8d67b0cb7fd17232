"""The integrated estimator with the EKF as its lateral channel (``lateral_channel: ekf``).

One step ``step(mem, meas, flags, dt) -> (mem_next, out)`` with the layout of every
other step (:mod:`frictionlab.runtime.layout`), made of the two steps that already
exist: the integrated estimator (Table 3, Fig. 13; :func:`~frictionlab.runtime.estimator.
build_step`) and the EKF on the Eq. 5 aligning moment (:func:`~frictionlab.runtime.ekf.
build_ekf_step`).  Both run on every sample; a small SX function ``fuse`` then joins
them:

* **friction**: the integrated estimator's switching decides which Table 3 estimator
  is trusted.  In its ``lateral`` and ``aligning_peak`` modes (medium and large lateral
  excitation) the EKF's ``mu`` is the output and is written into the integrated memory
  (so it is held, and handed to the longitudinal estimators, as the observer's would
  be); the reported ``mu_std`` is the EKF's standard deviation and the integrated
  tracker's channel model error together, ``sqrt(P_mu + sigma_int^2)``: ``P_mu`` knows
  the measurement noise, not the tire-model error, which is a bias.  In the
  longitudinal modes (``long_small_slip``, ``long_large_slip``) the integrated estimate
  is the output and the EKF's ``mu`` is set to it (its covariance is kept), so a corner
  after a straight starts from the longitudinal estimate.  In ``open_loop`` the
  integrated estimator holds its estimate and, when it has its longitudinal estimators
  (method ``integrated`` with wheel speeds), the EKF's ``mu`` is held with it: the
  switching found no excitation there, and an EKF left to run on such samples drifts on
  the tire model's error (Magic-Formula ``daily_driving``, lane changes at a front
  utilisation of about 0.1: from 0.89 to 0.6 in 5 s on a 0.925 road).  The drifted
  estimate fed back: a lower ``mu`` gives a larger slip angle, which opened the lateral
  gate, which reported the drifted ``mu`` (``docs/estimator.md``, "Lateral channel").
  With the lateral channel alone (method ``lateral``) the held value is the EKF's own,
  and the EKF runs on by itself there: measured, that is the better of the two for it;
* **slip angle**: the EKF's ``alpha_f`` (and ``beta``) is the output in every mode
  and replaces the integrated observer's memory, so the Eq. 37 open-loop observer no
  longer drifts outside the lateral mode and the excitation gate of Fig. 13 reads the
  better slip angle;
* ``mode``, ``mu_lower`` and ``rejected`` are the integrated estimator's (the moment
  lower bound is reported, it does not floor the EKF's ``mu``);
* **the moment window restarts** where the EKF reports below the bound (in the lateral
  modes): its maximum then holds moments of an earlier surface, which bound nothing on
  this one.  Kept, it lifted the held estimate back to the old surface's as soon as the
  mode left lateral: on the Brush truth's ``lateral_excitation``, a drop from 0.925 to
  0.375 mid-manoeuvre, from 0.39 to 0.52-0.71 for up to 2.3 s.

Why: on Magic-Formula truth the paper's observer with the identified Brush settles
0.135 low on concrete under lateral excitation, while the EKF with the identified
similarity tire and trail (``vehicle.lateral_tire``) settles within 0.03
(``docs/estimator.md``, "Lateral channel").  The paper's observer stays the estimator
config's default (``lateral_channel: observer``, or the key left out); the packaged run
settings of ``frictionlab run`` select the EKF.  Cost: the EKF's step on top of the
integrated one (about twice the time per sample).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from frictionlab.runtime.ekf import EKFStep
from frictionlab.runtime.estimator import StepFunction
from frictionlab.runtime.layout import FLAG_NAMES, MEAS_NAMES, OUT_NAMES
from frictionlab.runtime.modes import ALIGNING_PEAK, LATERAL, LONG_LARGE_SLIP, LONG_SMALL_SLIP

EKF_PREFIX = "ekf_"
"""Prefix of the EKF's memory entries in the joined memory."""

_OUT = {n: i for i, n in enumerate(OUT_NAMES)}


def fused_memory(integrated: StepFunction, ekf: EKFStep) -> tuple[str, ...]:
    """Names of the joined memory: the integrated step's, then the EKF's prefixed."""
    return (*integrated.memory, *(EKF_PREFIX + n for n in ekf.memory))


def _fuse(integrated: StepFunction, ekf: EKFStep) -> ca.Function:
    """``fuse(i_next, i_out, e_next, e_out, flags) -> (mem_next, out)`` (see the module
    notes)."""
    n_i, n_e, n_o = len(integrated.memory), len(ekf.memory), len(OUT_NAMES)
    i_next, e_next = ca.SX.sym("i_next", n_i), ca.SX.sym("e_next", n_e)
    i_out, e_out = ca.SX.sym("i_out", n_o), ca.SX.sym("e_out", n_o)
    flags = ca.SX.sym("flags", len(FLAG_NAMES))
    f_ = {n: flags[k] > 0.5 for k, n in enumerate(FLAG_NAMES)}
    ii = {n: k for k, n in enumerate(integrated.memory)}
    ie = {n: k for k, n in enumerate(ekf.memory)}
    mode = i_out[_OUT["mode"]]
    lateral = ca.logic_or(ca.fabs(mode - LATERAL) < 0.5, ca.fabs(mode - ALIGNING_PEAK) < 0.5)

    mu_hat = ca.if_else(lateral, e_out[_OUT["mu_hat"]], i_out[_OUT["mu_hat"]])
    # the EKF's P_mu knows the measurement noise, not the tire-model error (a bias, not
    # white): the integrated tracker's channel model error is added to it
    mu_std = ca.if_else(lateral, ca.sqrt(e_out[_OUT["mu_std"]]**2 + i_out[_OUT["mu_std"]]**2),
                        i_out[_OUT["mu_std"]])
    i_new = [i_next[k] for k in range(n_i)]
    i_new[ii["mu"]] = mu_hat
    i_new[ii["alpha_f"]] = e_out[_OUT["alpha_f_hat"]]
    # the EKF, trusted in the lateral modes, below the moment bound (Eq. 26): the window
    # holds moments of an earlier surface (a drop to a lower friction within
    # peak_window), which prove nothing of this one; it restarts, else the bound would
    # lift the held estimate back to the old surface's as soon as the mode leaves lateral
    stale = ca.logic_and(lateral, e_out[_OUT["mu_hat"]] < i_out[_OUT["mu_lower"]])
    for name in ("peak_current", *(n for n in integrated.memory if n.startswith("peak_block_"))):
        i_new[ii[name]] = ca.if_else(stale, 0.0, i_next[ii[name]])

    # outside the lateral modes the EKF carries the integrated estimate: a longitudinal
    # estimator's, or the held one where the switching found no excitation, if there are
    # longitudinal estimators to hold it (its own covariance is kept: it knows how much
    # the lateral measurements have said); the lateral channel alone lets it run on
    longitudinal = ca.logic_and(
        f_["has_wheel_speeds"],
        ca.logic_or(f_["enable_long_small_slip"], f_["enable_long_large_slip"]))
    follows = ca.logic_and(ca.logic_not(lateral), ca.logic_or(
        longitudinal, ca.logic_or(ca.fabs(mode - LONG_SMALL_SLIP) < 0.5,
                                  ca.fabs(mode - LONG_LARGE_SLIP) < 0.5)))
    e_new = [e_next[k] for k in range(n_e)]
    e_new[ie["mu"]] = ca.if_else(follows, i_out[_OUT["mu_hat"]], e_next[ie["mu"]])

    out = [i_out[k] for k in range(n_o)]
    out[_OUT["mu_hat"]] = mu_hat
    out[_OUT["mu_std"]] = mu_std
    out[_OUT["alpha_f_hat"]] = e_out[_OUT["alpha_f_hat"]]
    out[_OUT["beta_hat"]] = e_out[_OUT["beta_hat"]]
    return ca.Function("fuse", [i_next, i_out, e_next, e_out, flags],
                       [ca.vertcat(*i_new, *e_new), ca.vertcat(*out)],
                       ["i_next", "i_out", "e_next", "e_out", "flags"], ["mem_next", "out"],
                       {"cse": True})


def build_fused_step(integrated: StepFunction, ekf: EKFStep) -> StepFunction:
    """The integrated step with the EKF as its lateral channel (see the module notes).

    Parameters
    ----------
    integrated : the integrated estimator's step (its mode decision and estimators)
    ekf : the Eq. 5 EKF step built for the same vehicle and settings

    Returns
    -------
    StepFunction
        ``function`` is an MX Function calling the two steps and ``fuse``; ``parts``
        holds the integrated step's parts plus ``ekf`` and ``fuse``.
    """
    n_i, n_e = len(integrated.memory), len(ekf.memory)
    mem = ca.MX.sym("mem", n_i + n_e)
    meas = ca.MX.sym("meas", len(MEAS_NAMES))
    flags = ca.MX.sym("flags", len(FLAG_NAMES))
    dt = ca.MX.sym("dt")
    i_next, i_out = integrated.function(mem[:n_i], meas, flags, dt)
    e_next, e_out = ekf.function(mem[n_i:], meas, flags, dt)
    fuse = _fuse(integrated, ekf)
    mem_next, out = fuse(i_next, i_out, e_next, e_out, flags)
    fn = ca.Function("step", [mem, meas, flags, dt], [mem_next, out],
                     ["mem", "meas", "flags", "dt"], ["mem_next", "out"])
    init = np.concatenate([integrated.initial_memory, ekf.initial_memory])
    parts = dict(integrated.parts, ekf=ekf.function, fuse=fuse)
    return StepFunction(fn, fused_memory(integrated, ekf), init, integrated.n_sub, parts)


__all__ = ["EKF_PREFIX", "build_fused_step", "fused_memory"]
