"""Plausibility cross-checks of :func:`frictionlab.ingest.load_measurements` (issue 14, item 5).

One test per row of the bad-input table of ``docs/log-format.md`` added for them:
isolated spikes and ``+-inf`` rejected and bridged (a channel wrong throughout stays an
error), vx in km/h below 100 km/h (through the wheel speeds and through ``ay = vx r``),
a wrong wheel radius and a wheel in rpm, sign flips and units of ``delta``, ``r`` and
``ay``, and dead (all-zero, stuck) channels -- each an error for a channel the use
requires and a warning otherwise.  The logs are synthetic and consistent (a 20 m/s
slalom on a 2.9 m, 0.335 m car), so each check has one thing to find.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from frictionlab.cli import main
from frictionlab.estimates import read_estimate
from frictionlab.ingest import (
    DataQualityWarning,
    load_measurements,
    refuse_implausible,
)
from frictionlab.io.validation import (
    SPIKE_MAX_FRACTION,
    check_stuck,
    check_wheel_speeds,
    check_yaw,
    spike_mask,
)
from frictionlab.logs import Log, LogError, write_log
from frictionlab.models.signals import METHOD_SENSORS

RADIUS = 0.335
"""Rolling radius of the synthetic car [m] (jaguar_s_type)."""
WHEELBASE = 2.9
"""Wheelbase of the synthetic car [m]."""
WHEELS = ("omega_fl", "omega_fr", "omega_rl", "omega_rr")
N = 2000
GAINS = "designed_jaguar_s_type"
REAL_LOG = (Path(__file__).resolve().parents[2] / "shared" / "data" / "stanford-20140222"
            / "log.csv")


def _columns(n: int = N, vx: float = 20.0, r_amp: float = 0.15) -> dict[str, np.ndarray]:
    """A 100 Hz slalom at constant speed: ay = vx r, delta = (L + K vx^2) r / vx, R = 0.335."""
    t = np.arange(n) * 0.01
    s = np.sin(2 * np.pi * 0.5 * t)
    r = r_amp * s
    return {"t": t, "vx": np.full(n, vx), "ax": 0.1 * np.sin(2 * np.pi * 1.3 * t),
            "ay": vx * r, "r": r, "delta": (WHEELBASE + 0.002 * vx**2) * r / vx,
            "tau_s": 5.0 * s, "tau_m": 10.0 * s,
            **{w: np.full(n, vx / RADIUS) for w in WHEELS}}


def _csv(tmp_path, cols, name="log.csv"):
    return write_log(Log.from_columns(cols), tmp_path / name)


def _load(path, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = load_measurements(path, **kwargs)
    return res, [str(w.message) for w in caught if issubclass(w.category, DataQualityWarning)]


def test_the_synthetic_log_passes_every_check(tmp_path):
    res, notes = _load(_csv(tmp_path, _columns()), require=("lateral", "longitudinal"),
                       wheel_radius=RADIUS, wheelbase=WHEELBASE)
    assert notes == [] and res.findings == ()


# ---- isolated spikes and +-inf


def test_spike_mask_rejects_single_jumps_only():
    v = np.full(1000, 20.0)
    v[[100, 500]] = [1e12, np.inf]
    assert np.flatnonzero(spike_mask("vx", v)).tolist() == [100, 500]
    run = v.copy()
    run[600:604] = 1e12  # four in a row: a stretch of wrong data, not a spike
    assert not spike_mask("vx", run).any()
    many = np.full(1000, 20.0)
    many[::50] = 1e12  # 2 % > SPIKE_MAX_FRACTION
    assert 20 / 1000 > SPIKE_MAX_FRACTION and not spike_mask("vx", many).any()
    drift = np.linspace(90.0, 101.0, 1000)  # crosses the bound: no jump out and back
    assert not spike_mask("vx", drift).any()


def test_isolated_spikes_and_inf_are_bridged_and_counted_in_one_warning(tmp_path):
    cols = _columns()
    clean = {k: v.copy() for k, v in cols.items()}
    cols["ay"][300] = 1e12
    cols["tau_s"][700] = 1e12
    cols["vx"][1100] = 1e12
    cols["omega_fl"][1500] = -1e12
    cols["r"][1800] = np.inf
    res, notes = _load(_csv(tmp_path, cols), require="lateral")
    assert len(notes) == 1, notes
    for part in ("outliers", "rejected 5", "ay 1 (row 300: 1e+12)", "omega_fl 1 (row 1500: "
                 "-1e+12)", "r 1 (row 1800: inf)"):
        assert part in notes[0]
    assert res.quality.bridged.sum() == 5 and not res.quality.hold.any()
    for col, i in (("ay", 300), ("tau_s", 700), ("vx", 1100), ("omega_fl", 1500), ("r", 1800)):
        # bridged like NaN: the mean of the neighbours (linear interpolation), to rounding
        expect = 0.5 * (clean[col][i - 1] + clean[col][i + 1])
        np.testing.assert_allclose(res.log[col][i], expect, rtol=1e-12, atol=1e-12,
                                   err_msg=col)
    assert {c.column: c.n_rejected for c in res.channels}["omega_fl"] == 1


@pytest.mark.parametrize(("col", "value", "match"), [
    ("vx", 3.6 * 30.0, "looks like km/h"),      # every sample: wrong throughout
    ("ay", np.inf, "infinite value"),
])
def test_a_channel_wrong_throughout_stays_an_error(tmp_path, col, value, match):
    cols = _columns()
    cols[col] = np.full(N, value)
    with pytest.raises(LogError, match=match) as info:
        _load(_csv(tmp_path, cols))
    assert info.value.column == col


def test_too_many_spikes_stay_an_error(tmp_path):
    cols = _columns()
    cols["ay"][::40] = 1e12  # 2.5 % of the samples
    with pytest.raises(LogError, match=r"up to 1e\+12") as info:
        _load(_csv(tmp_path, cols))
    assert info.value.column == "ay"


def test_the_spike_log_gives_a_finite_estimate(tmp_path, estimator_lib, capsys):
    cols = _columns()
    clean = _csv(tmp_path, cols, "clean.csv")
    cols["ay"][300] = 1e12
    cols["tau_s"][700] = 1e12
    cols["vx"][1100] = 1e12
    cols["omega_fl"][1500] = -1e12
    spiked = _csv(tmp_path, cols, "spiked.csv")
    for log, out in ((clean, "clean_est.csv"), (spiked, "spiked_est.csv")):
        assert main(["estimate", str(log), "--gains", GAINS, "--lib", str(estimator_lib),
                     "--out", str(tmp_path / out)]) == 0
    err = capsys.readouterr().err
    assert err.count("outliers: rejected 4") == 1
    a = read_estimate(tmp_path / "spiked_est.csv")
    b = read_estimate(tmp_path / "clean_est.csv")
    assert np.isfinite(a.mu_hat).mean() >= 0.99  # target of issue 14 (measured: 1.0)
    # four bridged samples barely move mu_hat (measured 0.0003 on daily_driving)
    np.testing.assert_allclose(a.mu_hat, b.mu_hat, rtol=0, atol=0.01)


# ---- vx in km/h below 100 km/h, wheel radius, a wheel in rpm


def test_vx_in_kmh_below_100_is_caught_by_the_wheel_speeds(tmp_path):
    cols = _columns(vx=20.0)
    cols["vx"] = cols["vx"] * 3.6  # 72 "m/s": inside the plausible range
    with pytest.raises(LogError, match=r"wheel speed x radius against vx.*vx looks like km/h")\
            as info:
        _load(_csv(tmp_path, cols), require="lateral")
    assert info.value.column == "vx" and "vx is 3.6 x omega" in str(info.value)


def test_vx_in_kmh_without_wheel_speeds_is_caught_by_ay_against_vx_r(tmp_path):
    cols = _columns()
    for w in WHEELS:
        del cols[w]
    cols["vx"] = cols["vx"] * 3.6
    with pytest.raises(LogError, match=r"ay against vx\*r.*vx looks like km/h \(a factor of "
                                       r"3\.6\)") as info:
        _load(_csv(tmp_path, cols), require="lateral")
    assert info.value.column == "vx"


def test_vx_in_kmh_is_a_warning_when_no_use_requires_it(tmp_path):
    cols = _columns()
    cols["vx"] = cols["vx"] * 3.6
    res, notes = _load(_csv(tmp_path, cols), require="any")
    assert [f.check for f in res.findings] == ["wheel speed x radius against vx",
                                               "ay against vx*r"]
    assert res.suspect_columns == ("vx",)
    assert all(n.split(": ", 1)[1].startswith("column 'vx': ") for n in notes)
    with pytest.raises(LogError, match="looks like km/h"):  # as estimate does it
        refuse_implausible(res, ("force",))


def test_a_wrong_wheel_radius_is_named(tmp_path):
    cols = _columns()
    for w in WHEELS:
        cols[w] = cols["vx"] / 0.43  # the tires are larger than the vehicle file says
    res, notes = _load(_csv(tmp_path, cols), require="lateral", wheel_radius=RADIUS)
    assert [f.columns for f in res.findings] == [WHEELS]
    assert "wheel_radius (0.335 m) is wrong" in notes[0] and "R = 0.43 m" in notes[0]
    with pytest.raises(LogError, match="wheel_radius") as info:  # the wheels are needed
        _load(_csv(tmp_path, cols), require="longitudinal", wheel_radius=RADIUS)
    assert info.value.column == "omega_fl"
    # without the vehicle's radius, 0.43 m is a plausible one
    _, notes = _load(_csv(tmp_path, cols), require="lateral")
    assert notes == []


def test_one_wheel_in_rpm_is_named(tmp_path):
    cols = _columns()
    cols["omega_rr"] = cols["omega_rr"] * 30 / np.pi  # 570 "rad/s": inside the range
    res, notes = _load(_csv(tmp_path, cols), require="lateral")
    assert [f.columns for f in res.findings] == [("omega_rr",)]
    assert "omega_rr looks like rpm" in notes[0]
    with pytest.raises(LogError, match="omega_rr looks like rpm"):
        _load(_csv(tmp_path, cols), require="longitudinal")


def test_a_driven_wheel_spinning_for_most_of_the_log_is_not_odd():
    cols = _columns()
    cols["omega_rl"] = cols["omega_rl"] * 1.4  # 40 % slip throughout
    cols["omega_rr"] = cols["omega_rr"] * 1.4
    assert check_wheel_speeds(cols) == []


# ---- delta against r and ay: signs and units


@pytest.mark.parametrize(("col", "check"), [("delta", "delta against r/vx"),
                                            ("r", "ay and delta against r"),
                                            ("ay", "ay against vx*r")])
def test_a_sign_flip_is_blamed_on_the_right_channel(tmp_path, col, check):
    cols = _columns()
    cols[col] = -cols[col]
    with pytest.raises(LogError, match=f"{col} looks sign-flipped") as info:
        _load(_csv(tmp_path, cols), require="lateral")
    assert info.value.column == col and check in str(info.value)


@pytest.mark.parametrize(("col", "factor", "why", "r_amp"), [
    ("ay", 1 / 9.80665, "ay looks like g", 0.15),
    ("r", 180 / np.pi, "r looks like deg/s", 0.05),  # 2.9 "rad/s": inside |r| <= 3
    ("delta", 15.0, "a steering-wheel angle", 0.15),  # 0.42 "rad": inside |delta| <= 1
])
def test_a_unit_error_inside_the_range_is_named(col, factor, why, r_amp):
    cols = _columns(vx=30.0 if col == "r" else 20.0, r_amp=r_amp)
    cols[col] = cols[col] * factor
    findings = check_yaw(cols, WHEELBASE)
    assert [f.columns for f in findings] == [(col,)] and why in findings[0].problem


def test_without_turning_nothing_is_judged():
    cols = _columns(r_amp=0.0)
    cols["delta"] = -cols["delta"] + 0.001
    assert check_yaw(cols) == []


# ---- stuck / constant / all-zero channels


def test_an_all_zero_tau_s_is_an_error_for_lateral_estimation(tmp_path):
    cols = _columns()
    cols["tau_s"] = np.zeros(N)
    with pytest.raises(LogError, match=r"stuck channel: all zero .* while delta moves") as info:
        _load(_csv(tmp_path, cols), require="lateral")
    assert info.value.column == "tau_s"
    # a method that only uses it when present (and inspect): a warning naming it
    res, notes = _load(_csv(tmp_path, cols), require="integrated")
    assert res.suspect_columns == ("tau_s",) and "column 'tau_s': stuck channel" in notes[0]


def test_an_all_zero_tau_m_is_only_a_warning(tmp_path):
    cols = _columns()
    cols["tau_m"] = np.zeros(N)  # a car without steering assist
    res, notes = _load(_csv(tmp_path, cols), require="lateral")
    assert [f.columns for f in res.findings] == [("tau_m",)] and not res.findings[0].fatal
    assert "without steering assist 0 is right" in notes[0]


def test_a_channel_stuck_for_most_of_the_log_is_dead(tmp_path):
    cols = _columns()
    cols["delta"][400:] = cols["delta"][400]  # frozen after 4 s of 20 s
    with pytest.raises(LogError, match=r"constant at .* for 15.99 s of the log's 19.99 s "
                                       r"\(t = 4.0-19.99 s\) while r/vx moves") as info:
        _load(_csv(tmp_path, cols), require="lateral")
    assert info.value.column == "delta"


def test_constant_channels_of_a_steady_log_pass():
    n = 500
    cols = {"t": np.arange(n) * 0.01, "vx": np.full(n, 20.0), "ax": np.zeros(n),
            "ay": np.zeros(n), "r": np.zeros(n), "delta": np.zeros(n),
            "tau_s": np.zeros(n), "tau_m": np.zeros(n)}
    longest = {c: (0.0, 4.99, 0.0) for c in cols if c != "t"}
    assert check_stuck(cols, longest) == []


def test_a_short_stuck_run_stays_a_warning(tmp_path):
    cols = _columns()
    cols["ay"][500:700] = cols["ay"][500]  # 2 s of 20 s
    res, notes = _load(_csv(tmp_path, cols), require="lateral")
    assert res.findings == () and any("a stuck sensor?" in n for n in notes)


# ---- the sensor table: require takes a method, the docs render it


@pytest.mark.parametrize("method", list(METHOD_SENSORS))
def test_require_takes_an_estimation_method(tmp_path, method):
    cols = _columns()
    missing = METHOD_SENSORS[method].required[-1]
    del cols[missing]
    with pytest.raises(LogError, match=rf"'{missing}' \(needed for {method}\)"):
        _load(_csv(tmp_path, cols), require=method)


def test_the_docs_render_the_sensor_table():
    text = (Path(__file__).resolve().parents[1] / "docs" / "log-format.md").read_text()
    for method, needs in METHOD_SENSORS.items():
        groups: dict[str, list[str]] = {}
        for col, adds in needs.optional.items():
            groups.setdefault(adds, []).append(col)
        optional = "; ".join(f"{', '.join(f'`{c}`' for c in cols)}: {adds}"
                             for adds, cols in groups.items()) or "—"
        row = f"| {method} | {', '.join(f'`{c}`' for c in needs.required)} | {optional} |"
        assert row in text.splitlines(), row


# ---- real data


@pytest.mark.skipif(not REAL_LOG.is_file(), reason=f"the shared real log {REAL_LOG} is absent")
def test_the_real_track_log_passes_every_check():
    res, notes = _load(REAL_LOG, channel_map="stanford_20140222", require="force",
                       wheelbase=2.4)
    assert res.findings == () and notes == []


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["lateral_excitation", "steering_transient"])
def test_fast_transients_are_not_mistaken_for_a_unit_error(scenario):
    # ay lags and shrinks against vx r in these simulated maneuvers (Brush truth): the
    # median of ay / (vx r) was 0.37 and 0.32 there and refused vx as mph / km/h
    from identification_support import truth_log

    lg = truth_log(scenario)
    cols = {c: np.asarray(lg[c], float) for c in ("vx", "ay", "r", "delta")}
    assert check_yaw(cols, WHEELBASE) == []
    # the same log with vx in km/h is still refused (the amplitude ratio scales exactly:
    # 0.47 / 3.6 = 0.13), though in a transient that size is nearer g in ay (0.10) than
    # km/h; the wheel-speed check names vx whenever the log has wheel speeds
    cols["vx"] = cols["vx"] * 3.6
    found = check_yaw(cols, WHEELBASE)
    assert found and found[0].check == "ay against vx*r"


def test_the_min_max_shortcut_agrees_with_the_sample_checks():
    # plausible_everywhere lets clean columns skip the per-sample masks: it must be True
    # exactly when no sample is infinite, NaN or out of range (then no spike, no range error)
    from frictionlab.io.validation import check_range, plausible_everywhere
    from frictionlab.models.signals import channel

    rng = np.random.default_rng(4)
    for name in ("ay", "vx", "tau_s", "omega_rl", "delta"):
        ch = channel(name)
        lo, hi = ch.plausible_min, ch.plausible_max
        clean = rng.uniform(max(lo, -50.0), min(hi, 50.0), 500)
        assert plausible_everywhere(name, clean)
        assert not spike_mask(name, clean).any()
        for bad in (np.inf, -np.inf, np.nan, hi + (hi - lo), lo - (hi - lo), hi + 1.0):
            v = clean.copy()
            v[250] = bad
            assert not plausible_everywhere(name, v), (name, bad)
            # the sample path still finds what is there: NaN is missing (bridged
            # elsewhere), anything else is a spike or, when it is not one (no jump out
            # and back by half the span), a range error
            if np.isnan(bad):
                assert not spike_mask(name, v).any()
                continue
            if not spike_mask(name, v)[250]:
                with pytest.raises(LogError, match=f"{name}.* up to|{name}.* down to"):
                    check_range(name, v)
