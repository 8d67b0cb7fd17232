"""The tire family of the K(mu) map: the curve, its fit and the choice by fit quality.

Issue 13 item 5: K must mean the same in identification and in the runtime's K -> mu
inversion whatever the tire's curve.  A Brush curve (Eq. 34) has a secant ``Fx/kappa``
that falls linearly with the slip; a measured (Magic-Formula) tire's is flat to second
order.  Fitting a Brush K to MF data gives a compromise that the runtime then inverts at
other slips (0.79 instead of 0.925 on concrete at 0.5 % slip, docs/identification.md).

The logs here are synthetic and noise-free straight accelerations (no simulator: the
driven force and the loads follow the fit's own balance, Eq. 27 with load transfer), so
each truth curve is recovered exactly by its own family; tolerances are stated per test.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from frictionlab.config import load_dataclass, load_vehicle, resolve_config
from frictionlab.errors import UserInputError
from frictionlab.identification.api import _pooled_rms
from frictionlab.identification.longitudinal import fit_stiffness
from frictionlab.identification.preprocess import wheel_loads
from frictionlab.identification.segments import Segment
from frictionlab.identification.settings import IdentificationSettings
from frictionlab.io.record import Log
from frictionlab.models.brush import brush_combined_slip
from frictionlab.models.longitudinal import (
    SIMILARITY_SHAPE,
    STIFFNESS_CURVES,
    longitudinal_tire_force,
    similarity_longitudinal_force,
    stiffness_secant,
)
from frictionlab.models.magic_formula import mf_longitudinal_factors, mf_pure_longitudinal
from frictionlab.models.parameters import GRAVITY, LongitudinalParameters
from frictionlab.simulator.tires import load_tire_parameters

FZ, MU, K = 4958.0, 0.925, 1.1e5


def test_similarity_curve_slope_peak_and_symmetry():
    """Slope B C D = K Fz/Fz_ref at zero slip (rel 1e-9), peak D = mu Fz where
    C atan(B kappa) = pi/2 (rel 1e-12), odd in kappa (abs 1e-9 N)."""
    kap = ca.SX.sym("k")
    for fz in (FZ, 1.3 * FZ):
        f = similarity_longitudinal_force(kap, MU, fz, K, FZ)
        slope = float(ca.Function("d", [kap], [ca.jacobian(f, kap)])(0.0))
        assert slope == pytest.approx(K * fz / FZ, rel=1e-9)
        b = K * fz / FZ / (SIMILARITY_SHAPE * MU * fz)
        k_peak = np.tan(np.pi / (2.0 * SIMILARITY_SHAPE)) / b
        assert float(similarity_longitudinal_force(k_peak, MU, fz, K, FZ)) == pytest.approx(
            MU * fz, rel=1e-12)
        for k in (0.003, 0.02, 0.2):
            assert float(similarity_longitudinal_force(-k, MU, fz, K, FZ)) == pytest.approx(
                -float(similarity_longitudinal_force(k, MU, fz, K, FZ)), abs=1e-9)


def test_secant_bends_linearly_for_brush_and_quadratically_for_similarity():
    """The property that separates the families: halving the slip halves the secant's
    drop from K for the Brush curve (ratio 2 within 5 %) and quarters it for the
    similarity curve (ratio 4 within 5 %), at 0.25-0.5 % slip on concrete."""
    drops = {c: [1.0 - float(stiffness_secant(k, MU, FZ, K, c)) / K for k in (0.0025, 0.005)]
             for c in STIFFNESS_CURVES}
    assert drops["brush"][1] / drops["brush"][0] == pytest.approx(2.0, rel=0.05)
    assert drops["magic_formula"][1] / drops["magic_formula"][0] == pytest.approx(4.0, rel=0.05)


def test_brush_branch_is_eq34_at_zero_slip_angle():
    """The Brush family is Eq. 34 with C_kappa = K whatever cp and l (rel 1e-12)."""
    for k in (0.002, 0.01, 0.05, 0.5):
        ref = float(brush_combined_slip(k, 0.0, MU, FZ, 1.25e6, 0.085, K)[0])
        assert float(longitudinal_tire_force(k, MU, FZ, K, FZ, "brush")) == pytest.approx(
            ref, rel=1e-12)
    with pytest.raises(UserInputError, match="unknown stiffness curve"):
        longitudinal_tire_force(0.01, MU, FZ, K, FZ, "pacejka")


def test_similarity_curve_matches_the_mf_truth_tire_in_the_runtime_band():
    """Through the MF tire's own slope, the similarity secant is within 2 % of the MF
    truth's up to 1 % slip and within 6.5 % at 2 % (measured 0.2-1.9 % and 1.4-6.1 % on
    concrete, snow, ice: the MF peak is 1.13 mu Fz, the similarity's mu Fz), and at
    every slip closer than the Brush curve through the same slope (2-17 % low)."""
    mf = load_tire_parameters("passenger_car_mf")
    for mu in (0.925, 0.375, 0.175):
        k_mf = float(mf_longitudinal_factors(0.0, mu, FZ, mf)[4])
        for k, tol in ((0.002, 0.02), (0.005, 0.02), (0.01, 0.02), (0.02, 0.065)):
            truth = float(mf_pure_longitudinal(k, mu, FZ, mf)) / k
            sim = float(stiffness_secant(k, mu, FZ, k_mf, "magic_formula")) / truth
            brush = float(stiffness_secant(k, mu, FZ, k_mf, "brush")) / truth
            assert sim == pytest.approx(1.0, abs=tol), (mu, k)
            assert abs(sim - 1.0) < abs(brush - 1.0), (mu, k)


def _straight_log(veh, curve: str, k_true: float, mu: float) -> Log:
    """A noise-free straight acceleration whose driven wheels follow ``curve``.

    ax ramps 0.2-1.6 m/s^2 and back (slips about 0.3-2 % on concrete); the driven force
    is the fit's balance with zero wheel inertia, split over the two rear wheels at their
    transferred loads; the front wheels roll free (kappa = 0).
    """
    dt = 0.01
    t = np.arange(0.0, 12.0, dt)
    ax = 0.9 - 0.7 * np.cos(2.0 * np.pi * t / 12.0)
    vx = 8.0 + np.cumsum(ax) * dt
    lon = veh.longitudinal
    force = (veh.mass * ax + lon.rolling_resistance * veh.mass * GRAVITY
             + 0.5 * lon.air_density * lon.drag_area * vx * np.abs(vx))
    fz = wheel_loads(veh, ax, np.zeros_like(ax), True)["rl"]
    kap = np.array([brentq(lambda k, f=f, z=z: float(longitudinal_tire_force(
        k, mu, z, k_true, veh.Fz_rear, curve)) - f / 2.0, 0.0, 0.2) for f, z in zip(
        force, fz, strict=True)])
    w_free = vx / veh.wheel_radius
    cols = {"t": t, "vx": vx, "ax": ax, "omega_fl": w_free, "omega_fr": w_free,
            "omega_rl": w_free * (1.0 + kap), "omega_rr": w_free * (1.0 + kap),
            "mu_ref": np.full_like(t, mu)}
    return Log.from_columns(cols)


@pytest.mark.slow
@pytest.mark.parametrize("truth", STIFFNESS_CURVES)
def test_each_family_recovers_its_own_k_and_wins_on_its_own_data(truth):
    """On a noise-free log from one family, that family's K is recovered within 1e-5
    (measured 4e-7) and its RMS residual is below a third of the other family's
    (measured 0.004 N against 77-78 N, the other's K 14-16 % off): the choice by fit
    quality in ``identify`` picks it."""
    veh = load_vehicle("jaguar_s_type")
    settings = load_dataclass(resolve_config("default", "identification"),
                              IdentificationSettings)
    k_true = 1.1e5 if truth == "magic_formula" else 1.44e5
    lg = _straight_log(veh, truth, k_true, MU)
    seg = [Segment("small_slip", 0, 100, len(lg.t) - 100, 1.0, float(lg.t[-101]))]
    lon = veh.longitudinal
    fits = {c: fit_stiffness(lg, seg, veh, settings, lon.rolling_resistance, lon.drag_area,
                             curve=c) for c in STIFFNESS_CURVES}
    assert fits[truth].estimates[0].value == pytest.approx(k_true, rel=1e-5)
    other = next(c for c in STIFFNESS_CURVES if c != truth)
    assert _pooled_rms([fits[truth]]) < _pooled_rms([fits[other]]) / 3.0


def test_curve_choices_match_the_vehicle_file():
    """The vehicle file's ``longitudinal.stiffness_curve`` offers exactly
    :data:`STIFFNESS_CURVES`, the families identification compares."""
    field = LongitudinalParameters.__dataclass_fields__["stiffness_curve"]
    assert tuple(field.metadata["choices"]) == STIFFNESS_CURVES
    assert field.default == "brush"  # every existing vehicle file keeps the paper's curve
