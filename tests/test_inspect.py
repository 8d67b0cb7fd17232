"""``frictionlab inspect``: channels, rates, ranges, what can run, problems."""

from __future__ import annotations

import numpy as np

from frictionlab.cli import main
from frictionlab.logs import Log, write_log


def _columns(wheels=True):
    n = 500
    t = np.arange(n) * 0.01
    s = np.sin(t)
    cols = {"t": t, "vx": np.full(n, 20.0), "ax": np.zeros(n), "ay": 2 * s, "r": 0.1 * s,
            "delta": 0.02 * s, "tau_s": s, "tau_m": 2 * s}
    if wheels:
        cols.update({w: np.full(n, 60.0) for w in ("omega_fl", "omega_fr", "omega_rl",
                                                    "omega_rr")})
    return cols


def _log(tmp_path, wheels=True, gap=False):
    cols = _columns(wheels)
    if gap:
        cols["ay"] = cols["ay"].copy()
        cols["ay"][100:300] = np.nan
    return write_log(Log.from_columns(cols), tmp_path / "l.csv")


def test_inspect_a_clean_log(tmp_path, capsys):
    assert main(["inspect", str(_log(tmp_path))]) == 0
    out = capsys.readouterr().out
    assert "500 samples" in out and "problems: none found" in out
    assert "estimate --method integrated     can run" in out


def test_inspect_lists_every_method_of_the_sensor_table(tmp_path, capsys):
    from frictionlab.models.signals import METHOD_SENSORS

    cols = {k: v for k, v in _columns().items() if k not in ("tau_s", "tau_m")}
    assert main(["inspect", str(write_log(Log.from_columns(cols), tmp_path / "n.csv"))]) == 0
    out = capsys.readouterr().out
    for m in METHOD_SENSORS:
        assert f"estimate --method {m}" in out
    assert "estimate --method lateral        cannot run: missing tau_s, tau_m" in out
    assert "estimate --method longitudinal   can run" in out  # no torques needed
    assert "estimate --method ekf            can run" in out
    assert "absent tau_s, tau_m: would add the aligning-moment measurement (Eq. 5)" in out


def test_inspect_names_the_channel_and_the_check_of_a_failed_cross_check(tmp_path, capsys):
    cols = _columns()
    cols["vx"] = cols["vx"] * 3.6  # 72 "m/s": inside the range, 3.6 x the wheel speeds
    assert main(["inspect", str(write_log(Log.from_columns(cols), tmp_path / "k.csv"))]) == 0
    out = capsys.readouterr().out
    assert "column 'vx': wheel speed x radius against vx:" in out and "looks like km/h" in out
    assert ("estimate --method force          cannot run: 'vx' failed 'wheel speed x radius "
            "against vx'") in out


def test_inspect_counts_rejected_spikes(tmp_path, capsys):
    cols = _columns()
    cols["ay"] = cols["ay"].copy()
    cols["ay"][250] = 1e12
    assert main(["inspect", str(write_log(Log.from_columns(cols), tmp_path / "s.csv"))]) == 0
    out = capsys.readouterr().out
    assert "column 'ay': outliers: rejected 1" in out
    row = next(line for line in out.splitlines() if line.startswith("ay "))
    assert row.split()[-4:] == ["0", "1", "0", "1"]  # missing, bridged, held, spikes


def test_inspect_reports_problems_and_missing_channels(tmp_path, capsys):
    assert main(["inspect", str(_log(tmp_path, wheels=False, gap=True))]) == 0
    out = capsys.readouterr().out
    assert ("absent omega_fl, omega_fr, omega_rl, omega_rr: would add the longitudinal "
            "estimators") in out
    assert "estimate --method longitudinal   cannot run: missing omega_fl" in out
    assert "column 'ay': no data for 200 sample(s)" in out
    assert "hold 200" in out


def test_inspect_with_a_channel_map(tmp_path, capsys):
    n = 300
    t = np.arange(n) * 0.01
    (tmp_path / "v.csv").write_text("Time,Speed,Junk\n" + "".join(
        f"{float(x)!r},72.0,0\n" for x in t))
    (tmp_path / "m.yaml").write_text("channels:\n  t: {source: Time}\n"
                                     "  vx: {source: Speed, unit: km/h}\n")
    assert main(["inspect", str(tmp_path / "v.csv"), "--channel-map",
                 str(tmp_path / "m.yaml")]) == 0
    out = capsys.readouterr().out
    assert "'Speed' [km/h]" in out and "unused channels: Junk" in out
    assert "20" in out  # 72 km/h = 20 m/s


def test_inspect_bad_file_exits_2(tmp_path, capsys):
    (tmp_path / "e.csv").write_text("")
    assert main(["inspect", str(tmp_path / "e.csv")]) == 2
    assert "empty" in capsys.readouterr().err
