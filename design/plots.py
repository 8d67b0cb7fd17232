"""Fig. 7: the robust stability region for the designed gains beside the paper's (Eq. 22)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from frictionlab.design.observer import GAIN_NAMES, build_observer
from frictionlab.design.pipeline import paper_gains_vector
from frictionlab.design.region import RegionEvaluator
from frictionlab.design.settings import DesignSettings, GridSettings
from frictionlab.models.functions import parameter_vector
from frictionlab.models.parameters import ObserverGains, VehicleParameters


def plot_fig7(vehicle: VehicleParameters, settings: DesignSettings, gains: ObserverGains,
              out_dir: Path, vx: float = 20.0, mu: float = 1.0) -> list[Path]:
    """Write ``fig7_alpha_plane.png`` and ``fig7_force_yaw.png`` into ``out_dir``.

    (a) RS membership in the (alpha_f/alpha_f,sl, alpha_r/alpha_r,sl) plane (Eq. 23),
    (b) in the lateral force [N] - yaw rate [rad/s] plane, both at ``delta = 0``,
    ``vx`` [m/s] and friction ``mu`` [-], for the designed and the Eq. 22 gains.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    p = parameter_vector(vehicle)
    obs = build_observer(gains.l1_form)
    grid = GridSettings(n_alpha_f=41, n_alpha_r=41, n_mu=1, vx=(vx,), delta=(0.0,))
    s2 = DesignSettings(**{**settings.__dict__, "mu_max": mu})
    region = RegionEvaluator.build(obs, vehicle, s2, grid, settings.validation_annulus, p)
    sets = {"designed": np.array([getattr(gains, n) for n in GAIN_NAMES]),
            "paper Eq. 22": paper_gains_vector(settings)}
    pts = region.points
    fy = np.asarray(obs.plant.map(pts.size)(pts.z, pts.u, p)[1])[0]
    files = []
    for kind in ("alpha_plane", "force_yaw"):
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.5), sharex=True, sharey=True)
        for ax, (name, g) in zip(axes, sets.items(), strict=True):
            inside = region.indicator(g)
            if kind == "alpha_plane":
                x, y, xl, yl = pts.alpha_f_bar, pts.alpha_r_bar, "alpha_f / alpha_f,sl", \
                    "alpha_r / alpha_r,sl"
            else:
                x, y, xl, yl = pts.u[1], fy, "yaw rate r [rad/s]", "lateral force Fyf+Fyr [N]"
            ax.scatter(x[~inside], y[~inside], s=6, c="0.25")
            ax.scatter(x[inside], y[inside], s=6, c="gold")
            ax.set_title(f"{name}: RS {inside.mean():.3f}")
            ax.set_xlabel(xl)
            ax.set_ylabel(yl)
        fig.suptitle(f"Fig. 7 RS region (bright), vx = {vx} m/s, mu = {mu}, delta = 0")
        path = out_dir / f"fig7_{kind}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)
    return files
