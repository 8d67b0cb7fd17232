"""Entry point of the identification stage: logs + base vehicle -> identified vehicle.

:func:`identify` detects the segments of every log, runs the fits that the requested
groups need (coast-down and K first, so that the tire fit uses the identified K(mu) map
for the combined slip of the driven axle; then the tire; then the steering, which may
need the tire for its aligning moment), validates on a held-back transient and returns
an :class:`IdentificationResult`.  It never writes files (see
:mod:`frictionlab.identification.report`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import numpy as np

from frictionlab.errors import UserInputError
from frictionlab.identification.common import rms
from frictionlab.identification.load_sensitivity import fit_load_sensitivity
from frictionlab.identification.longitudinal import fit_coast_down, fit_stiffness
from frictionlab.identification.results import FitResult, ParameterEstimate
from frictionlab.identification.segments import (
    KINDS,
    Segment,
    SegmentReport,
    detect_segments,
)
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.identification.steering import (
    fit_equation_error,
    fit_output_error,
    simulate_steering,
    steering_segments,
)
from frictionlab.identification.tire import (
    LATERAL_TIRE_SHAPE,
    fit_lateral_tire,
    fit_lateral_trail,
    fit_tire,
    tire_data,
)
from frictionlab.identification.utilisation import peak_utilisation
from frictionlab.identification.validation import validate_vehicle
from frictionlab.io.record import Log
from frictionlab.io.validation import check_time_base
from frictionlab.models.longitudinal import STIFFNESS_CURVES
from frictionlab.models.parameters import (
    LateralTireParameters,
    StiffnessPoint,
    VehicleParameters,
)

log = logging.getLogger(__name__)

GROUPS = ("tire", "steering", "longitudinal")


@dataclass(frozen=True)
class IdentificationResult:
    """Everything an identification run produced (see ``report.json``)."""

    vehicle: VehicleParameters
    base_vehicle: VehicleParameters
    fits: tuple[FitResult, ...]
    parameters: tuple[ParameterEstimate, ...]
    segments: tuple[SegmentReport, ...]
    log_names: tuple[str, ...]
    skipped: dict
    validation: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    """Results a user must not miss (a log that yielded no K, ...): printed on stderr
    by ``frictionlab identify`` and listed first in its report."""
    stiffness_sources: tuple[str, ...] = ()
    """Origin of each point of ``vehicle.longitudinal.stiffness_map`` (same order): the
    log it was identified from, or ``base vehicle (not identified)``."""
    stiffness_curve: str = "brush"
    """Tire family of the K(mu) map (:data:`frictionlab.models.longitudinal.STIFFNESS_CURVES`),
    the one whose fit of the K logs had the smaller residual."""
    stiffness_curve_rms: dict = field(default_factory=dict)
    """RMS residual [N] of the driven force over all K logs, per family tried (pooled
    ``residual_rms["Fx"]`` of the fits)."""

    def parameter(self, name: str) -> ParameterEstimate:
        """The final estimate called ``name`` (KeyError if absent)."""
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(f"no identified parameter {name!r}; have "
                       f"{[p.name for p in self.parameters]}")

    def fit(self, name: str) -> FitResult:
        """The fit called ``name`` (prefix match for per-log fits)."""
        for f in self.fits:
            if f.name == name or f.name.startswith(name + "["):
                return f
        raise KeyError(f"no fit {name!r}")


def _need(kind_segments: list[Segment], missing: list[str], group: str, only: str | None,
          skipped: dict, what: str) -> bool:
    if kind_segments:
        return True
    msg = f"{what}: " + ("; ".join(sorted(set(missing))) or "no usable segment")
    if only == group:
        raise UserInputError(f"cannot identify the {group} parameters: {msg}")
    skipped[what] = msg
    return False


def identify(logs: list[Log], base: VehicleParameters, settings: IdentificationSettings,
             only: str | None = None, verbose: bool = False,
             progress=None) -> IdentificationResult:
    """Identify the parameters of ``base`` from ``logs``.

    Parameters
    ----------
    logs : canonical logs (:func:`frictionlab.logs.read_log`)
    base : the vehicle whose values are the initial guesses and which is copied
    settings : identification settings
    only : ``'tire'``, ``'steering'``, ``'longitudinal'`` or None (all that the logs allow)
    progress : optional callable receiving one-line progress messages

    Raises
    ------
    UserInputError
        No usable segment for the requested parameters (the message names the missing
        excitation), or a log lacks a channel a fit needs.
    LogError
        A log's nominal rate is implausible (:func:`frictionlab.logs.check_time_base`:
        ``t`` not in seconds).
    FrictionlabFailure
        IPOPT did not converge (status and hint); nothing is returned.
    """
    say = progress or (lambda _m: None)
    if only is not None and only not in GROUPS:
        raise UserInputError(f"--only must be one of {', '.join(GROUPS)}, got {only!r}")
    if not logs:
        raise UserInputError("no log given")
    groups = (only,) if only else GROUPS
    reps = []
    for i, lg in enumerate(logs):
        check_time_base(lg.t, lg.source)  # t in ms or h: a LogError naming the unit
        rep = detect_segments(lg, base, settings, i)
        reps.append(rep)
        counts = {k: len(rep.of(k)) for k in KINDS}
        say(f"log {i} ({lg.source.name if lg.source else 'log'}): segments {counts}")

    def segs(kind):
        return [s for r in reps for s in r.of(kind)]

    def missing(kind):
        return [r.missing[kind] for r in reps if kind in r.missing]

    fits: list[FitResult] = []
    params: list[ParameterEstimate] = []
    skipped: dict[str, str] = {}
    notes: list[str] = []
    loud: list[str] = []
    k_sources: tuple[str, ...] = ()
    names = [lg.source.name if lg.source else f"log {i}" for i, lg in enumerate(logs)]
    veh = base
    validation: dict = {}
    curve, curve_rms = base.longitudinal.stiffness_curve, {}
    res_cov = None  # covariance of (f_r, CdA) when a coast-down is identified here
    k_rel_sd: tuple = ()  # per K(mu) map point: relative sd if identified here, else None

    if "longitudinal" in groups:
        cd_segs = segs("coast_down")
        f_r, cda = veh.longitudinal.rolling_resistance, veh.longitudinal.drag_area
        ss_segs = segs("small_slip")
        for i, rep in enumerate(reps):
            # a log without cornering and without small slip was meant for K (or is a
            # coast-down): say that it gave none, so a base value is never taken for it
            if not rep.of("small_slip") and not rep.of("steady_state") \
                    and not rep.of("transient") and not rep.of("turn_accel"):
                kinds = sorted({g.kind for g in rep.segments}) or ["none"]
                text = (f"{names[i]}: no longitudinal stiffness K identified from this "
                        f"log ({rep.missing.get('small_slip', 'no small-slip segment')}; "
                        f"segments found: {', '.join(kinds)})")
                # a coast-down log is not expected to give K: a note, not a warning
                (notes if kinds == ["coast_down"] else loud).append(text)
        if not cd_segs and not ss_segs and only == "longitudinal":
            raise UserInputError("cannot identify the longitudinal parameters: "
                                 + "; ".join(sorted(set(missing("coast_down")
                                                        + missing("small_slip")))))
        if _need(cd_segs, missing("coast_down"), "longitudinal", None, skipped,
                 "coast-down (rolling resistance, drag area)"):
            say(f"coast-down fit on {len(cd_segs)} segment(s)")
            cd = fit_coast_down(logs, cd_segs, veh, settings, verbose)
            fits.append(cd)
            params += list(cd.estimates)
            f_r = cd.estimate("longitudinal.rolling_resistance").value
            cda = cd.estimate("longitudinal.drag_area").value
            res_cov = cd.covariance
            veh = replace(veh, longitudinal=replace(veh.longitudinal, rolling_resistance=f_r,
                                                    drag_area=cda))
        if _need(ss_segs, missing("small_slip"), "longitudinal", None, skipped,
                 "longitudinal stiffness K"):
            k_logs = [(i, [s for s in ss_segs if s.log_index == i]) for i in range(len(logs))]
            k_logs = [(i, mine) for i, mine in k_logs if mine]
            by_curve: dict[str, list[FitResult]] = {}
            for curve in STIFFNESS_CURVES:
                by_curve[curve] = []
                for i, mine in k_logs:
                    say(f"longitudinal stiffness fit ({curve} curve), log {i}, "
                        f"{len(mine)} segment(s)")
                    by_curve[curve].append(fit_stiffness(logs[i], mine, veh, settings, f_r, cda,
                                                         verbose, resistance_cov=res_cov,
                                                         curve=curve))
            curve_rms = {c: _pooled_rms(fs) for c, fs in by_curve.items()}
            curve = min(curve_rms, key=curve_rms.get)
            if len(curve_rms) > 1:
                notes.append("K(mu) map tire family chosen by fit quality: " + ", ".join(
                    f"{c} {r:.1f} N RMS" for c, r in curve_rms.items()) + f" -> {curve}")
            points, point_logs = [], []
            for (i, _), kf in zip(k_logs, by_curve[curve], strict=True):
                fits.append(kf)
                est = kf.estimates[0]
                params.append(replace(est, name=f"longitudinal.K[mu={kf.plot_data['mu']:.3f}]"))
                points.append(StiffnessPoint(mu=round(kf.plot_data["mu"], 6), K=est.value))
                point_logs.append(names[i])
            merged, k_sources = _merge_map(veh, points, settings, point_logs)
            k_rel_sd = _stiffness_rel_sd(merged, k_sources, points,
                                         [kf.estimates[0].std_error for kf in by_curve[curve]])
            base_curve = base.longitudinal.stiffness_curve
            if curve != base_curve and BASE_SOURCE in k_sources:
                loud.append(f"the K(mu) map mixes {curve} points identified here with base "
                            f"points of the {base_curve} curve (mu "
                            + ", ".join(f"{p.mu:g}" for p, src in zip(merged, k_sources,
                                                                      strict=True)
                                        if src == BASE_SOURCE)
                            + "): give a log per surface or longitudinal.map_mode: per_log")
            veh = replace(veh, longitudinal=replace(veh.longitudinal, stiffness_map=merged,
                                                    stiffness_curve=curve))

    tire_fit = None
    if "tire" in groups:
        st_segs = segs("steady_state")
        if _need(st_segs, missing("steady_state"), "tire", only, skipped, "tire (cp, l)"):
            say(f"tire fit on {len(st_segs)} steady-state segment(s)")
            steering_for_tau = veh.steering if any(lg.has("tau_s", "tau_m")
                                                   for lg in logs) else None
            d = tire_data(logs, st_segs, veh, settings, steering=steering_for_tau)
            used = sorted({sg.log_index for sg in st_segs})
            util = peak_utilisation([logs[i] for i in used], veh,
                                    settings.tire.utilisation_percentile,
                                    settings.tire.utilisation_lowpass_hz,
                                    settings.segments.min_speed)
            tire_fit = fit_tire(d, veh, settings, verbose, utilisation=util,
                                stiffness_sd=k_rel_sd or None, resistance_cov=res_cov)
            fits.append(tire_fit)
            params += list(tire_fit.estimates)
            notes += list(tire_fit.notes)
            cpl2 = tire_fit.estimate("tire.cp_l2").value
            lv = tire_fit.estimate("tire.l").value
            if lv is not None:
                veh = replace(veh, tire=replace(veh.tire, cp=tire_fit.estimate("tire.cp").value,
                                                l=lv))
            else:
                veh = replace(veh, tire=replace(veh.tire, cp=cpl2 / veh.tire.l**2))
            # the lateral tire beside the Brush: fitted on the same samples, written only
            # when its residual is smaller by the margin (the Brush's numbers are unchanged)
            say("lateral tire fit (similarity curve, per-axle stiffness)")
            lt_fit = fit_lateral_tire(d, veh, settings, tire_fit, util, verbose)
            fits.append(lt_fit)
            params += list(lt_fit.estimates)
            notes += list(lt_fit.notes)
            if lt_fit.diagnostics["family"]["chosen"] == "similarity":
                # its trail (the aligning-moment EKF's tau_a) only from a log with the
                # moment, and only when it beats the Brush's moment by the same margin
                trail = {}
                tr_fit = fit_lateral_trail(d, veh, settings, tire_fit, lt_fit, verbose)
                if tr_fit is not None:
                    fits.append(tr_fit)
                    params += list(tr_fit.estimates)
                    notes += list(tr_fit.notes)
                    if tr_fit.diagnostics["trail"]["written"]:
                        trail = {k: tr_fit.estimate(f"lateral_tire.{k}").value
                                 for k in ("trail_front", "trail_shape_C")}
                stiffness = {k: lt_fit.estimate(f"lateral_tire.{k}").value
                             for k in ("C_alpha_front", "C_alpha_rear")}
                # the load sensitivity: only cornering under drive or brake shows it
                # (from logs that carry what the steady-state fit used: vy_ref, and mu_ref
                # and the moment where it had them)
                turn_segs = [g for g in segs("turn_accel") if logs[g.log_index].has("vy_ref")
                             and (d.mu_ref is None or logs[g.log_index].has("mu_ref"))]
                d_all = (tire_data(logs, st_segs + turn_segs, veh, settings,
                                   steering=steering_for_tau) if turn_segs else None)
                if d_all is not None and trail and d_all.tau is None:
                    notes.append("lateral tire load sensitivity: the turn logs have no "
                                 "aligning moment; the trail's exponent is not fitted")
                if d_all is not None:
                    say(f"lateral tire load sensitivity on {len(turn_segs)} turn segment(s) "
                        "under drive or brake")
                    ls_fit = fit_load_sensitivity(
                        d_all, len(turn_segs), veh, settings, lt_fit,
                        tr_fit if trail and d_all.tau is not None else None, verbose)
                    fits.append(ls_fit)
                    notes += list(ls_fit.notes)
                    # one row per quantity: a written refit replaces the steady-state
                    # values it refitted; one not written adds only its exponents
                    written = ls_fit.diagnostics["load_sensitivity"]["written"]
                    refit = {e.name for e in ls_fit.estimates
                             if not e.name.endswith("_load_exponent")}
                    if written:
                        params = [e for e in params if e.name not in refit]
                    params += [e for e in ls_fit.estimates if written or e.name not in refit]
                    if written:
                        stiffness = {k: ls_fit.estimate(f"lateral_tire.{k}").value
                                     for k in ("C_alpha_front", "C_alpha_rear")}
                        stiffness["stiffness_load_exponent"] = ls_fit.estimate(
                            "lateral_tire.stiffness_load_exponent").value
                        if trail and d_all.tau is not None:
                            trail = {k: ls_fit.estimate(f"lateral_tire.{k}").value
                                     for k in ("trail_front", "trail_shape_C",
                                               "trail_load_exponent")}
                else:
                    why = "; ".join(sorted(set(missing("turn_accel")))) or (
                        "their logs lack vy_ref or mu_ref")
                    notes.append("lateral tire independent of the wheel load: no cornering "
                                 f"under drive or brake in the logs ({why}); a held turn "
                                 "with throttle and brake phases gives it")
                # C_alpha(mu) with the law the K(mu) map shows, if it was identified here
                n_mu = stiffness_mu_exponent(veh.longitudinal.stiffness_map, k_sources, curve)
                scaled = {}
                if n_mu is not None:
                    try:
                        mu_fit = lt_fit.estimate("lateral_tire.mu").value
                    except KeyError:
                        mu_fit = float(np.mean(d.mu_ref))
                    scaled = {"stiffness_mu_exponent": n_mu, "stiffness_mu_fit": mu_fit}
                    notes.append(f"lateral tire C_alpha scaled as (mu / {mu_fit:.3f})^"
                                 f"{n_mu:.3f}: the log-log slope of the identified "
                                 "magic_formula K(mu) map")
                else:
                    notes.append("lateral tire C_alpha independent of mu (no two identified "
                                 "magic_formula K(mu) points with a slope in [0, 2])")
                veh = replace(veh, lateral_tire=LateralTireParameters(
                    family="similarity", **stiffness,
                    shape_C=LATERAL_TIRE_SHAPE[0], curvature_E=LATERAL_TIRE_SHAPE[1],
                    **trail, **scaled))
            else:
                veh = replace(veh, lateral_tire=None)

    if "steering" in groups:
        tr = segs("transient")
        if _need(tr, missing("transient"), "steering", only, skipped,
                 "steering (J_eff, b_eff, k)"):
            fit_segs, val_segs = _split_validation(tr, settings)
            mu = None
            if tire_fit is not None:
                try:
                    mu = tire_fit.estimate("mu_test_surface").value
                except KeyError:
                    mu = None
            say(f"steering fits on {len(fit_segs)} transient segment(s), "
                f"{len(val_segs)} held back for validation")
            ss = steering_segments(logs, fit_segs, veh, settings, mu)
            ee = fit_equation_error(ss, veh, settings, verbose)
            oe = fit_output_error(ss, veh, settings, ee, verbose)
            fits += [ee, oe]
            params += list(oe.estimates)
            vals = {e.name.split(".")[1]: e.value for e in oe.estimates}
            veh = replace(veh, steering=replace(veh.steering, **vals))
            if val_segs:
                validation = _validate(logs, val_segs, veh, settings, mu)
                say(f"validation on held-back transient: delta fit "
                    f"{validation['fit_percent']:.1f} %")
    if not fits:
        raise UserInputError("no usable segment in the log(s): " + "; ".join(
            f"{k}: {v}" for k, v in skipped.items()))
    return IdentificationResult(veh, base, tuple(fits), tuple(params), tuple(reps),
                                tuple(str(lg.source) if lg.source else f"log{i}"
                                      for i, lg in enumerate(logs)),
                                skipped, validation, tuple(notes), tuple(loud),
                                k_sources or tuple(BASE_SOURCE for _ in
                                                   veh.longitudinal.stiffness_map),
                                curve, curve_rms)


def stiffness_mu_exponent(stiffness_map, sources, curve: str) -> float | None:
    """Friction exponent ``n`` [-] of the lateral tire's ``C_alpha (mu / mu_fit)^n``.

    The least-squares slope of ``ln K`` against ``ln mu`` over the K(mu) map points
    identified from logs (``sources`` not :data:`BASE_SOURCE`) when the map's ``curve`` is
    ``"magic_formula"`` (its K is the slope at zero slip, the quantity ``C_alpha`` is) and
    there are at least two distinct mu; None otherwise, or when the slope is outside
    ``[0, 2]`` (the key's range).

    Parameters
    ----------
    stiffness_map : sequence of :class:`StiffnessPoint` (``mu`` [-], ``K`` [N])
    sources : source of each point, as ``IdentificationResult.k_sources``
    curve : tire curve of the map's K values
    """
    if curve != "magic_formula":
        return None
    pts = [(p.mu, p.K) for p, src in zip(stiffness_map, sources, strict=False)
           if src != BASE_SOURCE and p.mu > 0.0 and p.K > 0.0]
    if len({m for m, _ in pts}) < 2:
        return None
    x = np.log([m for m, _ in pts])
    y = np.log([k for _, k in pts])
    n = float(np.polyfit(x, y, 1)[0])
    return n if 0.0 <= n <= 2.0 else None


def _pooled_rms(fits: list[FitResult]) -> float:
    """RMS [N] of the driven-force residuals pooled over per-log K fits."""
    n = sum(f.n_samples for f in fits)
    return float(np.sqrt(sum(f.residual_rms["Fx"] ** 2 * f.n_samples for f in fits) / max(n, 1)))


BASE_SOURCE = "base vehicle (not identified)"
"""Source of a K(mu) map point kept from the base vehicle."""


def _merge_map(veh: VehicleParameters, points: list[StiffnessPoint],
               settings: IdentificationSettings, point_logs: list[str]
               ) -> tuple[tuple[StiffnessPoint, ...], tuple[str, ...]]:
    """New K(mu) map: identified points replace base points of close mu, or are inserted.

    Returns the map and, per point, its source (the log name, or :data:`BASE_SOURCE`).
    """
    if not points:
        return (veh.longitudinal.stiffness_map,
                tuple(BASE_SOURCE for _ in veh.longitudinal.stiffness_map))
    if settings.longitudinal.map_mode == "per_log":
        base: list[StiffnessPoint] = []
    else:
        base = list(veh.longitudinal.stiffness_map)
    for p in points:
        base = [q for q in base if abs(q.mu - p.mu) > settings.longitudinal.mu_match_tol]
    merged = sorted([(q, BASE_SOURCE) for q in base] + list(zip(points, point_logs,
                                                                 strict=True)),
                    key=lambda qs: qs[0].mu)
    out: list[StiffnessPoint] = []
    src: list[str] = []
    for q, name in merged:  # mu must be strictly increasing: average duplicates
        if out and abs(out[-1].mu - q.mu) < 1e-9:
            out[-1] = StiffnessPoint(mu=q.mu, K=0.5 * (out[-1].K + q.K))
            src[-1] = f"{src[-1]} + {name} (mean)"
        else:
            out.append(q)
            src.append(name)
    return tuple(out), tuple(src)


def _stiffness_rel_sd(merged, sources, points: list[StiffnessPoint],
                      sds: list[float | None]) -> tuple[float | None, ...]:
    """Relative standard error [-] of each point of the merged K(mu) map identified in this
    run (of the mean where two logs gave the same mu), None for a base point (the tire
    fit's ``stiffness_sd``)."""
    out: list[float | None] = []
    for q, src in zip(merged, sources, strict=True):
        same = [sd for p, sd in zip(points, sds, strict=True) if abs(p.mu - q.mu) < 1e-9]
        if src == BASE_SOURCE or not same or any(sd is None for sd in same):
            out.append(None)
        else:
            out.append(float(np.sqrt(sum(sd * sd for sd in same))) / len(same) / q.K)
    return tuple(out)


def _split_validation(tr: list[Segment], settings: IdentificationSettings):
    """Hold back the last transient segment, or the tail of the only one."""
    if len(tr) >= 2:
        return tr[:-1], tr[-1:]
    frac = settings.steering.validation_fraction
    s = tr[0]
    if frac <= 0.0:
        return tr, []
    cut = s.start + int((1.0 - frac) * s.n_samples)
    dt = (s.t1 - s.t0) / max(s.n_samples - 1, 1)
    a = Segment(s.kind, s.log_index, s.start, cut, s.t0, s.t0 + (cut - 1 - s.start) * dt)
    b = Segment(s.kind, s.log_index, cut, s.stop, s.t0 + (cut - s.start) * dt, s.t1)
    return [a], [b]


def _validate(logs, val_segs, veh, settings, mu) -> dict:
    """Simulate the identified steering on the held-back segment (Fig. 17 analogue)."""
    ss = steering_segments(logs, val_segs, veh, settings, mu)
    s = ss[0]
    p = [veh.steering.J_eff, veh.steering.b_eff, veh.steering.k,
         veh.steering.coulomb_friction if settings.steering.coulomb else 0.0]
    sim = simulate_steering(np.asarray(p), np.array([s.delta[0], s.delta_dot[0]]), s.tau_in,
                            s.dt, settings.steering.coulomb_width)
    err = sim - s.delta
    fit = 100.0 * (1.0 - np.linalg.norm(err) / max(np.linalg.norm(s.delta - s.delta.mean()),
                                                   1e-12))
    seg = val_segs[0]
    lg = logs[seg.log_index]
    mu_val = float(np.median(np.asarray(lg["mu_ref"])[seg.start:seg.stop])) if "mu_ref" in lg \
        else mu
    vehicle = (validate_vehicle(lg, slice(seg.start, seg.stop), veh, mu_val,
                                settings.steering.coulomb_width)
               if mu_val is not None and {"tau_s", "tau_m", "vx", "r", "ay"} <= set(lg) else None)
    return {"segment": {"log": seg.log_index, "t0": seg.t0, "t1": seg.t1},
            "vehicle": vehicle,
            "delta_rms_error_rad": rms(err), "delta_rms_rad": rms(s.delta - s.delta.mean()),
            "fit_percent": float(fit), "aligning_moment_source": s.tau_source,
            "plot": {"t": s.t, "delta_meas": s.delta, "delta_sim": sim}}
