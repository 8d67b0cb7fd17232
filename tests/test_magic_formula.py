"""The Magic-Formula truth tire: MF identities, friction and load scaling, smoothness,
the parameter files, and the simulator's truth selection."""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from frictionlab.config import ConfigError, load_vehicle
from frictionlab.models.magic_formula import (
    MagicFormulaParameters,
    load_increment,
    mf_combined_slip,
    mf_lateral_factors,
    mf_longitudinal_factors,
    mf_pneumatic_trail,
    mf_pure_aligning,
    mf_pure_lateral,
    mf_pure_longitudinal,
    mf_residual_moment,
)
from frictionlab.models.parameters import GRAVITY
from frictionlab.simulator.api import load_simulator_settings, simulate
from frictionlab.simulator.scenarios import SURFACE_MU
from frictionlab.simulator.tires import (
    DEFAULT_TIRE_PARAMETERS,
    available_tire_parameters,
    load_tire_parameters,
)

FZ = 5000.0
"""Load [N] of the identities: about a Jaguar front tire (dfz = 0.25 for the set)."""


@cache
def _set() -> MagicFormulaParameters:
    return load_tire_parameters()


@cache
def _functions(p: MagicFormulaParameters | None = None) -> ca.Function:
    """``f(kappa, alpha, mu, Fz) -> (Fx0, Fy0, Mz0, t, Mzr, Fx, Fy, Mz)`` of one tire."""
    p = p or _set()
    k, a, mu, fz = (ca.SX.sym(n) for n in ("kappa", "alpha", "mu", "Fz"))
    outs = [mf_pure_longitudinal(k, mu, fz, p), mf_pure_lateral(a, mu, fz, p),
            mf_pure_aligning(a, mu, fz, p), mf_pneumatic_trail(a, mu, fz, p),
            mf_residual_moment(a, mu, fz, p), *mf_combined_slip(k, a, mu, fz, p)]
    return ca.Function("mf", [k, a, mu, fz], outs)


def _eval(i: int, kappa, alpha, mu=1.0, fz=FZ, p=None) -> float:
    return float(_functions(p)(kappa, alpha, mu, fz)[i])


def _peak(fun, hi: float) -> tuple[float, float]:
    """``(slip, value)`` of the maximum of ``fun`` on ``(0, hi)`` (bounded Brent)."""
    res = minimize_scalar(lambda x: -fun(x), bounds=(1e-4, hi), method="bounded",
                          options={"xatol": 1e-9})
    return float(res.x), float(-res.fun)


def _lateral_peak(mu=1.0, fz=FZ, p=None) -> tuple[float, float]:
    return _peak(lambda a: -_eval(1, 0.0, a, mu, fz, p), 0.6)


def _longitudinal_peak(mu=1.0, fz=FZ, p=None) -> tuple[float, float]:
    return _peak(lambda k: _eval(0, k, 0.0, mu, fz, p), 0.6)


def _with(p: MagicFormulaParameters, section: str, **values) -> MagicFormulaParameters:
    return replace(p, **{section: replace(getattr(p, section), **values)})


# ----------------------------------------------------------------------- MF identities


def test_packaged_set_loads_and_is_listed():
    assert DEFAULT_TIRE_PARAMETERS in available_tire_parameters()
    p = _set()
    assert p.general.Fz0 == 4000.0 and p.general.R0 == pytest.approx(0.3135)
    assert "Pacejka" in p.source


@pytest.mark.parametrize("mu", [0.925, 0.375, 0.175])
def test_peak_values_are_the_d_factors(mu):
    p = _set()
    lam = mu / p.general.mu_nominal
    dfz = load_increment(FZ, p.general.Fz0)
    _, fy_peak = _lateral_peak(mu)
    _, fx_peak = _longitudinal_peak(mu)
    # D = (pD1 + pD2 dfz) lambda_mu Fz; the sine reaches 1 exactly at the peak slip
    assert fy_peak == pytest.approx((p.lateral.pDy1 + p.lateral.pDy2 * dfz) * lam * FZ,
                                    rel=1e-9)
    assert fx_peak == pytest.approx((p.longitudinal.pDx1 + p.longitudinal.pDx2 * dfz)
                                    * lam * FZ, rel=1e-9)
    assert float(mf_lateral_factors(0.0, mu, FZ, p)[2]) == pytest.approx(fy_peak, rel=1e-9)


@pytest.mark.parametrize("mu", [0.925, 0.175])
def test_initial_slopes_are_bcd(mu):
    p = _set()
    bx, cx, dx, _, kx, _, _ = (float(v) for v in mf_longitudinal_factors(0.0, mu, FZ, p))
    by, cy, dy, _, ky, _, _ = (float(v) for v in mf_lateral_factors(0.0, mu, FZ, p))
    # K = B C D up to the epsilon of B = K / (C D + eps): 1e-3 N in > 1e3 N
    assert bx * cx * dx == pytest.approx(kx, rel=1e-6)
    assert by * cy * dy == pytest.approx(ky, rel=1e-6)
    k, a = ca.SX.sym("k"), ca.SX.sym("a")
    dfx = ca.Function("d", [k], [ca.jacobian(mf_pure_longitudinal(k, mu, FZ, p), k)])
    dfy = ca.Function("d", [a], [ca.jacobian(mf_pure_lateral(a, mu, FZ, p), a)])
    # the exact derivative at 0 (Fy opposes alpha: -K_y), and a central difference
    assert float(dfx(0.0)) == pytest.approx(kx, rel=1e-6)
    assert float(dfy(0.0)) == pytest.approx(-ky, rel=1e-6)
    h = 1e-6
    fd = (_eval(0, h, 0.0, mu) - _eval(0, -h, 0.0, mu)) / (2 * h)
    assert fd == pytest.approx(kx, rel=1e-6)  # O(h^2) truncation, ~1e-9 rounding
    # slip stiffness of the set at this load: Fz (pKx1 + pKx2 dfz) exp(pKx3 dfz) lambda_K
    lo, dfz = p.longitudinal, load_increment(FZ, p.general.Fz0)
    lam_k = (mu / p.general.mu_nominal) ** p.general.stiffness_mu_exponent
    assert kx == pytest.approx(FZ * (lo.pKx1 + lo.pKx2 * dfz) * np.exp(lo.pKx3 * dfz) * lam_k,
                               rel=1e-12)


def test_aligning_moment_changes_sign_where_the_trail_vanishes():
    p = _set()
    a0 = brentq(lambda a: _eval(3, 0.0, a), 0.01, 0.5, xtol=1e-12)
    # Mzr = 0 for the symmetric set, so Mz = -t Fy changes sign at the trail's zero
    assert _eval(2, 0.0, a0 - 1e-3) > 0 > _eval(2, 0.0, a0 + 1e-3)
    assert abs(_eval(2, 0.0, a0)) < 1e-6
    a_mz_peak, _ = _peak(lambda a: _eval(2, 0.0, a), a0)
    a_fy_peak, fy_peak = _lateral_peak()
    # the moment peaks early and vanishes when the force has saturated: for this set the
    # zero lies within 0.5 deg of the (very flat) Fy peak, just before it
    assert a_mz_peak < 0.5 * a0
    assert abs(a0 - a_fy_peak) < np.radians(0.5)
    assert -_eval(1, 0.0, a0) > 0.999 * fy_peak
    # with a residual moment the crossing of t stays where it was and Mz(a0) = Mzr
    q = _with(p, "aligning", qDz6=0.01)
    assert _eval(3, 0.0, a0, p=q) == pytest.approx(0.0, abs=1e-12)
    assert _eval(2, 0.0, a0, p=q) == pytest.approx(_eval(4, 0.0, a0, p=q), abs=1e-9)
    assert _eval(4, 0.0, a0, p=q) > 0.0


def test_trail_at_zero_slip_is_dt():
    p = _set()
    dfz = load_increment(FZ, p.general.Fz0)
    dt = FZ * p.general.R0 / p.general.Fz0 * (p.aligning.qDz1 + p.aligning.qDz2 * dfz)
    assert _eval(3, 0.0, 0.0) == pytest.approx(dt, rel=1e-12)
    # restoring: Mz has the sign of alpha (as the Brush tau_a), Fy the opposite one
    assert _eval(2, 0.0, 0.02) > 0 and _eval(1, 0.0, 0.02) < 0


@pytest.mark.parametrize("slip", [1e-4, 0.01, 0.05, 0.2, 0.5])
def test_odd_symmetry_without_shifts(slip):
    # the packaged set has no shifts or sign terms
    assert _eval(1, 0.0, -slip) == pytest.approx(-_eval(1, 0.0, slip), rel=1e-12)
    assert _eval(0, -slip, 0.0) == pytest.approx(-_eval(0, slip, 0.0), rel=1e-12)
    assert _eval(2, 0.0, -slip) == pytest.approx(-_eval(2, 0.0, slip), rel=1e-12, abs=1e-12)
    # combined: Fy odd in alpha at a fixed kappa (and Fx even in alpha)
    assert _eval(6, 0.05, -slip) == pytest.approx(-_eval(6, 0.05, slip), rel=1e-12)
    assert _eval(5, 0.05, -slip) == pytest.approx(_eval(5, 0.05, slip), rel=1e-12)


def test_a_shift_breaks_the_symmetry():
    q = _with(_set(), "lateral", pVy1=0.02, pVy2=0.0)
    # SVy = Fz (pVy1 + pVy2 dfz) lambda_mu at mu = 1
    assert _eval(1, 0.0, 0.0, p=q) == pytest.approx(0.02 * FZ / q.general.mu_nominal,
                                                    rel=1e-12)
    q = _with(_set(), "lateral", pHy1=0.003)
    assert _eval(1, 0.0, -0.05, p=q) != pytest.approx(-_eval(1, 0.0, 0.05, p=q), rel=1e-3)


@pytest.mark.parametrize("slip", [0.0, 0.003, 0.03, 0.1, 0.3])
def test_combined_slip_reduces_to_pure_slip(slip):
    for mu in (0.925, 0.175):
        # kappa = 0: Fy, Mz are the pure lateral ones and Fx = 0
        assert _eval(6, 0.0, slip, mu) == pytest.approx(_eval(1, 0.0, slip, mu), rel=1e-12,
                                                        abs=1e-9)
        assert _eval(7, 0.0, slip, mu) == pytest.approx(_eval(2, 0.0, slip, mu), rel=1e-9,
                                                        abs=1e-9)
        assert _eval(5, 0.0, slip, mu) == pytest.approx(0.0, abs=1e-9)
        # alpha = 0: Fx is the pure longitudinal force, Fy = Mz = 0
        assert _eval(5, slip, 0.0, mu) == pytest.approx(_eval(0, slip, 0.0, mu), rel=1e-12,
                                                        abs=1e-9)
        assert _eval(6, slip, 0.0, mu) == pytest.approx(0.0, abs=1e-9)
        assert _eval(7, slip, 0.0, mu) == pytest.approx(0.0, abs=1e-9)


def test_combined_slip_stays_inside_the_friction_ellipse():
    p = _set()
    mu = 0.925
    _, fx_max = _longitudinal_peak(mu)
    _, fy_max = _lateral_peak(mu)
    for kappa in (0.02, 0.1, 0.3):
        for alpha in (0.02, 0.1, 0.25):
            fx, fy = _eval(5, kappa, alpha, mu), _eval(6, kappa, alpha, mu)
            assert (fx / fx_max) ** 2 + (fy / fy_max) ** 2 <= 1.0 + 1e-9
            # each force is lowered by slip in the other direction
            assert abs(fx) < abs(_eval(0, kappa, 0.0, mu))
            assert abs(fy) < abs(_eval(1, 0.0, alpha, mu))
    assert p.combined.rBx1 > 0


def test_mu_scales_the_peak_and_moves_the_peak_slip_less_than_proportionally():
    q = _set().general.stiffness_mu_exponent
    a1, fy1 = _lateral_peak(0.925)
    k1, fx1 = _longitudinal_peak(0.925)
    for mu in (0.375, 0.175):
        ratio = mu / 0.925
        a2, fy2 = _lateral_peak(mu)
        k2, fx2 = _longitudinal_peak(mu)
        assert fy2 / fy1 == pytest.approx(ratio, rel=1e-9)
        assert fx2 / fx1 == pytest.approx(ratio, rel=1e-9)
        # peak slip ~ lambda_mu^(1-q), exactly (B scales as lambda_mu^(q-1); MF 6.1 works
        # in tan(alpha)); a Brush tire's peak slip is proportional to mu
        assert np.tan(a2) / np.tan(a1) == pytest.approx(ratio ** (1.0 - q), rel=1e-5)
        assert k2 / k1 == pytest.approx(ratio ** (1.0 - q), rel=1e-5)
        assert a2 / a1 > ratio
        # the trail's zero crossing moves in the same way
        z1 = brentq(lambda a: _eval(3, 0.0, a, 0.925), 0.01, 0.6)
        z2 = brentq(lambda a, m=mu: _eval(3, 0.0, a, m), 0.005, 0.6)
        assert np.tan(z2) / np.tan(z1) == pytest.approx(ratio ** (1.0 - q), rel=1e-6)


def test_peak_grows_less_than_proportionally_with_load():
    p = _set()
    assert p.lateral.pDy2 < 0 and p.longitudinal.pDx2 < 0
    loads = (2000.0, 4000.0, 6000.0, 8000.0)
    fy = [_lateral_peak(0.925, fz)[1] for fz in loads]
    fx = [_longitudinal_peak(0.925, fz)[1] for fz in loads]
    ky = [float(mf_lateral_factors(0.0, 0.925, fz, p)[4]) for fz in loads]
    assert np.all(np.diff(fy) > 0) and np.all(np.diff(fx) > 0)
    # friction coefficient of the peak falls with load; so does Ky / Fz (degressive)
    assert np.all(np.diff(np.divide(fy, loads)) < 0)
    assert np.all(np.diff(np.divide(fx, loads)) < 0)
    assert np.all(np.diff(np.divide(ky, loads)) < 0)


@pytest.mark.parametrize("point", [(0.0, 0.0, 0.925, 5000.0), (0.0, 0.0, 0.175, 50.0),
                                   (1e-12, -1e-12, 0.01, 50.0), (0.0, 0.3, 0.375, 50.0),
                                   (1.2, 0.0, 0.175, 3000.0), (-0.9, -1.2, 2.0, 1e4)])
def test_finite_and_differentiable_everywhere(point):
    p = _set()
    x = ca.SX.sym("x", 4)
    out = ca.vertcat(*mf_combined_slip(x[0], x[1], x[2], x[3], p))
    f = ca.Function("f", [x], [out, ca.jacobian(out, x)]
                    + [ca.hessian(out[i], x)[0] for i in range(3)])
    assert all(np.all(np.isfinite(np.asarray(v))) for v in f(point))


# ------------------------------------------------------------------ parameter files


def _write_set(tmp_path, edit):
    import yaml

    from frictionlab.config import dump_dataclass

    data = dump_dataclass(_set())
    edit(data)
    path = tmp_path / "tire.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_saved_set_loads_back_equal(tmp_path):
    path = _write_set(tmp_path, lambda d: None)
    assert load_tire_parameters(str(path)) == _set()


@pytest.mark.parametrize("edit, key, text", [
    (lambda d: d["lateral"].pop("pKy1"), "lateral.pKy1", "missing key"),
    (lambda d: d["lateral"].update(pKy9=1.0), "lateral.pKy9", "unknown key"),
    (lambda d: d["longitudinal"].update(pCx1=2.5), "longitudinal.pCx1", "must be < 2"),
    (lambda d: d["general"].update(mu_nominal=0.0), "general.mu_nominal", "must be >= 0.05"),
    (lambda d: d["general"].update(stiffness_mu_exponent=1.5),
     "general.stiffness_mu_exponent", "must be <= 1"),
    (lambda d: d["aligning"].update(qDz1=-0.1), "aligning.qDz1", "must be > 0"),
])
def test_bad_set_is_one_clear_error(tmp_path, edit, key, text):
    path = _write_set(tmp_path, edit)
    with pytest.raises(ConfigError, match=text) as err:
        load_tire_parameters(str(path))
    assert err.value.key == key
    assert str(path) in str(err.value)


def test_unknown_set_name_lists_the_packaged_ones():
    with pytest.raises(ConfigError, match="passenger_car_mf"):
        load_tire_parameters("no_such_tire")


def _sim_file(tmp_path, truth_edit) -> str:
    import yaml

    from frictionlab.config import dump_dataclass

    data = dump_dataclass(load_simulator_settings())
    truth_edit(data["truth"])
    path = tmp_path / "sim.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def test_truth_tire_selection_in_the_simulator_file(tmp_path):
    assert load_simulator_settings().truth.tire == "magic_formula"
    # a file written before the key existed still loads: Brush (backwards compatible)
    old = _sim_file(tmp_path, lambda t: (t.pop("tire"), t.pop("tire_parameters")))
    assert load_simulator_settings(old).truth.tire == "brush"
    with pytest.raises(ConfigError, match="must be one of: magic_formula, brush") as err:
        load_simulator_settings(_sim_file(tmp_path, lambda t: t.update(tire="pacejka")))
    assert err.value.key == "truth.tire"
    missing = str(tmp_path / "nowhere.yaml")
    path = _sim_file(tmp_path, lambda t: t.update(tire_parameters=missing))
    with pytest.raises(ConfigError, match="file not found") as err:
        load_simulator_settings(path)
    assert err.value.key == "truth.tire_parameters" and err.value.path == path
    # a bad tire file is reported by its own name and key
    bad = _write_set(tmp_path, lambda d: d["lateral"].update(pCy1=0.0))
    path = _sim_file(tmp_path, lambda t: t.update(tire_parameters=str(bad)))
    with pytest.raises(ConfigError, match="must be > 0") as err:
        load_simulator_settings(path)
    assert err.value.key == "lateral.pCy1" and err.value.path == str(bad)


# ------------------------------------------------------------------------- simulator


@cache
def _steady_state(tire: str):
    veh = load_vehicle("jaguar_s_type")
    settings = load_simulator_settings()
    return veh, simulate(veh, "steady_state",
                         replace(settings, truth=replace(settings.truth, tire=tire)))


@pytest.mark.slow
def test_magic_formula_truth_differs_from_brush_and_is_physical():
    veh, mf = _steady_state("magic_formula")
    _, br = _steady_state("brush")
    assert dict(mf.truth_model) == {"tire": "magic_formula",
                                    "tire_parameters": DEFAULT_TIRE_PARAMETERS,
                                    "tire_set": _set().name}
    assert dict(br.truth_model) == {"tire": "brush"}
    tm, tb = mf.truth, br.truth
    # same steer plan, other tire: the stiffer MF tire needs about half the slip angles
    np.testing.assert_allclose(tm["delta_ref"], tb["delta_ref"], atol=1e-12)
    assert np.max(np.abs(tm["alpha_fl"])) < 0.8 * np.max(np.abs(tb["alpha_fl"]))
    assert np.max(np.abs(tm["tau_a_tot"] - tb["tau_a_tot"])) > 20.0
    # physical: below the friction of the road, and the Brush steer plan still reaches
    # the planned 0.8 mu g steps within 10 %
    mu_g = SURFACE_MU["concrete"] * GRAVITY
    assert np.max(np.abs(tm["ay"])) < mu_g
    assert np.max(np.abs(tm["ay"])) > 0.7 * mu_g
    # a steady left turn is restored by the aligning moment (Eq. 5 reading)
    left = (tm["delta"] > 0.01) & (np.abs(tm["delta_dot"]) < 1e-3)
    assert left.sum() > 100 and np.all(tm["tau_a_tot"][left] < 0)


def test_magic_formula_truth_uses_its_own_slip_stiffness(simulated):
    """Under the MF truth the small-slip Fx/kappa is the set's Kx, not the K(mu) map."""
    veh, res = simulated("straight_accel_ice")
    assert res.truth_model["tire"] == "magic_formula"  # the packaged default
    tr = res.truth
    ok = tr["kappa_rl"] > 0.002
    slope, intercept = np.polyfit(tr["kappa_rl"][ok], tr["Fx_rl"][ok] / tr["kappa_rl"][ok], 1)
    fz = float(np.median(tr["Fz_rl"][ok]))
    kx = float(mf_longitudinal_factors(0.0, SURFACE_MU["ice"], fz, _set())[4])
    assert intercept == pytest.approx(kx, rel=0.03)
    k_map = np.interp(SURFACE_MU["ice"], [q.mu for q in veh.longitudinal.stiffness_map],
                      [q.K for q in veh.longitudinal.stiffness_map])
    assert intercept > 2.0 * k_map  # the mismatch the estimators meet (Table 2: 18 kN)


def test_packaged_brush_simulator_differs_from_the_default_only_in_the_tire():
    from dataclasses import replace

    from frictionlab.simulator.api import load_simulator_settings

    default, brush = load_simulator_settings(), load_simulator_settings("brush")
    assert default.truth.tire == "magic_formula" and brush.truth.tire == "brush"
    assert replace(brush, truth=replace(brush.truth, tire="magic_formula")) == default
