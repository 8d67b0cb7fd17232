"""The tire fit on the real track log, with and without the peak-utilisation bound (JSON).

Runs ``identify --only tire --config track`` on ``shared/data/stanford-20140222/log.csv``
(channel map ``stanford_20140222``, vehicle ``stanford_track_car``) three times:
``tire.mu_lower_bound`` = ``combined`` (the default), ``axle`` and ``none`` (the fit as it
was before the bound), and prints for each mu with its interval, whether the bound was
active, the unconstrained mu, cp l^2, the residual RMS and the log's peak utilisation.
With ``--plot PATH`` it draws the axle utilisation ``|F_axle| / Fz_axle`` (Eq. 38) of the
fit's samples against the slip angle, with the Brush curves of the bounded and the
unbounded fit at the static axle loads (``docs/img/stanford_tire_fit.png``).

    python bench/stanford_identification.py [--log PATH] [--plot PATH]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from frictionlab.config import load_dataclass, load_vehicle, resolve_config
from frictionlab.identification.api import identify
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.io.ingest import gap_free_log
from frictionlab.models.brush import brush_lateral_force

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_LOG = ROOT.parent / "shared" / "data" / "stanford-20140222" / "log.csv"
VIEWS = ("combined", "axle", "none")


def _run(lg, veh, settings, view: str) -> tuple[dict, object]:
    s = replace(settings, tire=replace(settings.tire, mu_lower_bound=view))
    t0 = time.perf_counter()
    res = identify([lg], veh, s, only="tire")
    fit = res.fit("tire")
    mu, cpl2 = res.parameter("mu_test_surface"), res.parameter("tire.cp_l2")
    diag = fit.diagnostics
    hi = mu.ci95[1]
    out = {"mu": mu.value, "mu_sd": mu.std_error,
           "mu_interval": [mu.ci95[0], hi if np.isfinite(hi) else None],
           "mu_identifiable": mu.identifiable,
           "bound": diag["mu_bound"]["value"], "bound_active": diag["mu_bound"]["active"],
           "mu_unconstrained": diag["mu_bound"]["mu_unconstrained"],
           "cp_l2_N": cpl2.value, "cp_l2_sd_N": cpl2.std_error, "cp_l2_interval_N": cpl2.ci95,
           "residual_rms_N": fit.residual_rms, "saturation_ratio": diag["saturation"]["ratio"],
           "n_samples": fit.n_samples, "n_segments": fit.n_segments,
           "solver_status": fit.solver_status, "wall_s": time.perf_counter() - t0}
    return out, res


def _plot(path: Path, veh, runs: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from frictionlab.io.figures import save_figure

    res_b, res_n = runs["combined"], runs["none"]
    pd = res_b.fit("tire").plot_data
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.4), sharey=True)
    a_deg = np.linspace(0.0, 9.0, 200)
    for ax, axle, fz in zip(axs, ("f", "r"), (veh.Fz_front, veh.Fz_rear), strict=True):
        alpha = np.abs(np.rad2deg(pd[f"alpha_{axle}"]))
        util = np.abs(pd[f"F{axle}_meas"]) / pd[f"Fz_{axle}"]
        ax.plot(alpha, util, ".", ms=1.5, color="0.55", label="measured, Eq. 38 / axle load")
        for res, style, lab in ((res_b, "-", "Brush fit, mu >= peak utilisation"),
                                (res_n, "--", "Brush fit without the bound")):
            mu = res.parameter("mu_test_surface").value
            cpl2 = res.parameter("tire.cp_l2").value
            l0 = veh.tire.l
            fy = np.array([float(brush_lateral_force(np.radians(a), mu, fz, cpl2 / l0**2, l0))
                           for a in a_deg])
            ax.plot(a_deg, np.abs(fy) / fz, style, lw=1.4,
                    label=f"{lab} (mu {mu:.3f}, cp l^2 {cpl2 / 1e3:.1f} kN)")
        mu_b = res_b.parameter("mu_test_surface")
        ax.axhspan(mu_b.ci95[0], mu_b.ci95[1], color="C0", alpha=0.12,
                   label=f"mu interval [{mu_b.ci95[0]:.3f}, {mu_b.ci95[1]:.3f}]")
        ax.set_title(f"{'front' if axle == 'f' else 'rear'} axle, residual RMS "
                     f"{res_b.fit('tire').residual_rms[f'F{axle}']:.0f} N (bounded fit)")
        ax.set_xlabel("|slip angle| [deg]")
        ax.grid(True, lw=0.3)
    axs[0].set_ylabel("|axle lateral force| / axle load [-]")
    axs[0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Stanford track log 20140222: 51 quasi-steady segments, 2746 samples; "
                 "Brush curves at the static axle loads", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, default=DEFAULT_LOG)
    ap.add_argument("--plot", type=Path, default=None)
    args = ap.parse_args()
    lg = gap_free_log(args.log, "stanford_20140222")
    veh = load_vehicle("stanford_track_car")
    settings = load_dataclass(resolve_config("track", "identification"), IdentificationSettings)
    out: dict = {"log": str(args.log)}
    runs = {}
    for view in VIEWS:
        out[view], runs[view] = _run(lg, veh, settings, view)
    util = runs["combined"].fit("tire").diagnostics["utilisation"]
    out["peak_utilisation"] = {k: util[k] for k in ("combined", "front_axle", "rear_axle",
                                                     "percentile", "lowpass_hz", "n_samples")}
    if args.plot is not None:
        _plot(args.plot, veh, runs)
        out["plot"] = str(args.plot)
    print(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
