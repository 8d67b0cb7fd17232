"""Robust stability region RS(d, eps1, eps2) of Eq. 14: grid, samples, indicator, surrogate.

Everything is vectorised: one SX Function evaluates every error sample and every
uncertainty member of one operating point and reduces them; it is mapped over the
points with :meth:`casadi.Function.map` (no Python loop over points).

Per point ``(z, u)``, error sample ``e`` and plant member ``s`` the *normalised
Lyapunov margin* is ``m = -(V_dot + d) / (e'Pe)`` [1/s]: the point is in RS iff
``m >= 0`` for every admissible sample and member (Eq. 14).  The smooth surrogate of
the indicator is ``sigmoid(softmin(m) / T)`` (``T`` the temperature [1/s], softmin a
log-sum-exp over samples and members); its mean over the grid is maximised.

Admissible errors: ``e`` on a uniform grid of the box ``|e1| <= alpha_f,sl(mu_max)``,
``|e2| <= mu_max`` (paper, Sec. 2.2.2) with ``eps1^2 < e'Pe < eps2^2`` (Eq. 14) and
``mu_hat = mu - e2 >= mu_hat_min`` (an estimate at or below zero
friction is not a state the observer model is defined for).  A point without an
admissible sample counts as inside RS (vacuously).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from frictionlab.design.observer import ObserverFunctions
from frictionlab.design.settings import (
    AnnulusSettings,
    DesignSettings,
    GridSettings,
    UncertaintySettings,
)
from frictionlab.models.parameters import VehicleParameters

RADIUS_INSET = 1e-3
"""Relative inset of the extreme radii so that samples are strictly inside D(eps1, eps2)."""

INVALID_MARGIN = 1e30
"""Margin given to inadmissible samples (ignored by the min)."""

MARGIN_CLIP = 20.0
"""Margins are clipped smoothly to (-20, 20) 1/s, ``20 tanh(m / 20)``, in the surrogate."""

SOFTMIN_WIDTH = 0.25
"""Width [1/s] of the log-sum-exp soft-min over samples and members (surrogate only)."""

MAP_THREADS = 2
"""Worker threads of the mapped point Function."""


@dataclass(frozen=True)
class GridPoints:
    """Operating points of an RS grid (column ``j`` is one point).

    Attributes
    ----------
    z : ndarray, shape (2, N)
        ``(alpha_f [rad], mu [-])``.
    u : ndarray, shape (4, N)
        ``(vx [m/s], r [rad/s], delta [rad], delta_dot [rad/s])``.
    alpha_f_bar, alpha_r_bar : ndarray, shape (N,)
        Normalised slip angles of Eq. 23 [-].
    alpha_r : ndarray, shape (N,)
        Rear slip angle [rad].
    shape : tuple of int
        Axis lengths ``(n_delta_dot, n_delta, n_vx, n_mu, n_alpha_r, n_alpha_f)``;
        ``reshape(shape)`` of any per-point array gives that nested layout.
    """

    z: np.ndarray
    u: np.ndarray
    alpha_f_bar: np.ndarray
    alpha_r_bar: np.ndarray
    alpha_r: np.ndarray
    shape: tuple[int, ...]

    @property
    def size(self) -> int:
        """Number of points."""
        return int(self.z.shape[1])


def saturation_angle(mu, Fz, cp, l):  # noqa: E741
    """``atan(3 mu Fz / (2 cp l^2))`` [rad] (Eq. 23), NumPy."""
    return np.arctan(3.0 * np.asarray(mu) * Fz / (2.0 * cp * l**2))


def make_grid(grid: GridSettings, veh: VehicleParameters, mu_max: float) -> GridPoints:
    """Build the operating-point grid of :class:`GridSettings` (paper's Fig. 7 axes).

    ``alpha_f = abar_f alpha_f,sl(mu)``, ``alpha_r = abar_r alpha_r,sl(mu)`` and
    ``r = (alpha_f - alpha_r + delta) vx / (a + b)`` (below Eq. 19).
    """
    abf = np.linspace(-1.0, 1.0, grid.n_alpha_f)
    abr = np.linspace(-1.0, 1.0, grid.n_alpha_r)
    mus = mu_max * np.arange(1, grid.n_mu + 1) / grid.n_mu
    dd, de, vx, mu, ar, af = np.meshgrid(np.asarray(grid.delta_dot), np.asarray(grid.delta),
                                         np.asarray(grid.vx), mus, abr, abf, indexing="ij")
    shape = af.shape
    af, ar, mu, vx, de, dd = (a.ravel() for a in (af, ar, mu, vx, de, dd))
    cp, ll = veh.tire.cp, veh.tire.l
    alpha_f = af * saturation_angle(mu, veh.Fz_front, cp, ll)
    alpha_r = ar * saturation_angle(mu, veh.Fz_rear, cp, ll)
    r = (alpha_f - alpha_r + de) * vx / veh.wheelbase
    return GridPoints(z=np.vstack([alpha_f, mu]), u=np.vstack([vx, r, de, dd]),
                      alpha_f_bar=af, alpha_r_bar=ar, alpha_r=alpha_r, shape=shape)


def annulus_samples(ann: AnnulusSettings) -> np.ndarray:
    """Error samples of D(eps1, eps2), shape (2, K); meaning depends on ``placement``.

    ``box``: ``(e1 / alpha_f,sl(mu_max), e2 / mu_max)`` on the box; which of them lie
    in ``D(eps1, eps2)`` depends on ``P`` and is decided inside :func:`point_function`.
    ``boundary``: ``(angle [rad], radius / eps_max)`` on the two ellipses
    ``e'Pe = eps1^2, eps2^2`` (radii inset by :data:`RADIUS_INSET`; the radius factors
    are filled in by :func:`point_function` from the constants).
    """
    if ann.placement == "box":
        a, b = np.meshgrid(np.linspace(-1.0, 1.0, ann.n_e1), np.linspace(-1.0, 1.0, ann.n_e2),
                           indexing="ij")
        return np.vstack([a.ravel(), b.ravel()])
    n_ang = max(4, (ann.n_e1 * ann.n_e2) // 2)
    th = np.linspace(0.0, 2.0 * np.pi, n_ang, endpoint=False)
    # second row: 0 = inner ellipse, 1 = outer ellipse
    return np.vstack([np.concatenate([th, th]),
                      np.concatenate([np.zeros(n_ang), np.ones(n_ang)])])


@dataclass(frozen=True)
class Reading:
    """Build-time choices of the RS test (Eq. 14); see :class:`DesignSettings`.

    Attributes
    ----------
    coordinates : ``normalised`` or ``physical`` (error coordinates of V)
    decay : ``absolute``, ``relative`` or ``inner`` (reading of d)
    placement : ``box`` or ``boundary`` (error samples)
    evaluation : ``worst_case`` or ``per_member`` (uncertainty set)
    estimate_range : ``positive`` or ``model`` (admissible estimates, :func:`_admissible`)
    """

    coordinates: str = "normalised"
    decay: str = "absolute"
    placement: str = "box"
    evaluation: str = "worst_case"
    estimate_range: str = "positive"

    @classmethod
    def of(cls, settings: DesignSettings, annulus: AnnulusSettings) -> Reading:
        """The reading of ``settings`` with the sample placement of ``annulus``."""
        return cls(coordinates=settings.coordinates, decay=settings.decay,
                   placement=annulus.placement, evaluation=settings.uncertainty.evaluation,
                   estimate_range=settings.estimate_range)


def uncertainty_members(unc: UncertaintySettings) -> np.ndarray:
    """Plant members ``s = (cp_scale, mu_scale, mass_scale)``, shape (3, M); column 0 nominal.

    ``bounds``: nominal, and the lower / upper bound tire curves (Fig. 6) each with both
    ends of the mass band; ``corners``: nominal and all 8 corners.  Duplicates (bands of
    zero width) are removed.
    """
    members = [(1.0, 1.0, 1.0)]
    if unc.members == "bounds":
        for (c, m), ms in itertools.product(
                ((unc.cp_scale[0], unc.mu_scale[0]), (unc.cp_scale[1], unc.mu_scale[1])),
                unc.mass_scale):
            members.append((c, m, ms))
    else:
        members.extend(itertools.product(unc.cp_scale, unc.mu_scale, unc.mass_scale))
    unique: list[tuple[float, float, float]] = []
    for mem in members:
        if mem not in unique:
            unique.append(tuple(float(v) for v in mem))
    return np.array(unique, dtype=float).T


def design_constants(settings: DesignSettings, veh: VehicleParameters,
                     annulus: AnnulusSettings) -> np.ndarray:
    """Constants ``c`` of the RS test (Eq. 14; paper Sec. 2.2.2).

    ``c = (d_factor, mu_max, alpha_f,sl(mu_max) [rad], mu_hat_min, eps1_factor,
    eps2_factor, band)``.
    """
    a_sl = float(saturation_angle(settings.mu_max, veh.Fz_front, veh.tire.cp, veh.tire.l))
    return np.array([settings.d_factor, settings.mu_max, a_sl, settings.mu_hat_min,
                     settings.eps1_factor, settings.eps2_factor, annulus.band])


N_CONST = 7
"""Length of the constants vector of :func:`design_constants`."""

EDGE_SHIFT = 4.0
"""Outward shift (in bands) of the soft annulus edges: weight 0.98 at the hard edge."""

BOX_BAND = 0.02
"""Width of the smooth error-box edges (boundary placement), in units of e / e_max."""


def _error_geometry(w, g, c, reading: Reading):
    """Error ``(e1 [rad], e2 [-])``, V, eps1^2, hard membership of D and soft weight.

    ``V = e'Pe`` in the coordinates of ``reading``: ``physical`` ``p1 e1^2 + e2^2``,
    ``normalised`` ``p1 (e1/alpha_f,sl)^2 + (e2/mu_max)^2``; ``eps_max^2 = e_max'P e_max``
    in the same coordinates.
    """
    p1 = g[0]
    mu_max, a_sl = c[1], c[2]
    f1, f2, band = c[4], c[5], c[6]
    if reading.coordinates == "normalised":
        s1, s2 = a_sl, mu_max           # e = diag(s) e~
    else:
        s1, s2 = 1.0, 1.0
    eps_max2 = p1 * (a_sl / s1) ** 2 + (mu_max / s2) ** 2
    if reading.placement == "box":
        e1, e2 = w[0, :] * a_sl, w[1, :] * mu_max
        epe = p1 * (e1 / s1) ** 2 + (e2 / s2) ** 2
        q = epe / eps_max2
        in_d = ca.logic_and(q > f1**2, q < f2**2)
        # shifted by EDGE_SHIFT bands outwards: a sample just inside D counts fully (the
        # surrogate errs on the conservative side of the hard indicator)
        soft_w = (_sigmoid((q - f1**2) / band + EDGE_SHIFT)
                  * _sigmoid((f2**2 - q) / band + EDGE_SHIFT))
    else:
        th, outer = w[0, :], w[1, :]
        f = (1.0 - outer) * f1 * (1.0 + RADIUS_INSET) + outer * f2 * (1.0 - RADIUS_INSET)
        rad = f * ca.sqrt(eps_max2)
        e1 = s1 * rad * ca.cos(th) / ca.sqrt(p1)
        e2 = s2 * rad * ca.sin(th)
        epe = rad**2
        b1, b2 = ca.fabs(e1) / a_sl, ca.fabs(e2) / mu_max
        in_d = ca.logic_and(b1 <= 1.0, b2 <= 1.0)
        soft_w = _sigmoid((1.0 - b1) / BOX_BAND) * _sigmoid((1.0 - b2) / BOX_BAND)
    return e1, e2, epe, f1**2 * eps_max2, in_d, soft_w, (s1, s2)


def _admissible(z, e1, e2, c, reading: Reading):
    """Whether the estimate ``z_hat = z - e`` is one the RS test admits.

    ``positive``: ``mu_hat >= mu_hat_min``; ``model``: also ``mu_hat <= mu_max`` and
    ``|alpha_f_hat| <= alpha_f,sl(mu_hat)`` (the estimate in the range the paper
    considers for the state, Sec. 2.2.2); ``tan alpha_sl`` is linear in mu (Eq. 23).
    """
    mu_hat = z[1] - e2
    ok = mu_hat >= c[3]
    if reading.estimate_range == "model":
        a_sl_hat = ca.atan(mu_hat * ca.tan(c[2]) / c[1])
        ok = ca.logic_and(ok, ca.logic_and(mu_hat <= c[1] * (1.0 + 1e-9),
                                           ca.fabs(z[0] - e1) <= a_sl_hat))
    return ok


def _decay_term(reading: Reading, d, epe, eps1_sq):
    """Right-hand side magnitude of Eq. 14: ``V_dot <= -term``."""
    if reading.decay == "absolute":
        return d
    if reading.decay == "relative":
        return d * epe
    return d * eps1_sq


def _sigmoid(x):
    return 0.5 * (1.0 + ca.tanh(0.5 * x))


def sample_margin_function(obs: ObserverFunctions,
                           reading: Reading | None = None) -> ca.Function:
    """``(z, u, w[2], p, g, s, c) -> (margin [1/s], valid)`` for one sample (Eq. 14).

    ``w`` a column of :func:`annulus_samples`, ``c`` from :func:`design_constants`;
    ``margin = -(V_dot + term)/V``, ``term = d``, ``d V`` or ``d eps1^2`` (``decay``),
    ``d = d_factor ||P||_2``; ``valid`` iff the error is in ``D(eps1, eps2)`` (and the
    error box) and ``mu_hat >= mu_hat_min``.  Reference (unfactorised) form of
    :func:`point_function`.
    """
    reading = reading or Reading()
    z, u, w = ca.SX.sym("z", 2), ca.SX.sym("u", 4), ca.SX.sym("w", 2)
    p = ca.SX.sym("p", obs.plant.size1_in(2))
    g, s, c = ca.SX.sym("g", 5), ca.SX.sym("s", 3), ca.SX.sym("c", N_CONST)
    e1, e2, epe, eps1_sq, in_d, _, (s1, s2) = _error_geometry(w, g, c, reading)
    valid = ca.logic_and(in_d, _admissible(z, e1, e2, c, reading))
    e_dot, _, _ = obs.error_dynamics(z, ca.vertcat(e1, e2), u, p, g, s)
    v_dot = 2.0 * (g[0] * e1 * e_dot[0] / s1**2 + e2 * e_dot[1] / s2**2)
    d = c[0] * ca.fmax(g[0], 1.0)
    margin = -(v_dot + _decay_term(reading, d, epe, eps1_sq)) / epe
    return ca.Function("rs_sample_margin", [z, u, w, p, g, s, c], [margin, valid],
                       ["z", "u", "w", "p", "g", "s", "c"], ["margin", "valid"])


def point_function(obs: ObserverFunctions, samples: np.ndarray,
                   members: np.ndarray, reading: Reading | None = None) -> ca.Function:
    """``(z, u, p, g, c, T) -> (min_margin, soft, n_valid, member_min)`` for one point.

    Reduces every error sample (``samples``, 2 x K) and plant member (``members``, 3 x M)
    of :func:`sample_margin_function` (same values, factorised: the observer side
    ``F(z_hat), H(z_hat), L(z_hat)`` is evaluated once per sample and the true plant
    once per member, then combined as K x M matrices): ``min_margin`` [1/s] over the
    admissible ones (:data:`INVALID_MARGIN` if none), ``member_min`` (1 x M) the same
    per member, the smooth indicator ``soft`` in (0, 1) and the count of admissible
    sample-member pairs.  ``soft = sigmoid(softmin(m) / T)``, the soft-min a log-sum-exp
    of width :data:`SOFTMIN_WIDTH` over the clipped margins of samples x members
    (``worst_case``) or over the samples of each member, the logistics then averaged
    over the members (``per_member``); each sample is weighted by a logistic of its
    distance to the edges of D (smooth in ``p1``).
    """
    reading = reading or Reading()
    z, u = ca.SX.sym("z", 2), ca.SX.sym("u", 4)
    p = ca.SX.sym("p", obs.plant.size1_in(2))
    g, c, temp = ca.SX.sym("g", 5), ca.SX.sym("c", N_CONST), ca.SX.sym("T")
    n_s, n_m = samples.shape[1], members.shape[1]
    p1 = g[0]
    e1, e2, epe, eps1_sq, in_d, soft_w, (s1, s2) = _error_geometry(ca.DM(samples), g, c,
                                                                    reading)
    admissible = _admissible(z, e1, e2, c, reading)               # 1 x K
    valid = ca.logic_and(in_d, admissible)
    z_hat = ca.repmat(z, 1, n_s) - ca.vertcat(e1, e2)             # 2 x K
    plant_k = obs.plant.map(n_s)
    gain_k = obs.gain.map(n_s)
    f_hat, h_hat = plant_k(z_hat, u, p)                            # 2 x K, 2 x K
    l_hat = gain_k(z_hat, u, p, g)                                 # 2 x 2K
    l11, l12 = l_hat[0, 0::2], l_hat[0, 1::2]
    l21, l22 = l_hat[1, 0::2], l_hat[1, 1::2]
    f_t, y_t = obs.true_plant.map(n_m)(z, u, p, ca.DM(members))    # 2 x M, 2 x M

    def col(v):  # 1 x K -> K x M
        return ca.repmat(v.T, 1, n_m)

    def row(v):  # 1 x M -> K x M
        return ca.repmat(v, n_s, 1)

    dy1 = row(y_t[0, :]) - col(h_hat[0, :])
    dy2 = row(y_t[1, :]) - col(h_hat[1, :])
    ed1 = row(f_t[0, :]) - col(f_hat[0, :]) - col(l11) * dy1 - col(l12) * dy2
    ed2 = -col(l21) * dy1 - col(l22) * dy2
    v_dot = 2.0 * (p1 * col(e1 / s1**2) * ed1 + col(e2 / s2**2) * ed2)
    d = c[0] * ca.fmax(p1, 1.0)
    margin = -(v_dot + col(_decay_term(reading, d, epe, eps1_sq) * ca.DM.ones(1, n_s)))
    margin = margin / col(epe)                                     # K x M
    ok = col(valid)
    masked = ca.if_else(ok, margin, INVALID_MARGIN)
    member_min = ca.horzcat(*[ca.mmin(masked[:, j]) for j in range(n_m)])
    min_margin = ca.mmin(member_min)
    # Smooth surrogate: clipped margins, weighted soft-min (log-sum-exp, shift-invariant),
    # then a logistic of temperature T.
    # A sample's soft membership w of D blends its margin towards the clip value
    # (w mt + (1 - w) clip): outside D it cannot be the minimum (a multiplicative weight
    # in front of the exponential would let tiny weights dominate the log-sum-exp).
    mt = MARGIN_CLIP * ca.tanh(margin / MARGIN_CLIP)
    weight = col(soft_w * admissible)
    mt = ca.if_else(col(admissible), weight * mt + (1.0 - weight) * MARGIN_CLIP, MARGIN_CLIP)

    def soft_of(mt_part):
        m0 = ca.mmin(mt_part)
        total = ca.sum1(ca.sum2(ca.exp(-(mt_part - m0) / SOFTMIN_WIDTH)))
        return _sigmoid((m0 - SOFTMIN_WIDTH * ca.log(total)) / temp)

    if reading.evaluation == "worst_case":
        soft = soft_of(mt)
    else:
        soft = sum(soft_of(mt[:, j]) for j in range(n_m)) / n_m
    return ca.Function("rs_point", [z, u, p, g, c, temp],
                       [min_margin, soft, ca.sum1(ca.sum2(ok)), member_min],
                       ["z", "u", "p", "g", "c", "T"],
                       ["min_margin", "soft", "n_valid", "member_min"])


@dataclass(frozen=True)
class RegionEvaluator:
    """Vectorised RS evaluation of one grid, sample set and uncertainty set.

    Use :meth:`build`; then :meth:`indicator` (exact, Eq. 14) or :meth:`symbolic_surrogate`.
    """

    points: GridPoints
    samples: np.ndarray
    members: np.ndarray
    p: np.ndarray
    c: np.ndarray
    point_map: ca.Function
    reading: Reading
    weights: np.ndarray

    @classmethod
    def build(cls, obs: ObserverFunctions, veh: VehicleParameters, settings: DesignSettings,
              grid: GridSettings, annulus: AnnulusSettings, p: np.ndarray) -> RegionEvaluator:
        """Assemble grid, samples, members and the mapped point Function."""
        points = make_grid(grid, veh, settings.mu_max)
        samples = annulus_samples(annulus)
        members = uncertainty_members(settings.uncertainty)
        reading = Reading.of(settings, annulus)
        fn = point_function(obs, samples, members, reading)
        point_map = fn.map(points.size, "thread", MAP_THREADS)
        weights = np.ones(points.size)
        if grid.exclude_zero_slip:
            weights[np.abs(points.alpha_f_bar) < 1e-12] = 0.0
        return cls(points=points, samples=samples, members=members, p=np.asarray(p, float),
                   c=design_constants(settings, veh, annulus), point_map=point_map,
                   reading=reading, weights=weights / weights.sum())

    @property
    def n_evaluations(self) -> int:
        """points x error samples x members."""
        return self.points.size * self.samples.shape[1] * self.members.shape[1]

    def evaluate(self, gains: np.ndarray, temperature: float = 1.0):
        """``(min_margin [1/s], soft, n_valid)`` per point, each shape (N,)."""
        out = self.point_map(self.points.z, self.points.u, self.p, np.asarray(gains, float),
                             self.c, temperature)
        return tuple(np.asarray(o).ravel() for o in out[:3])

    def member_margins(self, gains: np.ndarray) -> np.ndarray:
        """Smallest admissible margin [1/s] per point and member, shape (N, M)."""
        out = self.point_map(self.points.z, self.points.u, self.p, np.asarray(gains, float),
                             self.c, 1.0)
        return np.asarray(out[3]).reshape(self.points.size, self.members.shape[1])

    def indicator(self, gains: np.ndarray) -> np.ndarray:
        """Exact RS membership (Eq. 14) per point, array (N,) of values in [0, 1].

        ``worst_case``: 1 iff the smallest admissible margin over samples and members
        is ``>= 0`` (no tolerance: the margin already contains the rate ``d``);
        ``per_member``: the share of members whose smallest margin is ``>= 0``.
        NaN margins count as outside.
        """
        mm = np.nan_to_num(self.member_margins(gains), nan=-np.inf) >= 0.0
        if self.reading.evaluation == "worst_case":
            return mm.all(axis=1).astype(float)
        return mm.mean(axis=1)

    def fraction(self, gains: np.ndarray) -> float:
        """RS size / grid size (Eq. 15, uniform grid measure; zero-slip line optional)."""
        return float(np.dot(self.weights, self.indicator(gains)))

    def symbolic_surrogate(self, gains_sym: ca.MX, temperature: float) -> ca.MX:
        """Weighted mean smooth indicator over the grid as an MX expression of the gains."""
        _, soft, _, _ = self.point_map(self.points.z, self.points.u, self.p, gains_sym,
                                       self.c, temperature)
        return ca.mtimes(soft, ca.DM(self.weights))


def q_positive_fraction(obs: ObserverFunctions, points: GridPoints, p: np.ndarray,
                        gains: np.ndarray, rel_tol: float = 1e-9) -> float:
    """Fraction of the points where ``Q(z, u) > 0`` (Eq. 10) at ``z_hat = z``.

    ``Q`` is 2 x 2 symmetric; positive definite iff its smallest eigenvalue
    ``tr/2 - sqrt((q11 - q22)^2/4 + q12^2)`` exceeds ``rel_tol * max|Q_ij|``.
    """
    qmap = obs.lyapunov_q.map(points.size, "thread", MAP_THREADS)
    q = np.asarray(qmap(points.z, points.u, p, np.asarray(gains, float)))
    q = q.reshape(2, points.size, 2)  # horzcat of 2x2 blocks: column 2j+k is Q_j[:, k]
    q11, q12, q22 = q[0, :, 0], q[0, :, 1], q[1, :, 1]
    lam_min = 0.5 * (q11 + q22) - np.sqrt(0.25 * (q11 - q22) ** 2 + q12**2)
    scale = np.maximum.reduce([np.abs(q11), np.abs(q12), np.abs(q22)])
    ok = np.isfinite(lam_min) & (lam_min > rel_tol * scale)
    return float(np.mean(ok))


_POLE_CACHE: dict = {}
"""The mapped ``A - LC`` Function of the last ``fastest_pole`` call (one grid at a time)."""


def fastest_pole(obs: ObserverFunctions, points: GridPoints, p: np.ndarray,
                 gains: np.ndarray) -> float:
    """Largest ``|eigenvalue|`` [1/s] of ``A - LC`` (Eq. 9) over the grid, at ``z_hat = z``.

    Closed form for 2 x 2: ``tr/2 +- sqrt(tr^2/4 - det)``; NaN entries count as inf.
    """
    key = (id(obs), points.size, len(p))
    fn = _POLE_CACHE.get(key)
    if fn is None:
        z, u = ca.SX.sym("z", 2), ca.SX.sym("u", 4)
        pp, g = ca.SX.sym("p", len(p)), ca.SX.sym("g", 5)
        a_m, c_m = obs.jacobians(z, u, pp)
        m = a_m - obs.gain(z, u, pp, g) @ c_m
        fn = ca.Function("a_minus_lc", [z, u, pp, g], [ca.vec(m)]).map(
            points.size, "thread", MAP_THREADS)
        _POLE_CACHE.clear()
        _POLE_CACHE[key] = fn
    vals = np.asarray(fn(points.z, points.u, p, np.asarray(gains, float)))
    m11, m21, m12, m22 = vals
    tr, det = m11 + m22, m11 * m22 - m12 * m21
    disc = (0.25 * tr**2 - det).astype(complex)
    lam = np.maximum(np.abs(0.5 * tr + np.sqrt(disc)), np.abs(0.5 * tr - np.sqrt(disc)))
    lam = np.where(np.isfinite(lam), lam, np.inf)
    return float(np.max(lam))
