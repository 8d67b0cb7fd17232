"""``frictionlab batch`` on a small local Dask cluster: outcomes, resumption, faults, and
equality with ``frictionlab estimate``; the shipping of the compiled estimator; inputs.

The fleet is 20 short logs (3 s of the simulated slalom ``lateral_excitation`` each, CSV
and Parquet,
in three car folders) of which two are malformed.  One cluster of two worker processes
serves the module; the first run starts its own (``--workers``), as a user's would.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

import numpy as np
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import pytest
from runtime_support import GAINS

from frictionlab.cli import main
from frictionlab.errors import FrictionlabFailure
from frictionlab.estimate_job import EstimateConfigs
from frictionlab.estimates import ESTIMATE_COLUMNS, EXTRA_COLUMNS, read_estimate
from frictionlab.fleet.inputs import expand_logs, log_jobs, partition_name
from frictionlab.io.writer import write_log

distributed = pytest.importorskip("distributed")
dask = pytest.importorskip("dask")

METHOD = "lateral"
"""The fleet tests' method: it has no fallback, so the shared ``estimator_lib`` build
is the only one the run needs (the default method would also build the force-only EKF,
a compile of several seconds; :func:`test_needed_kinds_follow_the_method_selection`)."""
N_GOOD, WINDOW, STRIDE = 18, 300, 330
"""18 logs of 300 samples (3 s at 100 Hz), 3.3 s apart in the simulated slalom."""
ATOL = 1e-12
"""Tolerance of batch against estimate: the same code and library, so in fact equal."""


@pytest.fixture(scope="module")
def fleet(tmp_path_factory, simulated):
    """``(root, good logs, bad logs)``: the fleet's folder and its log files."""
    root = tmp_path_factory.mktemp("fleet") / "logs"
    _, res = simulated("lateral_excitation")
    log = {k: np.asarray(v) for k, v in res.log.items()}
    good = []
    for i in range(N_GOOD):
        cols = {k: v[i * STRIDE:i * STRIDE + WINDOW] for k, v in log.items()}
        cols["t"] = cols["t"] - cols["t"][0]
        path = root / f"car{i % 3}" / f"drive_{i:02d}.{'csv' if i % 2 else 'parquet'}"
        path.parent.mkdir(parents=True, exist_ok=True)
        good.append(write_log(cols, path))
    broken = root / "car0" / "broken.csv"
    text = write_log({k: v[:WINDOW] for k, v in log.items()}, broken).read_text()
    lines = text.splitlines()
    lines[5] = "x" + lines[5][1:]  # a non-numeric time stamp in data row 4
    broken.write_text("\n".join(lines) + "\n")
    no_speed = write_log({k: v[:WINDOW] for k, v in log.items() if k != "vx"},
                         root / "car1" / "no_speed.parquet")
    return root, good, [broken, no_speed]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A local cluster of two worker processes (one thread each), with its own cache."""
    os.environ["FRICTIONLAB_CACHE"] = str(tmp_path_factory.mktemp("fleet-cache"))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address="127.0.0.1:0") as c:
        yield c
    del os.environ["FRICTIONLAB_CACHE"]


@pytest.fixture(scope="module")
def reference(fleet, estimator_lib, tmp_path_factory):
    """``frictionlab estimate`` of every good log (Parquet output), by path."""
    out = tmp_path_factory.mktemp("reference")
    refs = {}
    for i, path in enumerate(fleet[1]):
        est = out / f"{i}.parquet"
        assert main(["estimate", str(path), "--method", METHOD, "--gains", GAINS,
                     "--lib", str(estimator_lib), "--out", str(est)]) == 0
        refs[str(path)] = read_estimate(est)
    return refs


def _batch(fleet, lib, out, *where) -> int:
    return main(["batch", str(fleet[0]), "--method", METHOD, "--gains", GAINS,
                 "--lib", str(lib), "--out", str(out), *where])


def _rows(out: Path) -> list[dict]:
    return pq.read_table(out / "summary.parquet").to_pylist()


def _assert_equal_to_estimate(out: Path, rows: list[dict], reference) -> None:
    for row in rows:
        if row["status"] == "failed":
            continue
        got = read_estimate(out / "estimates" / row["partition"] / "part-0.parquet")
        want = reference[row["log"]]
        for c in ESTIMATE_COLUMNS + EXTRA_COLUMNS:
            a, b = getattr(got, c), getattr(want, c)
            if b is None:
                assert a is None, (row["log"], c)
            else:
                np.testing.assert_allclose(a, b, rtol=0, atol=ATOL, err_msg=f"{row['log']} {c}")
        assert row["n_samples"] == WINDOW
        np.testing.assert_allclose(row["mu_hat_median"], np.median(want.mu_hat), rtol=0,
                                   atol=ATOL)


@pytest.mark.slow
def test_a_fleet_with_two_bad_logs_then_a_rerun_that_skips_what_is_done(
        fleet, estimator_lib, reference, cluster, tmp_path, capsys):
    out = tmp_path / "run"
    assert _batch(fleet, estimator_lib, out, "--workers", "2") == 0
    err = capsys.readouterr().err
    assert "18 ok, 0 skipped, 2 failed of 20 logs" in err
    rows = _rows(out)
    assert [r["log"] for r in rows] == [g for g, _ in expand_logs([str(fleet[0])])]
    status = {Path(r["log"]).name: r["status"] for r in rows}
    assert sum(s == "ok" for s in status.values()) == N_GOOD
    messages = {Path(r["log"]).name: r["message"] for r in rows if r["status"] == "failed"}
    assert set(messages) == {"broken.csv", "no_speed.parquet"}
    assert "row 4" in messages["broken.csv"] and messages["broken.csv"].startswith("error: ")
    assert "'vx'" in messages["no_speed.parquet"]
    for r in rows:
        fractions = sum(r[f"mode_{m}"] or 0.0 for m in
                        ("lateral", "aligning_peak", "long_small_slip", "long_large_slip",
                         "open_loop"))
        assert fractions == pytest.approx(1.0 if r["status"] == "ok" else 0.0, abs=1e-12)
    _assert_equal_to_estimate(out, rows, reference)
    lateral = [r["mode_lateral"] for r in rows if r["status"] == "ok"]
    assert sum(f > 0.3 for f in lateral) >= N_GOOD // 2  # the observer ran: not trivially equal

    dataset = ds.dataset(out / "estimates", format="parquet", partitioning="hive")
    table = dataset.to_table()
    assert table.num_rows == N_GOOD * WINDOW
    assert len(set(table["log"].to_pylist())) == N_GOOD
    assert set(ESTIMATE_COLUMNS + EXTRA_COLUMNS) <= set(table.column_names)
    html = (out / "report.html").read_text()
    assert "broken.csv" in html and "no_speed.parquet" in html and "data:image/png" in html

    parts = {p: p.read_bytes() for p in (out / "estimates").glob("*/part-0.parquet")}
    assert _batch(fleet, estimator_lib, out, "--scheduler", cluster.scheduler_address) == 0
    assert "0 ok, 18 skipped, 2 failed of 20 logs" in capsys.readouterr().err
    again = _rows(out)
    assert [r["status"] for r in again] == [{"ok": "skipped"}.get(r["status"], r["status"])
                                            for r in rows]
    for a, b in zip(again, rows, strict=True):
        assert (a["n_samples"], a["mu_hat_median"], a["message"]) == (
            b["n_samples"], b["mu_hat_median"], b["message"])
    assert {p: p.read_bytes() for p in parts} == parts  # skipped: not rewritten

    # an estimate of the recorded size but other bytes (a power cut before it reached the
    # disk: estimates are not synced one by one) is not taken as done
    part = sorted(parts)[0]
    data = bytearray(parts[part])
    data[len(data) // 2] ^= 0xFF
    part.write_bytes(bytes(data))
    assert _batch(fleet, estimator_lib, out, "--scheduler", cluster.scheduler_address) == 0
    assert "1 ok, 17 skipped, 2 failed" in capsys.readouterr().err
    assert part.read_bytes() == parts[part]  # estimated again: the same estimate

    changed = fleet[1][3]  # one log's content changes: that one log is estimated again
    backup = changed.read_bytes()
    try:
        write_log({k: np.asarray(v) * (1.0 if k == "t" else 1.001)
                   for k, v in read_estimate_log(changed).items()}, changed)
        assert _batch(fleet, estimator_lib, out, "--scheduler",
                      cluster.scheduler_address) == 0
        assert "1 ok, 17 skipped, 2 failed" in capsys.readouterr().err
    finally:
        changed.write_bytes(backup)


def read_estimate_log(path: Path) -> dict:
    from frictionlab.logs import read_log

    log = read_log(path)
    return {k: log[k] for k in log}


@pytest.mark.slow
def test_a_worker_killed_mid_run_loses_no_result(fleet, estimator_lib, reference, cluster,
                                                 tmp_path, capsys):
    from fleet_support import KillOnce

    from frictionlab.fleet.batch import task_sizes

    # the task of the 6th to 9th logs (a task's key ends in its first log's index)
    assert task_sizes(N_GOOD + 2, 2)[:2] == [5, 4]
    flag = tmp_path / "killed"
    client = distributed.Client(cluster)
    before = set(client.run(os.getpid).values())
    client.register_plugin(KillOnce(str(flag), 5), name="kill-once")
    try:
        out = tmp_path / "run"
        assert _batch(fleet, estimator_lib, out, "--scheduler", cluster.scheduler_address) == 0
        assert "18 ok, 0 skipped, 2 failed of 20 logs" in capsys.readouterr().err
        assert flag.exists()  # a worker did die while running the task of four logs
        assert int(flag.read_text()) in before
        _assert_equal_to_estimate(out, _rows(out), reference)
        client.wait_for_workers(2, timeout=60)
        assert set(client.run(os.getpid).values()) != before  # one was replaced
    finally:
        client.unregister_worker_plugin("kill-once")
        client.close()


@pytest.mark.slow
def test_the_logs_of_a_task_whose_worker_died_are_retried_one_by_one(
        fleet, estimator_lib, reference, tmp_path, capsys):
    from fleet_support import KillOnce

    # no retry of the task itself: without the split, its four logs would be failed
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address="127.0.0.1:0") as cluster, \
            distributed.Client(cluster) as client:
        flag = tmp_path / "killed"
        client.register_plugin(KillOnce(str(flag), 5), name="kill-once")  # logs 5 to 8
        out = tmp_path / "run"
        assert _batch(fleet, estimator_lib, out, "--scheduler", cluster.scheduler_address) == 0
        assert flag.exists()
        assert "18 ok, 0 skipped, 2 failed of 20 logs" in capsys.readouterr().err
        _assert_equal_to_estimate(out, _rows(out), reference)


def test_tasks_are_large_while_many_logs_remain_and_single_logs_at_the_end():
    from frictionlab.fleet.batch import MAX_LOGS_PER_TASK, TAIL_TASKS_PER_THREAD, task_sizes

    for n_logs, threads in ((300, 1), (300, 2), (10_000, 64), (20, 2), (1, 8)):
        sizes = task_sizes(n_logs, threads)
        assert sum(sizes) == n_logs and min(sizes) >= 1
        assert max(sizes) <= MAX_LOGS_PER_TASK
        assert sizes == sorted(sizes, reverse=True)  # the smallest last
        assert sizes[-1] == 1
        left, per = n_logs, TAIL_TASKS_PER_THREAD * threads
        for size in sizes:  # at most a share of what remains: the workers finish together
            assert size <= -(-left // per)
            left -= size
    # 300 logs on two threads, at most eight a task: 44 tasks, the first 34 of eight logs
    sizes = task_sizes(300, 2, max_logs=8)
    assert len(sizes) == 44 and sizes[:34] == [8] * 34
    assert sizes[-4:] == [1] * 4
    assert task_sizes(300, 2, max_logs=1) == [1] * 300
    assert task_sizes(0, 2) == []


def test_a_task_holds_at_most_its_bytes_of_files_and_at_least_one_log():
    from frictionlab.fleet.batch import MAX_TASK_BYTES, task_sizes

    small, hour = 180_000, 50_000_000  # a 12-s and a 1-hour log as Parquet
    sizes = task_sizes(300, 2, log_bytes=[small] * 300)
    assert sum(sizes) == 300 and sizes[0] == MAX_TASK_BYTES // small  # 23 logs, 4 MiB
    assert max(sizes) * small <= MAX_TASK_BYTES and sizes[-1] == 1
    assert task_sizes(5, 2, log_bytes=[hour] * 5) == [1] * 5  # a large log: a task alone
    # mixed: a task ends before the file that would not fit; unknown sizes (0) add nothing
    mixed = [small] * 10 + [hour] + [0] * 20
    sizes = task_sizes(len(mixed), 1, log_bytes=mixed)
    assert sizes[:2] == [10, 1] and sum(sizes) == len(mixed)
    assert task_sizes(31, 1, log_bytes=[0] * 31) == task_sizes(31, 1)


def test_without_dask_the_command_names_the_extra(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)
    assert main(["batch", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert 'pip install "frictionlab[fleet]"' in err and err.count("\n") == 1


@pytest.mark.parametrize("option", [["--logs-per-task", "0"], ["--workers", "0"]])
def test_a_count_below_one_is_refused_before_a_cluster_starts(tmp_path, capsys, option):
    assert main(["batch", str(tmp_path), "--out", str(tmp_path / "out"), *option]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].endswith("must be at least 1") and option[0] in err[-1]
    assert not (tmp_path / "out").exists()


def test_log_arguments_expand_to_files_once_and_never_into_the_output(tmp_path):
    (tmp_path / "a" / ".hidden").mkdir(parents=True)
    for name in ("a/x.csv", "a/y.parquet", "a/notes.txt", "a/.hidden/z.csv", "b.mf4",
                 "a/.x.csv.frictionlab-tmp-0123abcd"):
        (tmp_path / name).write_text("")
    out = tmp_path / "a" / "run"
    (out / "estimates").mkdir(parents=True)
    (out / "estimates" / "part.parquet").write_text("")
    found = expand_logs([str(tmp_path / "a"), str(tmp_path / "a" / "x.csv"),
                         str(tmp_path / "*.mf4")], exclude=out)
    assert [g for g, _ in found] == [str(tmp_path / "a" / "x.csv"),
                                     str(tmp_path / "a" / "y.parquet"), str(tmp_path / "b.mf4")]
    with pytest.raises(ValueError, match="no such file or folder"):
        expand_logs([str(tmp_path / "missing.csv")])
    with pytest.raises(ValueError, match="matches no log"):
        expand_logs([str(tmp_path / "*.parquet")])
    jobs = log_jobs(found)
    assert [j.index for j in jobs] == [0, 1, 2]
    assert jobs[0].partition.startswith("x.csv-") and len(set(j.partition for j in jobs)) == 3


def test_partitions_differ_for_equal_names_and_stay_put(tmp_path):
    a, b = tmp_path / "car1" / "drive=1 .csv", tmp_path / "car2" / "drive=1 .csv"
    assert partition_name(a) != partition_name(b)
    assert partition_name(a) == partition_name(tmp_path / "car1" / ".." / "car1" / a.name)
    assert set(partition_name(a)) <= set("abcdefghijklmnopqrstuvwxyz0123456789._-")


def test_needed_kinds_follow_the_method_selection():
    from frictionlab.fleet.builds import needed_kinds

    assert needed_kinds(None) == needed_kinds("integrated") == ["integrated", "ekf_force"]
    assert needed_kinds("lateral") == ["integrated"]
    assert needed_kinds("ekf") == ["ekf", "ekf_force"]
    assert needed_kinds("force") == ["ekf_force"]


def _configs():
    from frictionlab.config import load_gains, load_vehicle
    from frictionlab.settings_files import load_estimator_settings

    return EstimateConfigs(load_vehicle(None), load_gains(GAINS), load_estimator_settings(None))


def test_a_shipped_build_is_verified_before_it_is_written_or_loaded(estimator_lib, tmp_path):
    from frictionlab.fleet.builds import BuildPackage, install_build
    from frictionlab.runtime.api import Estimator
    from frictionlab.runtime.codegen import read_manifest
    from frictionlab.runtime.native import LibraryModifiedError

    manifest = read_manifest(estimator_lib)
    lib = (estimator_lib / manifest["library"]["file"]).read_bytes()
    elsewhere = str(tmp_path / "not-on-this-worker")
    cache = tmp_path / "cache"
    tampered = BuildPackage("integrated", elsewhere, manifest, lib[:-1] + bytes([lib[-1] ^ 1]))
    with pytest.raises(LibraryModifiedError, match="not loaded"):
        install_build(tampered, _configs(), cache)
    assert not cache.exists() or not any(cache.iterdir())
    other = BuildPackage("integrated", elsewhere, {**manifest, "build_key": "0" * 64}, lib)
    with pytest.raises(FrictionlabFailure, match="not for this worker"):
        install_build(other, _configs(), cache)

    good = BuildPackage("integrated", elsewhere, manifest, lib)
    folder = install_build(good, _configs(), cache)
    assert folder.parent == cache and folder.name == manifest["build_key"][:16]
    assert hashlib.sha256((folder / manifest["library"]["file"]).read_bytes()).hexdigest() \
        == manifest["library"]["sha256"]
    assert install_build(good, _configs(), cache) == folder  # found in the cache
    assert install_build(BuildPackage("integrated", str(estimator_lib), manifest, b""),
                         _configs(), cache) == estimator_lib  # the client's folder, seen
    c = _configs()
    with Estimator(c.vehicle, c.gains, c.settings, "c", folder, METHOD) as est:
        assert est.build.reused and est.build.folder == folder


# ----------------------------------------------- the per-log fast paths (docs/fleet.md)


_CELLS = ["1", "1.5", " 1.5", "1.5 ", "\t2", "2\t", " ", "", "nan", "NaN", "-nan", "inf",
          "-inf", "+inf", "Infinity", "1e5", "1E-5", "+3", "-0", "-0.0", ".5", "5.", "0x10",
          "1_0", "abc", "NA", "null", "1e400", "-1e400", "1e-400", "\u00a01", "1\u00a0",
          "  3  ", '"4"', '" 4 "', '""', "0.1000000000000000055511151231257827",
          "4.9406564584124654e-324", "1.7976931348623159e308", "00012", "1e", "--1", "1..2"]
"""Cells for the CSV reader's two paths: numbers, blanks, NaN and inf spellings, and
what neither or only the cell-by-cell path accepts."""


def _same_floats(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.all((a == b) & (np.signbit(a) == np.signbit(b))
                                              | (np.isnan(a) & np.isnan(b))))


def test_the_csv_fast_path_reads_each_cell_as_the_cell_by_cell_path(tmp_path):
    import pyarrow as pa
    import pyarrow.compute as pc

    from frictionlab.io import readers
    from frictionlab.io.record import LogError

    def careful(table, key):  # the string path of readers._read_csv_lenient
        text = pc.utf8_trim_whitespace(table.column(key).combine_chunks())
        text = pc.if_else(pc.equal(text, ""), pa.scalar("nan"), text)
        try:
            return pc.cast(text, pa.float64()).to_numpy(zero_copy_only=False)
        except pa.ArrowInvalid:
            return None

    rng = np.random.default_rng(0)
    cells = _CELLS + [repr(float(x)) for x in rng.normal(size=50) * 10.0 ** rng.integers(
        -300, 300, size=50)]
    fell_back = 0
    for k, cell in enumerate(cells):
        path = tmp_path / f"c{k}.csv"
        path.write_text(f"t,x,y\n0,{cell},1\n0.01,2,{cell}\n", encoding="utf-8")
        names, first = readers._read_csv_header(path)
        where = {"x": 1, "y": 2}
        fast = readers._read_csv_floats(path, names, where, first)
        if fast is None:  # read_table takes the careful path, which says what is wrong
            fell_back += 1
            continue
        table, keys = readers._read_csv_strings(path, names, where, first)
        for name, i in where.items():
            want = careful(table, keys[i])
            assert want is not None, (cell, "accepted by the fast path only")
            assert _same_floats(fast[name], want), (cell, fast[name], want)
            assert fast[name].dtype == np.float64 and fast[name].flags.writeable
    assert 10 < fell_back < len(_CELLS)
    path = tmp_path / "nbsp.csv"  # cells only the careful path reads
    path.write_text("t,x\n0,\u00a01\n0.01, \n", encoding="utf-8")
    np.testing.assert_array_equal(readers.read_table(path, ["x"])["x"], [1.0, np.nan])
    path.write_text("t,x\n0,1\n0.01,abc\n", encoding="utf-8")
    with pytest.raises(LogError, match="row 1: non-numeric value 'abc'"):
        readers.read_table(path, ["x"])


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_the_checks_median_is_numpys():
    from frictionlab.io.validation import median

    rng = np.random.default_rng(1)
    special = np.array([0.0, -0.0, 1.0, -1.0, np.inf, -np.inf, np.nan, 5e-324, 1.7e308])
    for trial in range(3000):
        n = int(rng.integers(1, 40))
        x = (rng.choice(special, size=n) if trial % 3 == 0 else
             np.where(rng.random(n) < 0.5, 0.0, -0.0) if trial % 3 == 1 else
             np.round(rng.normal(size=n), 1))
        want = float(np.median(x))
        got = median(x)
        assert _same_floats(np.array([got]), np.array([want])), (x, got, want)
    assert median([3, 1, 2]) == 2.0  # other dtypes: np.median itself


def test_a_local_clusters_workers_keep_freed_memory_and_one_blas_thread():
    from frictionlab.fleet.batch import KEEP_FREED_MEMORY, local_cluster

    with local_cluster(1) as cluster, distributed.Client(cluster) as client:
        env = next(iter(client.run(lambda: {k: os.environ.get(k) for k in (
            KEEP_FREED_MEMORY, "OMP_NUM_THREADS")}).values()))
    assert env[KEEP_FREED_MEMORY] is None or KEEP_FREED_MEMORY in os.environ
    assert env["OMP_NUM_THREADS"] == "1"


def test_a_task_result_that_is_not_rows_is_a_failure_not_a_type_error():
    import pickle

    from frictionlab.fleet.worker import task_rows

    assert task_rows(pickle.dumps([{"log": "a.csv"}])) == [{"log": "a.csv"}]
    with pytest.raises(FrictionlabFailure, match="not its summary rows"):
        task_rows(pickle.dumps({"log": "a.csv"}))
