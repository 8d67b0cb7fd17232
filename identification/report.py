"""Outputs of an identification run: vehicle YAML, JSON report, Markdown and PNG plots.

All files are written atomically (temporary file + ``os.replace``,
:mod:`frictionlab.output_files`).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from frictionlab.identification.api import IdentificationResult
from frictionlab.io.output_files import (
    refuse_foreign_file,
    sign_json,
    signed_json,
    signed_text,
    write_signed_text,
    write_text_atomic,
)
from frictionlab.io.yaml_files import save_yaml

VEHICLE_KIND = "vehicle"
"""Signature kind of the identified vehicle YAML (:func:`write_outputs`)."""
REPORT_KIND = "identification-report"
"""Signature kind of ``IDENTIFIED.report.json``."""


def _atomic_text(path: Path, text: str) -> Path:
    return write_text_atomic(path, text)


def _clean(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items() if k != "plot"}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    if isinstance(v, float | np.floating):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def report_data(res: IdentificationResult, out_yaml: str | None = None) -> dict[str, Any]:
    """The JSON report as plain data."""
    return _clean({
        "vehicle_file": out_yaml,
        "base_vehicle": res.base_vehicle.name,
        "logs": [{"file": name, "segments": [
            {"kind": s.kind, "t0": s.t0, "t1": s.t1, "n_samples": s.n_samples}
            for s in rep.segments], "missing_excitation": rep.missing}
            for name, rep in zip(res.log_names, res.segments, strict=True)],
        "parameters": [p.to_json() for p in res.parameters],
        "fits": [f.to_json() for f in res.fits],
        "skipped": res.skipped,
        "validation": res.validation,
        "notes": list(res.notes),
        "warnings": list(res.warnings),
        "stiffness_map": [{"mu": p.mu, "K": p.K, "source": src} for p, src in zip(
            res.vehicle.longitudinal.stiffness_map, res.stiffness_sources, strict=False)],
        "stiffness_curve": {"chosen": res.stiffness_curve,
                            "rms_by_curve_N": res.stiffness_curve_rms},
    })


def mu_bound_lines(res: IdentificationResult) -> list[str]:
    """What decided the tire fit's mu, in one or two lines (empty without a fitted mu).

    Which lower bound (the logs' peak utilisation, :mod:`~frictionlab.identification.
    utilisation`) was used and whether it was active, with the unconstrained mu, and
    whether the data reach the fitted limit (else mu is a lower bound only).
    """
    try:
        diag = res.fit("tire").diagnostics
    except KeyError:
        return []
    if not diag:
        return []
    lines = []
    b, sat = diag["mu_bound"], diag["saturation"]
    if b["value"] is None:
        lines.append("mu lower bound: none" + (" (tire.mu_lower_bound: none)"
                                               if b["view"] == "none" else ""))
    else:
        state = "ACTIVE, mu is held at it" if b["active"] else "inactive"
        free = ("" if b["mu_unconstrained"] is None
                else f"; the fit without it gives {b['mu_unconstrained']:.3f}")
        lines.append(f"mu lower bound ({b['view']}): {b['value']:.3f} = the logs' peak "
                     f"utilisation, {b['definition']}: {state}{free}")
    reach = f"the fit's samples reach {sat['ratio']:.0%} of the fitted limit mu Fz"
    lines.append(f"mu saturation: {reach}, so the interval has an upper end" if sat["saturated"]
                 else f"mu saturation: {reach} (under {sat['min_ratio']:.0%}): mu is a lower "
                      "bound only, the value above it is the Brush curve extrapolated")
    return lines


def refuse_foreign_outputs(out_yaml: str | os.PathLike[str], overwrite: bool = False) -> None:
    """Refuse (exit code 2) an existing ``IDENTIFIED.yaml`` or ``IDENTIFIED.report.json``
    that is not an unchanged output of :func:`write_outputs`, unless ``overwrite``."""
    out = Path(out_yaml)
    refuse_foreign_file(out, signed_text(VEHICLE_KIND), overwrite=overwrite)
    refuse_foreign_file(out.with_name(out.stem + ".report.json"), signed_json(REPORT_KIND),
                        overwrite=overwrite)


def write_outputs(res: IdentificationResult, out_yaml: str | os.PathLike[str],
                  report_dir: str | os.PathLike[str] | None = None) -> list[Path]:
    """Write ``IDENTIFIED.yaml``, ``IDENTIFIED.report.json`` and optionally the report dir."""
    out = Path(out_yaml)
    json_path = out.with_name(out.stem + ".report.json")
    data = report_data(res, str(out))
    written = []
    header = (f"Identified by frictionlab identify from {len(res.log_names)} log(s), base "
              f"vehicle '{res.base_vehicle.name}'.\nUncertainties: {json_path.name}.")
    if any(p.name == "tire.l" and not p.identifiable for p in res.parameters):
        header += ("\ntire.l is NOT identified (no aligning moment in the logs): it is the "
                   "base value,\nand tire.cp = identified cp*l^2 / l^2.")
    written.append(write_signed_text(out, VEHICLE_KIND,
                                     lambda tmp: save_yaml(res.vehicle, tmp, header=header)))
    written.append(_atomic_text(json_path,
                                json.dumps(sign_json(data, REPORT_KIND), indent=2) + "\n"))
    if report_dir is not None:
        rd = Path(report_dir)
        rd.mkdir(parents=True, exist_ok=True)
        plots = write_plots(res, rd)
        written += plots
        written.append(_atomic_text(rd / "report.md", markdown(res, data, plots)))
    return written


def markdown(res: IdentificationResult, data: dict, plots: list[Path]) -> str:
    """Markdown report."""
    lines = [f"# Identification report — base vehicle {res.base_vehicle.name}", "",
             "| parameter | estimate | std. error | 95 % interval | unit | samples | "
             "segments | residual RMS | solver | iter | note |", "|" + "---|" * 11]
    if res.warnings:
        lines[1:1] = ["## Warnings", ""] + [f"- **{w}**" for w in res.warnings] + [""]
    for p in data["parameters"]:
        def f(v):
            return "—" if v is None else f"{v:.6g}"
        ci = "—" if p["ci95"] is None else f"[{p['ci95'][0]:.6g}, {p['ci95'][1]:.6g}]"
        lines.append(f"| {p['name']} | {f(p['value'])} | {f(p['std_error'])} | {ci} | "
                     f"{p['unit']} | {p['n_samples']} | {p['n_segments']} | "
                     f"{f(p['residual_rms'])} | {p['solver_status']} | {p['iterations']} | "
                     f"{p['note']} |")
    lines += ["", "## Fits", ""]
    for fdat in data["fits"]:
        rr = ", ".join(f"{k} {v:.4g}" for k, v in fdat["residual_rms"].items())
        lines.append(f"- **{fdat['name']}**: {fdat['solver_status']} in {fdat['iterations']} "
                     f"iterations ({fdat['wall_time_s']:.2f} s), residual RMS {rr}, "
                     f"{fdat['n_samples']} samples / {fdat['n_segments']} segments")
    mu_lines = mu_bound_lines(res)
    if mu_lines:
        lines += ["", "## Friction mu of the tire fit", ""] + [f"- {m}" for m in mu_lines]
    if res.validation:
        v = data["validation"]
        lines += ["", "## Validation (held-back transient)", "",
                  f"delta RMS error {v['delta_rms_error_rad']:.3g} rad on a signal of RMS "
                  f"{v['delta_rms_rad']:.3g} rad: fit {v['fit_percent']:.1f} %"]
        if v.get("vehicle"):
            vv = v["vehicle"]
            fits = ", ".join(f"{k} {f:.1f} %" for k, f in vv["fit_percent"].items())
            lines += ["", "Joint simulation of vehicle + identified tires + identified steering, "
                          "driven only by the measured driver + assist torque and speed "
                          f"(mu {vv['mu']:.3f}): fit {fits} (Fig. 17 analogue)."]
    if res.stiffness_sources:
        lines += ["", "## Longitudinal stiffness map K(mu)", "",
                  f"Tire curve of the map: **{res.stiffness_curve}**"
                  + ("" if not res.stiffness_curve_rms else " (driven-force RMS residual: "
                     + ", ".join(f"{c} {r:.1f} N" for c, r in res.stiffness_curve_rms.items())
                     + ")"), "", "| mu [-] | K [N] | source |", "|---|---|---|"]
        lines += [f"| {p.mu:.4g} | {p.K:.6g} | {src} |" for p, src in zip(
            res.vehicle.longitudinal.stiffness_map, res.stiffness_sources, strict=False)]
    if res.skipped:
        lines += ["", "## Not identified", ""] + [f"- {k}: {v}" for k, v in res.skipped.items()]
    if res.notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in res.notes]
    lines += ["", "## Plots", ""] + [f"![{p.stem}]({p.name})" for p in plots]
    return "\n".join(lines) + "\n"


def write_plots(res: IdentificationResult, rd: Path) -> list[Path]:
    """PNG plots: alpha-F per axle, aligning moment, steering balance, Fx(kappa), validation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from frictionlab.io.figures import save_figure

    out = []
    for f in res.fits:
        pd = f.plot_data
        if f.name == "tire":
            fig, axs = plt.subplots(1, 2, figsize=(11, 4.2))
            for ax, axle in zip(axs, ("f", "r"), strict=True):
                a = np.rad2deg(pd[f"alpha_{axle}"])
                o = np.argsort(a)
                ax.plot(a, pd[f"F{axle}_meas"], ".", ms=2, label="measured (Eq. 38)")
                ax.plot(a[o], pd[f"F{axle}_model"][o], "-", lw=1, label="Brush model")
                rr = f.residual_rms.get(f"F{axle}", float("nan"))
                ax.set_title(f"{'front' if axle == 'f' else 'rear'} axle, residual RMS "
                             f"{rr:.0f} N")
                ax.set_xlabel("slip angle [deg]")
                ax.set_ylabel("axle lateral force [N]")
                ax.grid(True, lw=0.3)
                ax.legend(fontsize=8)
            out.append(save_figure(fig, rd / "tire_alpha_F.png"))
            if pd.get("tau_meas") is not None:
                fig, ax = plt.subplots(figsize=(6, 4.2))
                a = np.rad2deg(pd["alpha_f"])
                o = np.argsort(a)
                ax.plot(a, pd["tau_meas"], ".", ms=2, label="measured")
                ax.plot(a[o], pd["tau_model"][o], "-", label="Brush model")
                ax.set_xlabel("front slip angle [deg]")
                ax.set_ylabel("front aligning moment [N m]")
                ax.grid(True, lw=0.3)
                ax.legend(fontsize=8)
                out.append(save_figure(fig, rd / "tire_aligning_moment.png"))
        elif f.name == "steering_output_error" and pd:
            fig, axs = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
            axs[0].plot(pd["t"], pd["tau_in"], lw=0.7, label="tau_s + tau_m + tau_a")
            axs[0].plot(pd["t"], pd["tau_model"], lw=0.7,
                        label="J ddelta + b delta_dot + k delta + tau_f sgn")
            axs[0].set_ylabel("kingpin moment [N m]")
            axs[1].plot(pd["t"], np.rad2deg(pd["delta_meas"]), lw=0.7, label="measured")
            axs[1].plot(pd["t"], np.rad2deg(pd["delta_sim"]), lw=0.7, label="output-error model")
            axs[1].set_ylabel("delta [deg]")
            axs[1].set_xlabel("t [s]")
            for a in axs:
                a.grid(True, lw=0.3)
                a.legend(fontsize=8)
            out.append(save_figure(fig, rd / "steering_balance.png"))
        elif f.name.startswith("longitudinal_stiffness") and pd:
            fig, ax = plt.subplots(figsize=(6, 4.2))
            ax.plot(pd["kappa"], pd["F_meas"], ".", ms=2, label="measured")
            o = np.argsort(pd["kappa"])
            ax.plot(pd["kappa"][o], pd["F_model"][o], "-", label="Brush, C_kappa = K")
            ax.set_xlabel("driven slip [-]")
            ax.set_ylabel("driven-axle force [N]")
            ax.set_title(f"K = {pd['K']:.4g} N (mu {pd['mu']:.3f})")
            ax.grid(True, lw=0.3)
            ax.legend(fontsize=8)
            tag = f"{pd['mu']:.3f}".replace(".", "p")
            out.append(save_figure(fig, rd / f"longitudinal_K_mu{tag}.png"))
    if res.validation:
        pd = res.validation["plot"]
        fig, ax = plt.subplots(figsize=(11, 3.5))
        ax.plot(pd["t"], np.rad2deg(pd["delta_meas"]), lw=0.7, label="measured")
        ax.plot(pd["t"], np.rad2deg(pd["delta_sim"]), lw=0.7, label="identified model")
        ax.set_title(f"validation on a held-back transient: fit "
                     f"{res.validation['fit_percent']:.1f} %")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("delta [deg]")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=8)
        out.append(save_figure(fig, rd / "validation_transient.png"))
        vv = res.validation.get("vehicle")
        if vv:
            pv = vv["plot"]
            fig, axs = plt.subplots(3, 1, figsize=(11, 7), sharex=True)
            for ax, key, scale, unit in ((axs[0], "delta", 180 / np.pi, "deg"),
                                         (axs[1], "r", 180 / np.pi, "deg/s"),
                                         (axs[2], "ay", 1.0, "m/s^2")):
                ax.plot(pv["t"], scale * np.asarray(pv[f"{key}_meas"]), lw=0.7, label="measured")
                ax.plot(pv["t"], scale * np.asarray(pv[f"{key}_sim"]), lw=0.7,
                        label="vehicle + tire + steering model")
                ax.set_ylabel(f"{key} [{unit}]")
                ax.set_title(f"{key}: fit {vv['fit_percent'][key]:.1f} %", fontsize=9)
                ax.grid(True, lw=0.3)
            axs[0].legend(fontsize=8)
            axs[2].set_xlabel("t [s]")
            fig.tight_layout()
            out.append(save_figure(fig, rd / "validation_vehicle.png"))
    return out
