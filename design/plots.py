"""Fig. 7: the robust stability region for the designed gains beside the paper's (Eq. 22)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from frictionlab.design.observer import build_observer
from frictionlab.design.pipeline import gains_vector
from frictionlab.design.region import RegionEvaluator, saturation_angle
from frictionlab.design.settings import DesignSettings, GridSettings
from frictionlab.io.figures import save_figure
from frictionlab.models.functions import parameter_vector
from frictionlab.models.parameters import ObserverGains, VehicleParameters

N_PLANE = 41
"""Points per axis of the (alpha_f/alpha_f,sl, alpha_r/alpha_r,sl) plane."""


def plot_fig7(vehicle: VehicleParameters, settings: DesignSettings, gains: ObserverGains,
              out_dir: Path, vx: float = 20.0, mus: tuple[float, ...] = (1.0, 0.5), *,
              paper_gains: ObserverGains) -> list[Path]:
    """Write ``fig7_alpha_plane.png`` and ``fig7_force_yaw.png`` into ``out_dir``.

    (a) RS membership (Eq. 14, the reading of ``settings``) in the
    (alpha_f/alpha_f,sl, alpha_r/alpha_r,sl) plane (Eq. 23), (b) in the yaw rate [rad/s]
    - lateral force Fyf + Fyr [N] plane, both at ``delta = 0`` and ``vx`` [m/s]; one row
    per friction value in ``mus`` (the friction range of the grid is ``(0, mu]``, so
    ``alpha_sl`` and ``eps`` follow ``mu_max = 1`` as in the design), designed gains on the
    left, Eq. 22 on the right.  The activation box of ``gains.metrics`` (if present) is
    drawn as dashed lines ``|alpha_f| / alpha_f,sl = min, max``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    out_dir.mkdir(parents=True, exist_ok=True)
    p = parameter_vector(vehicle)
    obs = build_observer(gains.l1_form)
    sets = {"designed": gains_vector(gains), "paper Eq. 22": gains_vector(paper_gains)}
    metrics = gains.metrics or {}
    box = (metrics.get("activation_alpha_bar_min"), metrics.get("activation_alpha_bar_max"))
    cmap = ListedColormap(["#2b2b3a", "#4a4a6a", "#8a7a3a", "#d8b020", "#ffe066"])
    rows = []
    for mu in mus:
        # Grid at friction mu only: n_mu = 1 with mu_max = mu gives the single value mu;
        # the constants (alpha_f,sl(mu_max), eps_max, error box) must stay those of the
        # design, so the region is built with the design's mu_max and a one-point mu axis.
        grid = GridSettings(n_alpha_f=N_PLANE, n_alpha_r=N_PLANE, n_mu=1, vx=(vx,),
                            delta=(0.0,))
        region = RegionEvaluator.build(obs, vehicle, settings, grid,
                                       settings.validation_annulus, p)
        pts = _at_mu(region, vehicle, mu)
        region = _replace_points(region, pts)
        fy = np.asarray(obs.plant.map(pts.size)(pts.z, pts.u, p)[1])[0]
        rows.append((mu, region, pts, fy, {n: region.indicator(g) for n, g in sets.items()}))
    files = []
    for kind in ("alpha_plane", "force_yaw"):
        fig, axes = plt.subplots(len(mus), 2, figsize=(10.5, 4.3 * len(mus)), squeeze=False,
                                 constrained_layout=True)
        mesh = None
        for i, (mu, _, pts, fy, ind) in enumerate(rows):
            for j, (name, inside) in enumerate(ind.items()):
                ax = axes[i, j]
                if kind == "alpha_plane":
                    x = pts.alpha_f_bar.reshape(N_PLANE, N_PLANE)
                    y = pts.alpha_r_bar.reshape(N_PLANE, N_PLANE)
                    mesh = ax.pcolormesh(x, y, inside.reshape(N_PLANE, N_PLANE), cmap=cmap,
                                         vmin=0.0, vmax=1.0, shading="nearest")
                    ax.set_xlabel(r"$\bar\alpha_f = \alpha_f / \alpha_{f,sl}$")
                    ax.set_ylabel(r"$\bar\alpha_r = \alpha_r / \alpha_{r,sl}$")
                    ax.set_aspect("equal")
                    if j == 0 and box[0] is not None and np.isfinite(box[0]):
                        for b in (box[0], box[1], -box[0], -box[1]):
                            ax.axvline(b, color="tab:cyan", ls="--", lw=1.2)
                        ax.plot([], [], color="tab:cyan", ls="--",
                                label=f"activation box |ᾱf| ∈ [{box[0]:.2f}, {box[1]:.2f}]")
                        ax.legend(loc="lower right", fontsize=8, framealpha=0.8)
                else:
                    mesh = ax.scatter(pts.u[1], fy / 1e3, c=inside, cmap=cmap, vmin=0.0,
                                      vmax=1.0, s=9, marker="s", linewidths=0)
                    ax.set_xlabel("yaw rate r [rad/s]")
                    ax.set_ylabel(r"lateral force $F_{yf} + F_{yr}$ [kN]")
                    ax.grid(alpha=0.3)
                ax.set_title(f"{name}, μ = {mu}: RS {inside.mean():.2f} of the plane",
                             fontsize=10)
        cbar = fig.colorbar(mesh, ax=axes, shrink=0.8, ticks=[0.0, 0.5, 1.0])
        cbar.set_label("in RS (Eq. 14): 1 inside (bright), 0 outside"
                       + ("; share of members" if settings.uncertainty.evaluation
                          == "per_member" else ""))
        fig.suptitle(f"Fig. 7 robust stability region, vx = {vx:g} m/s, δ = 0 "
                     f"(reading: {settings.coordinates} errors, decay {settings.decay}, "
                     f"estimates {settings.estimate_range})", fontsize=11)
        path = out_dir / f"fig7_{kind}.png"
        files.append(save_figure(fig, path, dpi=110))  # atomic; closes the figure
    return files


def _at_mu(region: RegionEvaluator, vehicle: VehicleParameters, mu: float):
    """The points of ``region`` (one mu value) moved to friction ``mu`` (Eq. 23 axes)."""
    from dataclasses import replace

    pts = region.points
    cp, ll = vehicle.tire.cp, vehicle.tire.l
    alpha_f = pts.alpha_f_bar * saturation_angle(mu, vehicle.Fz_front, cp, ll)
    alpha_r = pts.alpha_r_bar * saturation_angle(mu, vehicle.Fz_rear, cp, ll)
    vx, delta = pts.u[0], pts.u[2]
    r = (alpha_f - alpha_r + delta) * vx / vehicle.wheelbase
    return replace(pts, z=np.vstack([alpha_f, np.full_like(alpha_f, mu)]),
                   u=np.vstack([vx, r, delta, pts.u[3]]), alpha_r=alpha_r)


def _replace_points(region: RegionEvaluator, pts) -> RegionEvaluator:
    from dataclasses import replace

    return replace(region, points=pts)
