"""``DIR/report.html``: the fleet at a glance, built from the summary rows alone.

The distribution of mu_hat per log (the percentiles each task kept: no estimate is
read back), the mode occupancy over the fleet and per log, the slowest logs and every
failed one with its message.  One self-contained file (figures embedded as PNG).
"""

from __future__ import annotations

import base64
import html
import io
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from frictionlab.fleet.summary import MODE_COLUMNS
from frictionlab.io.output_files import write_text_atomic
from frictionlab.runtime.modes import MODES

MAX_ROWS = 200
"""Longest table in the report (the summary has every log)."""


def _png(fig) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=100)
    finally:
        plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def _figure_mu(done: Sequence[dict]) -> str:
    """mu_hat per log: median, 25-75 % and 5-95 % ranges, sorted by the median."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    order = sorted(done, key=lambda r: r["mu_hat_median"])
    y = np.arange(len(order))
    fig, (ax, hist) = plt.subplots(1, 2, figsize=(10, min(2 + 0.12 * len(order), 14)),
                                   gridspec_kw={"width_ratios": (3, 1)})
    ax.hlines(y, [r["mu_hat_p05"] for r in order], [r["mu_hat_p95"] for r in order],
              color="0.7", lw=1, label="5-95 %")
    ax.hlines(y, [r["mu_hat_p25"] for r in order], [r["mu_hat_p75"] for r in order],
              color="C0", lw=3, label="25-75 %")
    ax.plot([r["mu_hat_median"] for r in order], y, "k|", ms=6, label="median")
    if len(order) <= 40:
        ax.set_yticks(y, [Path(r["log"]).name for r in order], fontsize=7)
    else:
        ax.set_yticks([])
        ax.set_ylabel(f"{len(order)} logs, sorted by the median")
    ax.set_xlabel("mu_hat [-]")
    ax.legend(loc="lower right", fontsize=8)
    hist.hist([r["mu_hat_median"] for r in order], bins=min(30, max(5, len(order) // 3)),
              orientation="horizontal", color="C0")
    hist.set_xlabel("logs")
    hist.set_ylabel("median mu_hat [-]")
    fig.tight_layout()
    return _png(fig)


def _figure_modes(done: Sequence[dict]) -> str:
    """Per mode, the share of each log's samples (box) and of the fleet's (dot)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fractions = np.array([[r[c] for c in MODE_COLUMNS] for r in done], dtype=float)
    weights = np.array([r["n_samples"] for r in done], dtype=float)
    fleet = weights @ fractions / max(weights.sum(), 1.0)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for i, column in enumerate(fractions.T * 100):  # one box per mode, horizontal
        ax.boxplot(column, positions=[i + 1], widths=0.6, **_horizontal())
    ax.set_yticks(np.arange(1, len(MODES) + 1), list(MODES))
    ax.plot(fleet * 100, np.arange(1, len(MODES) + 1), "D", color="C3",
            label="fleet (samples)")
    ax.set_xlabel("share of the log's samples [%]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _png(fig)


def _horizontal() -> dict:
    """``boxplot`` keywords of a horizontal box (``vert`` is deprecated since
    Matplotlib 3.10, ``orientation`` missing before)."""
    import matplotlib

    major, minor = (int(x) for x in matplotlib.__version__.split(".")[:2])
    return {"orientation": "horizontal"} if (major, minor) >= (3, 10) else {"vert": False}


def _table(head: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    out = ["<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>"]
    for r in rows:
        out.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>")
    return "\n".join(out) + "</table>"


def _f(v, spec: str) -> str:
    return "" if v is None or not np.isfinite(v) else format(v, spec)


def _pct(v) -> str:
    return "" if v is None or not np.isfinite(v) else f"{100 * v:.0f} %"


def fleet_report(rows: Sequence[dict], title: str, facts: Sequence[tuple[str, str]]) -> str:
    """The report's HTML.

    Parameters
    ----------
    rows : the summary rows (:func:`frictionlab.fleet.tasks.process_log`)
    title : the page title
    facts : (name, value) lines of the run (configs, workers, times)
    """
    done = [r for r in rows if r["status"] in ("ok", "skipped")
            and r.get("mu_hat_median") is not None and np.isfinite(r["mu_hat_median"])]
    failed = [r for r in rows if r["status"] == "failed"]
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'>"
             f"<title>{html.escape(title)}</title><style>body{{font-family:sans-serif;"
             "max-width:1100px;margin:2em auto;}table{border-collapse:collapse;margin:1em 0;"
             "font-size:90%}td,th{border:1px solid #ccc;padding:3px 8px;text-align:left}"
             "th{background:#eee}img{max-width:100%}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>",
             _table(("", ""), facts)]
    if done:
        parts += ["<h2>mu_hat per log</h2>",
                  f"<img alt='mu_hat per log' src='data:image/png;base64,{_figure_mu(done)}'>",
                  "<h2>Mode occupancy</h2>",
                  f"<img alt='mode occupancy' src='data:image/png;base64,"
                  f"{_figure_modes(done)}'>"]
    parts.append("<h2>Failed logs</h2>")
    if failed:
        parts.append(_table(("log", "message"), [(r["log"], r["message"])
                                                 for r in failed[:MAX_ROWS]]))
        if len(failed) > MAX_ROWS:
            parts.append(f"<p>... and {len(failed) - MAX_ROWS} more (summary.parquet).</p>")
    else:
        parts.append("<p>none</p>")
    timed = sorted((r for r in rows if r["status"] == "ok"), key=lambda r: -r["seconds"])
    if timed:
        parts += ["<h2>Slowest logs</h2>",
                  _table(("log", "seconds", "samples", "read [s]", "estimate [s]",
                          "write [s]", "worker"),
                         [(r["log"], _f(r["seconds"], ".3f"), r["n_samples"],
                           _f(r.get("read_s"), ".3f"), _f(r.get("run_s"), ".3f"),
                           _f(r.get("write_s"), ".3f"), r.get("worker", ""))
                          for r in timed[:10]])]
    parts += ["<h2>Logs</h2>",
              _table(("log", "status", "method", "samples", "mu_hat median", "5 %", "95 %",
                      *MODES),
                     [(r["log"], r["status"], r.get("method", ""), r.get("n_samples", ""),
                       _f(r.get("mu_hat_median"), ".3f"), _f(r.get("mu_hat_p05"), ".3f"),
                       _f(r.get("mu_hat_p95"), ".3f"),
                       *(_pct(r.get(c)) for c in MODE_COLUMNS))
                      for r in rows[:MAX_ROWS]])]
    if len(rows) > MAX_ROWS:
        parts.append(f"<p>The first {MAX_ROWS} of {len(rows)} logs; summary.parquet has "
                     "all.</p>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write_fleet_report(rows: Sequence[dict], path: str | os.PathLike[str], title: str,
                       facts: Sequence[tuple[str, str]]) -> Path:
    """Write ``report.html`` atomically."""
    return write_text_atomic(path, fleet_report(rows, title, facts))
