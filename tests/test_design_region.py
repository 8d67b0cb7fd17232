"""RS evaluation (design/region.py, Eq. 14), settings loading and the Q > 0 claim."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from frictionlab.config import ConfigError, load_dataclass, load_vehicle, resolve_config
from frictionlab.design.observer import build_observer
from frictionlab.design.region import (
    RegionEvaluator,
    q_positive_fraction,
    sample_margin_function,
)
from frictionlab.design.settings import AnnulusSettings, DesignSettings, GridSettings
from frictionlab.models.functions import parameter_vector

PAPER = np.array([52.4, 2.5e-9, 2.8e-6, 1.8e-8, 1.9e-4])


@pytest.fixture(scope="module")
def tiny():
    s = load_dataclass(resolve_config("default", "design"), DesignSettings)
    return dataclasses.replace(
        s, grid=GridSettings(n_alpha_f=5, n_alpha_r=5, n_mu=2, vx=(20.0,), delta=(0.0,)),
        annulus=AnnulusSettings(n_e1=5, n_e2=5))


def test_default_config_loads():
    s = load_dataclass(resolve_config("default", "design"), DesignSettings)
    assert (s.d_factor, s.eps1_factor, s.eps2_factor) == (0.01, 0.15, 0.5)
    assert (s.coordinates, s.decay, s.estimate_range) == ("normalised", "absolute", "model")
    lit = load_dataclass(resolve_config("paper_literal", "design"), DesignSettings)
    assert (lit.coordinates, lit.estimate_range) == ("physical", "positive")


@pytest.mark.parametrize("reading", [
    {"coordinates": "physical", "estimate_range": "positive"},
    {"decay": "relative", "placement": "boundary", "evaluation": "per_member"}])
def test_vectorised_margin_equals_loop_other_readings(tiny, reading):
    ann = dataclasses.replace(tiny.annulus, placement=reading.pop("placement", "box"))
    unc = dataclasses.replace(tiny.uncertainty,
                              evaluation=reading.pop("evaluation", "worst_case"))
    s = dataclasses.replace(tiny, annulus=ann, uncertainty=unc, **reading)
    veh = load_vehicle()
    p = parameter_vector(veh)
    obs = build_observer("plain")
    region = RegionEvaluator.build(obs, veh, s, s.grid, s.annulus, p)
    mm = region.member_margins(PAPER)
    one = sample_margin_function(obs, region.reading)
    for j in (3, 17):
        for q in range(region.members.shape[1]):
            vals = [float(one(region.points.z[:, j], region.points.u[:, j],
                              region.samples[:, k], p, PAPER, region.members[:, q],
                              region.c)[0])
                    for k in range(region.samples.shape[1])
                    if float(one(region.points.z[:, j], region.points.u[:, j],
                                 region.samples[:, k], p, PAPER, region.members[:, q],
                                 region.c)[1])]
            if vals:
                # tolerance: same arithmetic in another order, relative 1e-9
                assert mm[j, q] == pytest.approx(min(vals), rel=1e-9, abs=1e-9)


def test_bad_config_values_are_rejected(tmp_path):
    text = resolve_config("default", "design").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("eps1_factor: 0.15", "eps1_factor: -0.15"))
    with pytest.raises(ConfigError, match="eps1_factor"):
        load_dataclass(bad, DesignSettings)
    bad.write_text(text.replace("l1_form: plain", "l1_form: quotient"))
    with pytest.raises(ConfigError, match="l1_form"):
        load_dataclass(bad, DesignSettings)


def test_vectorised_margin_equals_per_sample_loop(tiny):
    veh = load_vehicle()
    p = parameter_vector(veh)
    obs = build_observer("plain")
    region = RegionEvaluator.build(obs, veh, tiny, tiny.grid, tiny.annulus, p)
    min_margin, _, n_valid = region.evaluate(PAPER)
    one = sample_margin_function(obs, region.reading)
    for j in (0, 7, 31, region.points.size - 1):
        vals = []
        for k in range(region.samples.shape[1]):
            for q in range(region.members.shape[1]):
                m, ok = one(region.points.z[:, j], region.points.u[:, j], region.samples[:, k],
                            p, PAPER, region.members[:, q], region.c)
                if float(ok):
                    vals.append(float(m))
        assert len(vals) == int(n_valid[j])
        if vals:
            # tolerance: same arithmetic in another order, relative 1e-9
            assert min_margin[j] == pytest.approx(min(vals), rel=1e-9, abs=1e-9)


def test_unit_gains_give_q_positive_on_most_of_the_grid(tiny):
    """Paper's claim below Eq. 16, per l1 reading (EQUATIONS.md: ~95 % / ~13 %)."""
    veh = load_vehicle()
    p = parameter_vector(veh)
    region = RegionEvaluator.build(build_observer("plain"), veh, tiny,
                                   GridSettings(n_alpha_f=20, n_alpha_r=20, n_mu=4, vx=(20.0,),
                                                delta=(0.0,)), tiny.annulus, p)
    fr = {f: q_positive_fraction(build_observer(f), region.points, p, np.ones(5))
          for f in ("plain", "ratio", "split", "product")}
    assert fr["plain"] > 0.85 and fr["ratio"] > 0.85 and fr["split"] > 0.85
    assert fr["product"] < 0.3


def test_activation_box_interpolates_the_50_percent_crossings():
    from frictionlab.design.pipeline import activation_box

    levels = np.linspace(0.0, 1.0, 11)
    prof = np.array([0.1, 0.3, 0.6, 0.8, 0.9, 0.7, 0.4, 0.2, 0.1, 0.0, 0.0])
    lo, hi = activation_box(levels, prof)
    # 0.5 is crossed between 0.1 (0.3) and 0.2 (0.6), and between 0.5 (0.7) and 0.6 (0.4)
    assert lo == pytest.approx(0.1 + 0.1 * 2 / 3) and hi == pytest.approx(0.5 + 0.1 * 2 / 3)
    assert np.isnan(activation_box(levels, np.zeros(11))[0])
