"""``frictionlab inspect``: channels, rates, ranges, what can run, problems."""

from __future__ import annotations

import numpy as np

from frictionlab.cli import main
from frictionlab.logs import Log, write_log


def _log(tmp_path, wheels=True, gap=False):
    n = 500
    t = np.arange(n) * 0.01
    s = np.sin(t)
    cols = {"t": t, "vx": np.full(n, 20.0), "ax": np.zeros(n), "ay": 2 * s, "r": 0.1 * s,
            "delta": 0.02 * s, "tau_s": s, "tau_m": 2 * s}
    if wheels:
        cols.update({w: np.full(n, 60.0) for w in ("omega_fl", "omega_fr", "omega_rl",
                                                    "omega_rr")})
    if gap:
        cols["ay"] = cols["ay"].copy()
        cols["ay"][100:300] = np.nan
    return write_log(Log.from_columns(cols), tmp_path / "l.csv")


def test_inspect_a_clean_log(tmp_path, capsys):
    assert main(["inspect", str(_log(tmp_path))]) == 0
    out = capsys.readouterr().out
    assert "500 samples" in out and "problems: none found" in out
    assert "estimate --method integrated     yes" in out


def test_inspect_reports_problems_and_missing_channels(tmp_path, capsys):
    assert main(["inspect", str(_log(tmp_path, wheels=False, gap=True))]) == 0
    out = capsys.readouterr().out
    assert "lateral estimators only" in out
    assert "no: missing" in out and "omega_fl" in out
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
