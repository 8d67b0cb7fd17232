"""The CLI imports only what the command that runs needs (``frictionlab --version`` nothing
heavy, ``estimate`` not the simulator, the pipeline or matplotlib, nor pandas and Arrow's
compute functions for a Parquet log, ``batch --help`` not Dask), checked on ``sys.modules``
of a fresh interpreter rather than by timing."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np
import pytest
from runtime_support import GAINS

from frictionlab.cli import COMMANDS, build_parser
from frictionlab.logs import write_log

HEAVY = ("numpy", "casadi", "pyarrow", "yaml", "matplotlib", "scipy", "pandas", "dask",
         "distributed")


def _modules_after(argv: list[str]) -> set[str]:
    """The modules a fresh interpreter has loaded after ``frictionlab ARGV``."""
    code = ("import json, sys\nfrom frictionlab.cli import main\ntry:\n"
            f"    main({argv!r})\nexcept SystemExit:\n    pass\n"
            "sys.stdout.write('\\n' + json.dumps(sorted(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return set(json.loads(out.stdout.splitlines()[-1]))


def _top(modules: set[str]) -> set[str]:
    return {m.split(".")[0] for m in modules}


def test_version_and_help_load_no_command_and_nothing_heavy():
    for argv in (["--version"], ["--help"]):
        loaded = _modules_after(argv)
        assert not _top(loaded) & set(HEAVY), argv
        assert not {m for m in loaded if m.startswith("frictionlab.commands.")}, argv


def test_estimate_loads_its_command_only():
    loaded = _modules_after(["estimate", "--help"])
    assert "frictionlab.commands.estimate" in loaded
    assert not {m for m in loaded if m.startswith("frictionlab.commands.")} - {
        "frictionlab.commands.estimate"}
    for absent in ("frictionlab.simulator", "frictionlab.pipeline", "frictionlab.report",
                   "matplotlib", "scipy", "distributed"):
        assert absent not in loaded


@pytest.fixture(scope="module")
def parquet_estimate(estimator_lib, simulated, tmp_path_factory) -> set[str]:
    """The modules loaded by ``frictionlab estimate`` of a Parquet log to a Parquet
    estimate with a reused C build."""
    tmp = tmp_path_factory.mktemp("lazy")
    _, res = simulated("lateral_excitation")
    log = write_log({k: np.asarray(v)[:400] for k, v in res.log.items()}, tmp / "l.parquet")
    out = tmp / "est.parquet"
    loaded = _modules_after(["estimate", str(log), "--gains", GAINS, "--lib",
                             str(estimator_lib), "--out", str(out)])
    assert out.is_file() and "frictionlab.runtime.native" in loaded
    return loaded


@pytest.mark.slow
def test_estimate_of_a_parquet_log_imports_neither_pandas_nor_arrow_compute(parquet_estimate):
    # pyarrow imports pandas (0.5 s) on its first to_numpy, fill_null or pa.scalar call;
    # pyarrow.compute and pyarrow.csv (40-70 ms) serve the CSV readers and writers only
    assert "pandas" not in _top(parquet_estimate)
    assert not {"pyarrow.compute", "pyarrow.csv"} & parquet_estimate


@pytest.mark.slow
def test_estimate_with_a_reused_c_build_does_not_import_casadi(parquet_estimate):
    # the C library needs only the configs, their hashes and the manifest: neither CasADi
    # (50 ms and more) nor the symbolic step's modules
    assert "casadi" not in _top(parquet_estimate)
    assert not {"frictionlab.runtime.estimator", "frictionlab.runtime.ekf"} & parquet_estimate


def test_batch_help_loads_neither_dask_nor_the_estimator():
    loaded = _modules_after(["batch", "--help"])
    assert "frictionlab.commands.batch" in loaded
    assert not _top(loaded) & set(HEAVY)


def test_the_static_help_table_matches_each_command():
    for name, text in COMMANDS.items():
        sub = next(a for a in build_parser(name)._actions
                   if isinstance(a, argparse._SubParsersAction))
        helps = {a.dest: a.help for a in sub._choices_actions}
        assert helps[name] == text, name
