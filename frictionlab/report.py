"""The run report: ``report.md`` and a self-contained ``report.html`` (plots embedded).

Both are rendered from one list of blocks (headings, paragraphs, tables, images) built
from the :class:`~frictionlab.pipeline.RunResult` and the files the stages wrote, so the
numbers in the report are the run's own.
"""

from __future__ import annotations

import base64
import html
import math
import os
from pathlib import Path

import numpy as np

from frictionlab import __version__
from frictionlab.io.output_files import write_text_atomic
from frictionlab.plots import save_figure
from frictionlab.runtime.modes import MODES

MODE_COLORS = {"lateral": "#9ecae1", "aligning_peak": "#fdae6b", "long_small_slip": "#a1d99b",
               "long_large_slip": "#bcbddc", "open_loop": "#f0f0f0"}
METHOD_STYLE = {"integrated": ("C0", "-"), "lateral": ("C1", "--"), "longitudinal": ("C2", "-."),
                "ekf": ("C3", ":")}
TARGET_SCENARIOS = ("daily_driving", "lateral_excitation")
TARGET_ERROR, TARGET_DELAY = 0.05, 2.0


def _fmt(v, spec=".3f") -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return "never"
    return format(v, spec)


def _plot_estimates(name, log, truth, estimates, methods, path):
    import matplotlib.pyplot as plt

    t = np.asarray(log["t"])
    fig, ax = plt.subplots(2, 1, figsize=(13, 6), sharex=True,
                           gridspec_kw={"height_ratios": [2, 1]})
    integ = estimates.get(("integrated", name))
    if integ is not None:
        modes = integ.mode_names
        start = 0
        for i in range(1, len(modes) + 1):
            if i == len(modes) or modes[i] != modes[start]:
                ax[0].axvspan(t[start], t[min(i, len(t) - 1)], color=MODE_COLORS[modes[start]],
                              lw=0)
                start = i
    ax[0].plot(t, log["mu_ref"], "k", lw=2, label="mu (truth)")
    for m in methods:
        r = estimates.get((m, name))
        if r is not None:
            c, ls = METHOD_STYLE.get(m, ("C4", "-"))
            ax[0].plot(t, r.mu_hat, color=c, ls=ls, lw=1.3, label=f"mu_hat {m}")
    if integ is not None:
        ax[0].plot(t, integ.mu_lower, color="0.4", lw=0.8, ls=":", label="moment lower bound")
        if integ.mu_std is not None:
            ax[0].fill_between(t, integ.mu_hat - 2.0 * integ.mu_std,
                               integ.mu_hat + 2.0 * integ.mu_std, color="C0", alpha=0.12,
                               lw=0, label="integrated +- 2 mu_std")
    ax[0].set_ylabel("mu [-]")
    ax[0].set_ylim(0, 1.25)
    from matplotlib.patches import Patch

    handles, _ = ax[0].get_legend_handles_labels()
    handles += [Patch(color=MODE_COLORS[m], label=m) for m in MODES]
    # outside the axes: a legend inside hides the traces it names
    ax[0].legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax[0].set_title(f"{name}: estimates (background: mode of the integrated estimator)")
    ax[1].plot(t, np.degrees(truth["alpha_f"]), "k", lw=1.5, label="alpha_f (truth)")
    for m in methods:
        r = estimates.get((m, name))
        if r is not None and m in ("integrated", "ekf"):
            c, ls = METHOD_STYLE.get(m, ("C4", "-"))
            ax[1].plot(t, np.degrees(r.alpha_f_hat), color=c, ls=ls, lw=1, label=f"{m}")
    ax[1].set_ylabel("alpha_f [deg]")
    ax[1].set_xlabel("t [s]")
    ax[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for a in ax:
        a.grid(True, lw=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def _plot_fig23(evaluations, methods, path):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5))
    tracked_max = [p.delay for ev in evaluations.values() for p in ev.patches
                   if p.delay is not None and math.isfinite(p.delay)]
    top = max([TARGET_DELAY * 2.0] + tracked_max) * 1.15
    markers = {"integrated": "o", "lateral": "s", "longitudinal": "^", "ekf": "D"}
    for m in methods:
        xs, ys, xu = [], [], []
        for (mm, _), ev in evaluations.items():
            if mm != m:
                continue
            for p in ev.patches:
                if p.delay is None:
                    continue
                if math.isfinite(p.delay):
                    xs.append(p.steady_state_error)
                    ys.append(p.delay)
                else:
                    xu.append(p.steady_state_error)
        c, _ = METHOD_STYLE.get(m, ("C4", "-"))
        ax.scatter(xs, ys, color=c, marker=markers.get(m, "o"), label=f"{m}", alpha=0.75,
                   facecolors="none" if m != "integrated" else c)
        if xu:
            ax.scatter(xu, [top] * len(xu), color=c, marker="x", s=60,
                       label=f"{m}: never tracked ({len(xu)})")
    ax.axhline(top, color="0.7", lw=0.6)
    ax.text(0.0, top, " never tracked", va="bottom", fontsize=8, color="0.4")
    ax.axvline(TARGET_ERROR, color="0.5", ls="--", lw=0.8)
    ax.axhline(TARGET_DELAY, color="0.5", ls="--", lw=0.8)
    ax.set_ylim(0.0, top * 1.08)
    ax.set_xlim(left=0.0)
    ax.set_xlabel("steady-state error |mu_hat - mu| [-]")
    ax.set_ylabel("tracking delay after the surface change [s]")
    ax.set_title("Fig. 23a analogue: every surface change of every maneuver")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    return save_figure(fig, path)


_ID_CAPTIONS = {
    "tire_alpha_F": "Tire fit: measured axle lateral force against slip angle (dots) and "
                    "the identified Brush curve; look for systematic departures at large "
                    "slip angles (a tire of another shape shows them first there).",
    "tire_aligning_moment": "Aligning moment against slip angle, measured and identified; "
                            "its peak and fall separate cp from l.",
    "steering_balance": "Steering torque balance (Eq. 5) on the transient segments: "
                        "measured against the identified J_eff, b_eff, k.",
    "validation_transient": "Held-back transient, not used by the fit: simulated against "
                            "measured steer angle with the identified steering.",
    "validation_vehicle": "Vehicle, tires and steering identified together, simulated from "
                          "the measured torques only (Fig. 17 analogue).",
}


def _id_caption(stem: str) -> str:
    if stem.startswith("longitudinal_K_mu"):
        return ("Longitudinal force against driven slip on one surface (its mu in the name), "
                "measured and the Brush curve of the identified K; the runtime reads the "
                "same slip band (0.2-2 %).")
    return _ID_CAPTIONS.get(stem, stem)


_DESIGN_CAPTIONS = {
    "fig7_alpha_plane": "Fig. 7 analogue: where the observer is robustly stable (inside) in "
                        "the plane of normalised front and rear slip angles, designed gains "
                        "beside Eq. 22.",
    "fig7_force_yaw": "Fig. 7 analogue in physical units: robust stability over the front "
                      "lateral force and the yaw rate at delta = 0.",
}


def _blocks(result, eval_logs, truths, estimates, settings, idres_plots):
    out = result.out_dir
    methods = list(settings.methods)
    b: list[tuple] = [("h1", "frictionlab run report"),
                      ("p", f"frictionlab {__version__}. Base vehicle: {result.identified.name}. "
                            "Every number below was computed by this run; the files are in "
                            "this folder (logs/, identification/, design/, build/, estimates/, "
                            "metrics/).")]
    tm = getattr(result, "truth_model", {}) or {}
    if tm.get("tire") == "magic_formula":
        b.append(("p", f"Truth tire: Magic Formula ({tm.get('tire_set', '?')}, "
                       f"{tm.get('tire_parameters', '?')}): another tire family than the "
                       "Brush model the identification, design and estimators assume, so the "
                       "numbers below include the model mismatch a real car brings."))
    elif tm:
        b.append(("p", "Truth tire: Brush, the estimators' own tire family (no tire-model "
                       "mismatch; set truth.tire: magic_formula in the simulator config for "
                       "the default)."))
    # identification
    b.append(("h2", "1. Identification (truth known: the simulated vehicle)"))
    rows = []
    for p in result.parameters:
        ci = p["ci95"]
        err = (100 * (p["estimate"] - p["truth"]) / p["truth"]
               if p["estimate"] is not None and p["truth"] else None)
        inside = (ci[0] <= p["truth"] <= ci[1]) if (ci and p["truth"] is not None) else None
        label = p["name"] + (f" (from {p['source']})" if p.get("source") else "")
        rows.append([label, p.get("unit") or "-", _fmt(p["truth"], ".5g"),
                     _fmt(p["base"], ".5g"),
                     _fmt(p["estimate"], ".5g") if p["identifiable"] else "not identifiable",
                     f"[{ci[0]:.5g}, {ci[1]:.5g}]" if ci else "-", _fmt(err, "+.2f"),
                     {True: "yes", False: "NO", None: "-"}[inside]])
    b.append(("table", ["parameter", "unit", "truth", "base", "estimate", "95 % interval",
                        "error [%]", "truth inside"], rows))
    if tm.get("tire") == "magic_formula":
        b.append(("p", "Truth '-' for cp, l and K: the Magic-Formula truth has none; the "
                       "identified values are the best Brush fit to its forces."))
    for w in getattr(result, "identification_warnings", ()):
        b.append(("p", f"**Warning:** {w}"))
    for png in idres_plots:
        b.append(("img", png, _id_caption(png.stem)))
    # design
    d = result.design
    b.append(("h2", "2. Observer design (Eqs. 14-16)"))
    if d.get("outcome") == "fallback":
        b.append(("p", "**The design FELL BACK to the Eq. 22 gains**: the gains below and in "
                  "design/gains.yaml are the paper's, not designed ones. Why: "
                  + str(d.get("fallback_reason"))))
    elif d.get("outcome") == "compromise":
        b.append(("p", "**The designed gains do not beat Eq. 22 on both counts**: "
                  + str(d.get("fallback_reason"))))
    if d.get("grid"):
        b.append(("p", f"Design grid: {d['grid']} (run setting `design_grid`)."))
    for n in (*d.get("notes", ()), *d.get("notices", ())):
        b.append(("p", f"Design notice: {n}."))
    b.append(("table", ["gains", "RS fraction (validation grid)"],
              [["designed", _fmt(d["rs_fraction"], ".4f")],
               ["paper Eq. 22", _fmt(d["rs_fraction_paper_gains"], ".4f")],
               ["unit gains", _fmt(d["rs_fraction_unit_gains"], ".4f")]]))
    settle, settle_p = d.get("settling_s") or {}, d.get("settling_s_paper_gains") or {}
    if settle:
        def _s(v):
            return "never (within the run)" if v is None else f"{v:.2f} s"
        b.append(("table", ["settling run", "gains in use [s]", "paper Eq. 22 [s]"],
                  [[k, _s(settle.get(k)), _s(settle_p.get(k))] for k in settle]))
    b.append(("p", ("Fallback" if d.get("outcome") == "fallback" else "Designed")
              + " gains: " + ", ".join(f"{k} = {v:.4g}" for k, v in d["gains"].items())
              + f" ({d['l1_form']} l1); design time {d['wall_time_s']:.1f} s."))
    for rel in d["plots"]:
        b.append(("img", out / rel, _DESIGN_CAPTIONS.get(Path(rel).stem, Path(rel).stem)))
    # estimates
    b.append(("h2", "3. Estimates vs truth (Figs. 20/22 analogues)"))
    channel = getattr(settings, "lateral_channel", None) or "the estimator config's"
    b.append(("p", f"Lateral channel of the integrated estimator: {channel} (run setting "
              "`lateral_channel`; `ekf`: the EKF on the aligning moment inside the Table 3 "
              "switching, `observer`: the paper's Eq. 36 observer; docs/estimator.md)."))
    for name, log in eval_logs.items():
        png = _plot_estimates(name, log, truths[name], estimates, methods,
                              out / "plots" / f"estimate_{name}.png")
        b.append(("img", png, f"{name}: the black line is the true mu, each method one "
                  "colour and line style; look at how fast each estimate reaches the black "
                  "line after a surface change and where it stays. Background: the mode of the "
                  "integrated estimator. Lower panel: front slip angle, truth vs the "
                  "integrated estimator and the EKF."))
        rows = []
        for i, p in enumerate(result.evaluations[methods[0], name].patches):
            exc = "-" if p.excited_share is None else f"{100 * p.excited_share:.0f} %"
            row = [str(i), f"{p.t_start:.1f}-{p.t_end:.1f}", f"{p.mu:.3f}", exc]
            for m in methods:
                q = result.evaluations[m, name].patches[i]
                row.append(f"{q.steady_state_error:.3f} / {_fmt(q.delay, '.2f')}")
            rows.append(row)
        b.append(("table", ["patch", "t [s]", "mu [-]", "excited"]
                  + [f"{m}: error [-] / delay [s]" for m in methods], rows))
        b.append(("p", "Delay 'never': the estimate did not come within 0.1 of mu (for 1 s) "
                       "before the patch ended. Excited: share of the patch where the front "
                       "tires use >= 30 % of their friction or a wheel slips >= 0.3 %."))
    # summary
    b.append(("h2", "4. Comparison across methods (Fig. 23a analogue)"))
    rows = [[m, _fmt(s["mean_steady_state_error"]), _fmt(s["max_steady_state_error"]),
             _fmt(s["mean_delay"], ".2f"), _fmt(s["max_delay"], ".2f"),
             f"{s['untracked_changes']} / {s['changes']}"] for m, s in result.summary.items()]
    b.append(("table", ["method", "mean steady-state error [-]", "max [-]",
                        "mean delay, tracked changes [s]", "max delay, tracked [s]",
                        "changes never tracked"], rows))
    png = _plot_fig23(result.evaluations, methods, out / "plots" / "fig23a.png")
    b.append(("img", png, "Fig. 23a analogue: one point per surface change and method; "
                          "good estimators sit in the lower-left box (error <= 0.05, delay "
                          "<= 2 s). Crosses on the top line: changes never tracked."))
    b += _verdicts(result, methods)
    # throughput and timings
    b.append(("h2", "5. Timings and throughput"))
    b.append(("table", ["stage", "seconds"], [[k, f"{v:.2f}"] for k, v in result.timings]))
    b.append(("table", ["method", "backend", "samples", "samples/s"],
              [[m, t["backend"], str(t["samples"]), f"{t['samples_per_s']:,.0f}"]
               for m, t in result.throughput.items()]))
    b.append(("h2", "6. Versions and configs"))
    import casadi as ca

    b.append(("p", f"frictionlab {__version__}, CasADi {ca.__version__}. Configs used: "
                   + ", ".join(sorted(p.name for p in (out / "configs").glob("*.yaml")))
                   + " (in configs/), the identified vehicle identification/identified.yaml, "
                     "the gains design/gains.yaml, the build manifest build/manifest.json."))
    return b


def _verdicts(result, methods):
    b = []
    s = result.summary
    if {"integrated", "lateral", "longitudinal"} <= set(s):
        i, la, lo = s["integrated"], s["lateral"], s["longitudinal"]
        def delay(x):  # untracked changes first, then the mean delay of the tracked ones
            d = x["mean_delay"]
            return (x["untracked_changes"], math.inf if d is None else d)

        worse = [n for n, x in (("lateral-only", la), ("longitudinal-only", lo))
                 if i["mean_steady_state_error"] > x["mean_steady_state_error"]
                 or delay(i) > delay(x)]
        strictly = [n for n, x in (("lateral-only", la), ("longitudinal-only", lo))
                    if i["mean_steady_state_error"] < x["mean_steady_state_error"]
                    and delay(i) < delay(x)]
        if worse:
            verdict = f"the integrated estimator is NOT better than {' and '.join(worse)}."
        elif len(strictly) == 2:
            verdict = "the integrated estimator is better on both."
        else:
            verdict = ("the integrated estimator is no worse on either and better on at least "
                       "one; a tie: " + ", ".join(n for n in ("lateral-only", "longitudinal-only")
                                                if n not in strictly) + " has the same mean "
                       "delay (the same surface changes go untracked).")
        b.append(("p", "Integrated vs single-excitation estimators (mean steady-state error; "
                       "untracked changes, then mean delay of the tracked ones): " + verdict))
    lines = []
    for name in TARGET_SCENARIOS:
        ev = result.evaluations.get(("integrated", name))
        if ev is None:
            continue
        worst_err = max(p.steady_state_error for p in ev.patches)
        delays = [p.delay for p in ev.patches if p.delay is not None]
        worst_delay = max(delays) if delays else 0.0  # inf if one is never tracked
        ok = worst_err <= TARGET_ERROR and worst_delay <= TARGET_DELAY
        lines.append(f"{name}: worst steady-state error {worst_err:.3f} (target "
                     f"{TARGET_ERROR}), worst delay {_fmt(worst_delay, '.2f')} s (target "
                     f"{TARGET_DELAY} s): {'met' if ok else 'MISSED'}.")
    if lines:
        b.append(("p", "Targets for the integrated estimator: " + " ".join(lines)))
    return b


def _md(blocks, out: Path) -> str:
    lines = []
    for blk in blocks:
        kind = blk[0]
        if kind == "h1":
            lines += [f"# {blk[1]}", ""]
        elif kind == "h2":
            lines += [f"## {blk[1]}", ""]
        elif kind == "p":
            lines += [blk[1], ""]
        elif kind == "table":
            head, rows = blk[1], blk[2]
            lines.append("| " + " | ".join(head) + " |")
            lines.append("|" + "---|" * len(head))
            lines += ["| " + " | ".join(r) + " |" for r in rows]
            lines.append("")
        elif kind == "img":
            lines += [f"![{blk[2]}]({os.path.relpath(blk[1], out)})", ""]
    return "\n".join(lines)


def _html(blocks) -> str:
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>frictionlab report"
             "</title><style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;}"
             "table{border-collapse:collapse;margin:1em 0;font-size:90%}td,th{border:1px solid "
             "#ccc;padding:3px 8px}th{background:#eee}img{max-width:100%}</style></head><body>"]
    for blk in blocks:
        kind = blk[0]
        if kind in ("h1", "h2"):
            parts.append(f"<{kind}>{html.escape(blk[1])}</{kind}>")
        elif kind == "p":
            parts.append(f"<p>{html.escape(blk[1])}</p>")
        elif kind == "table":
            parts.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in blk[1])
                         + "</tr>")
            for r in blk[2]:
                parts.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>")
            parts.append("</table>")
        elif kind == "img":
            data = base64.b64encode(Path(blk[1]).read_bytes()).decode()
            parts.append(f"<figure><img alt='{html.escape(blk[2])}' "
                         f"src='data:image/png;base64,{data}'><figcaption>"
                         f"{html.escape(blk[2])}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write_report(result, eval_logs, truths, estimates, settings, idres_plots) -> list[Path]:
    """Write ``report.md`` and ``report.html`` into the run folder."""
    blocks = _blocks(result, eval_logs, truths, estimates, settings, idres_plots)
    out = result.out_dir
    return [write_text_atomic(out / "report.md", _md(blocks, out)),
            write_text_atomic(out / "report.html", _html(blocks))]
