"""Evaluation of friction estimates against a log's ``mu_ref`` (Fig. 23a metrics).

Per surface patch (a run of constant ``mu_ref``): the steady-state error, mean
``|mu_hat - mu|`` over the last half of the patch; the tracking delay after each
surface change, the time until ``|mu_hat - mu| < tolerance`` holds for ``hold``
seconds (a change never tracked within its patch is *untracked*, counted apart and not
averaged into the delays); the occupancy of each estimator mode; the fraction of valid
estimates.  With the simulator's truth: the share of *excited* samples per patch (front
tires using at least :data:`EXCITATION_UTILISATION` of their friction, or a wheel
slipping at least :data:`EXCITATION_SLIP`), the front slip-angle RMS error where
``|a_y| > 1 m/s^2``, and with ``mu_std`` the coverage of ``mu_hat +- 2 mu_std`` on the
excited samples.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from frictionlab.errors import UserInputError
from frictionlab.models.vehicle import slip_angles

DELAY_TOLERANCE = 0.1
"""|mu_hat - mu| below which an estimate counts as tracking [-]."""

DELAY_HOLD = 1.0
"""Time the estimate must stay within the tolerance [s]."""

EXCITATION_UTILISATION = 0.3
"""Front-axle friction utilisation ``sum|Fy| / (mu sum Fz)`` [-] above which a sample is
excited (issue targets: friction is observable from the lateral channel)."""

EXCITATION_SLIP = 0.003
"""``|kappa|`` [-] of any wheel above which a sample is excited (longitudinal channel)."""

EXCITED_PATCH_SHARE = 0.1
"""Share of excited samples above which a patch counts as excited [-]."""

ALPHA_RMS_MIN_AY = 1.0
"""|a_y| [m/s^2] above which the slip-angle estimate is scored."""


@dataclass(frozen=True)
class PatchMetrics:
    """Metrics of one surface patch.

    Attributes
    ----------
    t_start, t_end : patch limits [s]
    mu : the patch friction [-]
    steady_state_error : mean |mu_hat - mu| over the last half of the patch [-]
    delay : time from the patch start until tracking (None for the first patch,
        ``inf`` if it never tracks within the patch) [s]
    excited_share : share of the patch's samples that are excited (None without truth)
    """

    t_start: float
    t_end: float
    mu: float
    steady_state_error: float
    delay: float | None
    excited_share: float | None = None

    @property
    def excited(self) -> bool | None:
        """The patch counts as excited (None without truth)."""
        if self.excited_share is None:
            return None
        return self.excited_share >= EXCITED_PATCH_SHARE


def surface_patches(t: np.ndarray, mu_ref: np.ndarray, min_duration: float = 2.0,
                    atol: float = 1e-3) -> list[tuple[int, int, float]]:
    """Runs of constant ``mu_ref`` as ``(first_index, last_index + 1, mu)``.

    Samples inside a smooth transition (changing by more than ``atol``) join no patch;
    runs shorter than ``min_duration`` [s] are dropped.
    """
    mu_ref = np.asarray(mu_ref, dtype=float)
    patches: list[tuple[int, int, float]] = []
    start = 0
    for i in range(1, len(mu_ref) + 1):
        if i == len(mu_ref) or abs(mu_ref[i] - mu_ref[start]) > atol:
            if t[i - 1] - t[start] >= min_duration:
                patches.append((start, i, float(np.median(mu_ref[start:i]))))
            start = i
    return patches


def tracking_delay(t: np.ndarray, err: np.ndarray, tolerance: float = DELAY_TOLERANCE,
                   hold: float = DELAY_HOLD) -> float:
    """Time from ``t[0]`` until ``err < tolerance`` holds for ``hold`` s (``inf`` if never)."""
    ok = np.abs(err) < tolerance
    for i in np.flatnonzero(ok):
        j = np.searchsorted(t, t[i] + hold)
        if j > len(t):
            break
        if t[min(j, len(t) - 1)] - t[i] < hold - 1e-9:
            break
        if np.all(ok[i:j]):
            return float(t[i] - t[0])
    return float("inf")


def evaluate_patches(t: Sequence[float], mu_hat: Sequence[float],
                     mu_ref: Sequence[float],
                     excited: np.ndarray | None = None) -> list[PatchMetrics]:
    """Steady-state error, tracking delay and (with ``excited``) excited share per patch."""
    t = np.asarray(t, dtype=float)
    mu_hat = np.asarray(mu_hat, dtype=float)
    mu_ref = np.asarray(mu_ref, dtype=float)
    out = []
    for n, (i0, i1, mu) in enumerate(surface_patches(t, mu_ref)):
        half = i0 + (i1 - i0) // 2
        sse = float(np.mean(np.abs(mu_hat[half:i1] - mu)))
        delay = None if n == 0 else tracking_delay(t[i0:i1], mu_hat[i0:i1] - mu)
        share = None if excited is None else float(np.mean(excited[i0:i1]))
        out.append(PatchMetrics(float(t[i0]), float(t[i1 - 1]), mu, sse, delay, share))
    return out


def tracked_delays(patches: Sequence[PatchMetrics],
                   excited_only: bool = False) -> tuple[list[float], int]:
    """Delays [s] of the surface changes that were tracked, and the number never tracked
    within their patch (reported apart: a delay equal to the patch length would be a
    number the estimator never achieved).  ``excited_only``: only the changes into an
    excited patch (:attr:`PatchMetrics.excited`; none without truth)."""
    delays, untracked = [], 0
    for p in patches:
        if p.delay is None or (excited_only and not p.excited):
            continue
        if np.isfinite(p.delay):
            delays.append(p.delay)
        else:
            untracked += 1
    return delays, untracked


def excited_samples(truth: Mapping[str, np.ndarray]) -> np.ndarray:
    """Samples where friction is observable, from the simulator's truth signals.

    Front utilisation ``(|Fy_fl| + |Fy_fr|) / (mu_front (Fz_fl + Fz_fr))`` of at least
    :data:`EXCITATION_UTILISATION`, or any wheel with ``|kappa| >=``
    :data:`EXCITATION_SLIP`.
    """
    fy = np.abs(np.asarray(truth["Fy_fl"])) + np.abs(np.asarray(truth["Fy_fr"]))
    fz = np.asarray(truth["Fz_fl"]) + np.asarray(truth["Fz_fr"])
    mu = np.asarray(truth["mu_front"]) if "mu_front" in truth else np.asarray(truth["mu_cg"])
    util = fy / np.maximum(mu * fz, 1.0)
    slip = np.max(np.abs([np.asarray(truth[f"kappa_{w}"]) for w in ("fl", "fr", "rl", "rr")]),
                  axis=0)
    return (util >= EXCITATION_UTILISATION) | (slip >= EXCITATION_SLIP)


def mode_occupancy(modes: Sequence[str], names: Sequence[str]) -> dict[str, float]:
    """Fraction of samples spent in each mode."""
    modes = np.asarray(modes)
    return {n: float(np.mean(modes == n)) for n in names}


def as_dict(patches: Sequence[PatchMetrics]) -> list[Mapping[str, float | None]]:
    """Plain dicts (for JSON)."""
    return [dict(vars(p)) for p in patches]


@dataclass(frozen=True)
class Evaluation:
    """All metrics of one estimate against one log.

    Attributes
    ----------
    patches : per surface patch metrics
    mean_steady_state_error : mean over patches [-]
    mean_delay : mean over the tracked surface changes [s] (None if none was tracked)
    untracked : number of changes never tracked within their patch
    mode_occupancy : fraction of samples per mode
    valid_fraction : fraction of samples where an estimator updates mu (mode not
        ``open_loop``)
    alpha_f_rmse : rms error of the slip-angle estimate [rad] while moving, against the
        truth's (or, without truth, the one computed from ``vy_ref``); None without either
    alpha_f_rmse_cornering : the same where ``|a_y| > 1 m/s^2`` [rad]
    mu_std_coverage : share of excited samples with ``|mu_hat - mu| <= 2 mu_std`` [-]
        (None without ``mu_std`` or truth)
    excited_share : share of excited samples in the whole log (None without truth)
    """

    patches: tuple[PatchMetrics, ...]
    mean_steady_state_error: float
    mean_delay: float | None
    untracked: int
    mode_occupancy: Mapping[str, float]
    valid_fraction: float
    alpha_f_rmse: float | None
    alpha_f_rmse_cornering: float | None = None
    mu_std_coverage: float | None = None
    excited_share: float | None = None

    def as_dict(self) -> dict:
        """Plain dict for JSON (``inf`` delays as None)."""
        def clean(v):
            return None if isinstance(v, float) and not np.isfinite(v) else v

        return {
            "patches": [{**{k: clean(v) for k, v in vars(p).items()}, "excited": p.excited}
                        for p in self.patches],
            "mean_steady_state_error": self.mean_steady_state_error,
            "mean_delay": self.mean_delay, "untracked_changes": self.untracked,
            "mode_occupancy": dict(self.mode_occupancy), "valid_fraction": self.valid_fraction,
            "alpha_f_rmse_rad": self.alpha_f_rmse,
            "alpha_f_rmse_cornering_rad": self.alpha_f_rmse_cornering,
            "mu_std_coverage": self.mu_std_coverage, "excited_share": self.excited_share,
        }


def evaluate(t, mu_hat, modes: Sequence[str], log: Mapping[str, np.ndarray], a: float,
             alpha_f_hat=None, mode_names: Sequence[str] = (),
             truth: Mapping[str, np.ndarray] | None = None, mu_std=None) -> Evaluation:
    """Evaluate an estimate against a log with ``mu_ref`` (Fig. 23a metrics).

    Parameters
    ----------
    t, mu_hat, modes : the estimate (times [s], friction [-], mode names)
    log : the log (``t``, ``mu_ref``; ``vy_ref``, ``vx``, ``r``, ``delta`` for the slip angle)
    a : CG to front axle [m] (slip angle from ``vy_ref``, Eq. 2)
    alpha_f_hat : slip-angle estimate [rad], optional
    mode_names : every mode name, for the occupancy table
    truth : the simulator's truth signals on the same time base (excitation, slip angle)
    mu_std : the estimate's friction standard deviation [-] (coverage)
    """
    t = np.asarray(t, dtype=float)
    if "mu_ref" not in log:
        raise UserInputError("the log has no mu_ref column: nothing to evaluate against")
    if len(t) != len(log["t"]) or np.max(np.abs(t - np.asarray(log["t"]))) > 1e-6:
        raise UserInputError("the estimate and the log have different time bases")
    excited = excited_samples(truth) if truth is not None else None
    patches = evaluate_patches(t, mu_hat, log["mu_ref"], excited)
    sse = float(np.mean([p.steady_state_error for p in patches])) if patches else float("nan")
    delays, untracked = tracked_delays(patches)
    modes = list(modes)
    occ = mode_occupancy(modes, mode_names or sorted(set(modes)))
    valid = float(np.mean([m != "open_loop" for m in modes])) if modes else 0.0
    rmse = rmse_corner = None
    ref = None
    if truth is not None and "alpha_f" in truth:
        ref = np.asarray(truth["alpha_f"])
    elif {"vy_ref", "vx", "r", "delta"} <= set(log):
        ref = np.asarray(slip_angles(np.asarray(log["vy_ref"]), np.asarray(log["r"]),
                                     np.asarray(log["vx"]), np.asarray(log["delta"]),
                                     a, 0.0)[0]).ravel()
    if alpha_f_hat is not None and ref is not None:
        err = np.asarray(alpha_f_hat) - ref
        moving = np.asarray(log["vx"]) > 3.0
        if moving.any():
            rmse = float(np.sqrt(np.mean(err[moving] ** 2)))
        ay = np.asarray(truth["ay"]) if truth is not None and "ay" in truth else (
            np.asarray(log["ay"]) if "ay" in log else None)
        if ay is not None:
            corner = moving & (np.abs(ay) > ALPHA_RMS_MIN_AY)
            if corner.any():
                rmse_corner = float(np.sqrt(np.mean(err[corner] ** 2)))
    coverage = share = None
    if excited is not None:
        share = float(np.mean(excited))
        if mu_std is not None and excited.any():
            inside = np.abs(np.asarray(mu_hat) - np.asarray(log["mu_ref"])) <= (
                2.0 * np.asarray(mu_std))
            coverage = float(np.mean(inside[excited]))
    return Evaluation(tuple(patches), sse, float(np.mean(delays)) if delays else None,
                      untracked, occ, valid, rmse, rmse_corner, coverage, share)


@dataclass(frozen=True)
class SideslipScores:
    """Slip-angle and body-sideslip errors against a log's ``vy_ref`` [rad].

    ``None`` where the estimate or the geometry needed is missing; ``*_cornering`` over
    samples with ``|ay| >`` :data:`ALPHA_RMS_MIN_AY`; all over samples with ``vx > 3 m/s``.
    """

    samples: int
    beta_rmse: float | None
    beta_rmse_cornering: float | None
    alpha_f_rmse: float | None
    alpha_f_rmse_cornering: float | None

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def sideslip_scores(log: Mapping[str, np.ndarray], alpha_f_hat=None, beta_hat=None,
                    a: float | None = None) -> SideslipScores:
    """Score ``beta_hat`` against ``atan(vy_ref / vx)`` and ``alpha_f_hat`` against the
    slip angle of Eq. 2 from ``vy_ref`` (needs the CG-to-front-axle distance ``a`` [m]).

    No ``mu_ref`` is needed: a real log with a GPS/INS sideslip reference has none.

    Raises
    ------
    UserInputError
        The log has no ``vy_ref`` (with ``vx``, ``r``, ``delta``), or the lengths differ.
    """
    need = {"vy_ref", "vx", "r", "delta"}
    if not need <= set(log):
        raise UserInputError("the log has no vy_ref (with vx, r, delta): no sideslip "
                             "reference to score against")
    vx, vy = np.asarray(log["vx"], dtype=float), np.asarray(log["vy_ref"], dtype=float)
    moving = np.isfinite(vy) & (vx > 3.0)
    corner = moving & (np.abs(np.asarray(log["ay"], dtype=float)) > ALPHA_RMS_MIN_AY) \
        if "ay" in log else np.zeros_like(moving)

    def rms(err, mask):
        if err is None or not mask.any():
            return None
        if len(err) != len(vx):
            raise UserInputError(f"the estimate has {len(err)} samples, the log {len(vx)}")
        return float(np.sqrt(np.mean(err[mask] ** 2)))

    beta_err = None if beta_hat is None else np.asarray(beta_hat) - np.arctan2(vy, vx)
    alpha_err = None
    if alpha_f_hat is not None and a is not None:
        ref = np.asarray(slip_angles(vy, np.asarray(log["r"]), vx, np.asarray(log["delta"]),
                                     a, 0.0)[0]).ravel()
        alpha_err = np.asarray(alpha_f_hat) - ref
    return SideslipScores(int(moving.sum()), rms(beta_err, moving), rms(beta_err, corner),
                          rms(alpha_err, moving), rms(alpha_err, corner))

