"""Fleet throughput of ``frictionlab batch`` on a local Dask cluster: 1 and 2 workers in
one run (prints JSON).

A fleet of a few hundred simulated logs, about an hour of driving in all: a handful of
scenarios (``daily_driving``, ``lateral_excitation``, ``combined``,
``straight_accel_snow``) each on its own surfaces and on surfaces 30 % more slippery,
simulated once, then cut into logs of 6-18 s, each with its own sensor-noise seed
(:func:`frictionlab.simulator.sensors.apply_sensors`), one in four as CSV, the rest as
Parquet.  For each worker count a fresh local cluster is started (its start-up is
reported apart), warmed up on a few logs, then the fleet is run into a new folder
(nothing skipped) through :func:`frictionlab.fleet.batch.run_batch`, the code of the
command.

Reported per worker count: logs/s and samples/s over the tasks' wall time; the time
per log in the tasks themselves (reading, estimating, writing, hashing); the
overhead per log, ``(workers * wall - sum of read + estimate) / logs`` (everything that
is not reading and estimating: scheduling, hashing, writing, the record) and the part
of it outside the tasks, ``(workers * wall - sum of task times) / logs`` (scheduling
alone); the CPU time of this process (the client and, on a local cluster, the
scheduler) per log; the workers' CPU time and minor page faults (fresh memory pages)
per log; each worker's peak resident memory, and the largest log's size in memory.
The machine's load average is reported before and after (this 2-core machine is
shared), and before each round ``machine_scaling``, what two CPU-bound processes get
done together relative to one alone at that moment (2.0 on two idle cores), the
ceiling of the speed-up then.

``--logs-per-task 64,1`` runs each worker count with tasks of up to 64 logs (the
command's default, :func:`frictionlab.fleet.batch.task_sizes`, which also bounds a
task by 4 MiB of files: 23 of these logs as Parquet) and with one log per task;
``--dask tuned,default`` with the local cluster of the command
(:func:`frictionlab.fleet.batch.local_cluster`) and with Dask's default settings; side
by side in one run, a speed-up for each combination.  Besides the measured speed-up, the
one two idle cores would allow from the CPU time per log (this machine is shared).

The whole comparison is repeated ``--rounds`` times (default 5), the worker counts in
alternating order, and the speed-up reported is the median over the rounds, with its
range and each round's ``machine_scaling``: one round alone says little on a shared
machine (single rounds ranged from 1.14 to 2.56 on the same code).  Within a round each
cluster runs the fleet ``--repeat`` times (default 3, each into a new folder, so
nothing is skipped) and its fastest run counts, as timing usually takes the best of n.

Usage: ``python bench/fleet.py [--logs N] [--hours H] [--workers 1,2] [--logs-per-task 64]
[--dask tuned] [--rounds 5] [--repeat 3]``
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from frictionlab.config import load_gains, load_vehicle
from frictionlab.errors import FrictionlabFailure
from frictionlab.estimate_job import EstimateConfigs
from frictionlab.fleet.batch import MAX_LOGS_PER_TASK, local_cluster, run_batch
from frictionlab.fleet.inputs import expand_logs, log_jobs
from frictionlab.io.writer import write_log
from frictionlab.settings_files import load_estimator_settings
from frictionlab.simulator.api import load_simulator_settings
from frictionlab.simulator.engine import simulate_scenario
from frictionlab.simulator.scenarios import build_scenario
from frictionlab.simulator.sensors import apply_sensors

SCENARIOS = ("daily_driving", "lateral_excitation", "combined", "straight_accel_snow")
SLIPPERY = 0.7
"""Friction factor of the second surface set of each scenario."""


def _bases(veh, cfg) -> list[tuple[str, dict]]:
    """(name, truth) of every scenario on both surface sets (a failed one is left out)."""
    out = []
    for name in SCENARIOS:
        scn = build_scenario(name, veh)
        for factor in (1.0, SLIPPERY):
            try:
                res = simulate_scenario(veh, replace(scn, patch_mus=tuple(
                    factor * m for m in scn.patch_mus)), cfg)
            except FrictionlabFailure:  # spun out or stopped on the slippery set
                continue
            out.append((f"{name}-mu{factor:g}", {k: np.asarray(v) for k, v in res.truth.items()}))
    return out


def make_fleet(folder: Path, n_logs: int, hours: float, seed: int = 0) -> dict:
    """Write the fleet's logs into ``folder``; returns what was made."""
    veh = load_vehicle("jaguar_s_type")
    cfg = load_simulator_settings()
    bases = _bases(veh, cfg)
    rng = np.random.default_rng(seed)
    mean = 3600.0 * hours / n_logs
    lengths = rng.uniform(0.5 * mean, 1.5 * mean, n_logs)
    rate = cfg.sensors.rate
    samples, largest, data = 0, 0, 0
    for i, length in enumerate(lengths):
        name, truth = bases[i % len(bases)]
        n_total = len(truth["t"])
        n = min(int(length * rate), n_total)
        i0 = int(rng.integers(0, n_total - n + 1))
        window = {k: v[i0:i0 + n] for k, v in truth.items()}
        window["t"] = window["t"] - window["t"][0]
        log = apply_sensors(window, replace(cfg.sensors, seed=1000 + i))
        suffix = "csv" if i % 4 == 0 else "parquet"
        path = folder / f"car{i % 7}" / f"{i:04d}-{name}.{suffix}"
        path.parent.mkdir(parents=True, exist_ok=True)
        write_log(log, path)
        samples += n
        size = sum(np.asarray(v).nbytes for v in log.values())
        largest, data = max(largest, size), data + size
    return {"logs": n_logs, "samples": samples, "hours": samples / rate / 3600.0,
            "bases": [b for b, _ in bases], "largest_log_mb": largest / 2**20,
            "data_mb": data / 2**20}


def _rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _cpu_s() -> float:
    """CPU time of this process so far [s] (all its threads)."""
    return time.process_time()


def _minor_faults() -> int:
    """Page faults of this process so far that needed no disk (fresh memory pages)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt


def _spin(n: int) -> float:
    """Wall time [s] of ``n`` iterations of a pure-Python loop (CPU only, no memory)."""
    t0 = time.perf_counter()
    x = 0
    for i in range(n):
        x += i * i % 7
    return time.perf_counter() - t0


def machine_scaling(n: int = 3_000_000) -> float:
    """How much two CPU-bound processes get done together, relative to one alone, on this
    machine now (2.0 on two idle cores): the ceiling of a 2-worker speed-up while other
    processes share the cores."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_spin, [1000, 1000]))  # both processes started
        one = min(pool.submit(_spin, n).result() for _ in range(2))
        two = list(pool.map(_spin, [n, n]))
    return 2.0 * one / max(two)


def run_one(workers: int, jobs, warmup, out: Path, configs: EstimateConfigs,
            logs_per_task: int, dask_settings: str, repeat: int = 1) -> dict:
    """Start a cluster of ``workers`` (``dask_settings``: ``tuned``, the command's, or
    ``default``, Dask's), warm it up, run the fleet ``repeat`` times in tasks of up to
    ``logs_per_task`` logs; the numbers of the fastest run."""
    from distributed import Client, LocalCluster

    t0 = time.perf_counter()
    cluster = (local_cluster(workers) if dask_settings == "tuned" else
               LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR))
    client = Client(cluster)
    start_s = time.perf_counter() - t0
    try:
        t0 = time.perf_counter()
        run_batch(warmup, out / "warmup", configs, client, progress=False)
        warm_s = time.perf_counter() - t0
        rss_idle = client.run(_rss_mb)
        # the fleet `repeat` times into new folders (nothing skipped), the fastest kept: a
        # run takes 1-2 s, so another job's burst on this shared machine moves one run by
        # several per cent (the usual best-of-n of timing)
        best = None
        for k in range(repeat):
            cpu0, faults0 = client.run(_cpu_s), client.run(_minor_faults)
            res = run_batch(jobs, out / f"fleet-{k}", configs, client, progress=False,
                            max_logs_per_task=logs_per_task)
            cpu1, faults1 = client.run(_cpu_s), client.run(_minor_faults)
            if best is None or res.seconds < best[0].seconds:
                best = (res, cpu0, faults0, cpu1, faults1)
        res, cpu0, faults0, cpu1, faults1 = best
        rss_peak = client.run(_rss_mb)
    finally:
        client.close()
        cluster.close()
    rows = [r for r in res.rows if r["status"] == "ok"]
    n = len(res.rows)
    task_s = sum(r["seconds"] for r in rows)
    read_est_s = sum(r["read_s"] + r["run_s"] for r in rows)
    samples = sum(r["n_samples"] for r in rows)
    return {
        "workers": workers, "max_logs_per_task": logs_per_task, "dask": dask_settings,
        "cluster_start_s": start_s, "warmup_s": warm_s,
        "build_and_ship_s": res.setup_s, "wall_s": res.seconds, "ok": len(rows),
        "failed": res.count("failed"), "skipped": res.count("skipped"),
        "logs_per_s": n / res.seconds, "samples_per_s": samples / res.seconds,
        "task_ms_per_log": 1e3 * task_s / n,
        "read_ms_per_log": 1e3 * sum(r["read_s"] for r in rows) / n,
        "estimate_ms_per_log": 1e3 * sum(r["run_s"] for r in rows) / n,
        "write_ms_per_log": 1e3 * sum(r["write_s"] for r in rows) / n,
        "overhead_ms_per_log": 1e3 * (workers * res.seconds - read_est_s) / n,
        "scheduling_ms_per_log": 1e3 * (workers * res.seconds - task_s) / n,
        "client_and_scheduler_cpu_ms_per_log": 1e3 * res.client_cpu_s / n,
        "worker_cpu_ms_per_log": 1e3 * sum(cpu1[a] - cpu0.get(a, 0.0) for a in cpu1) / n,
        "worker_minor_faults_per_log": sum(faults1[a] - faults0.get(a, 0) for a in faults1) / n,
        "worker_rss_idle_mb": sorted(rss_idle.values()),
        "worker_rss_peak_mb": sorted(rss_peak.values()),
        "worker_rss_growth_mb": max(rss_peak[a] - rss_idle.get(a, 0.0) for a in rss_peak),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=300)
    ap.add_argument("--hours", type=float, default=1.0, help="driving in all [h]")
    ap.add_argument("--workers", default="1,2", help="worker counts, comma separated")
    ap.add_argument("--gains", default="designed_jaguar_s_type")
    ap.add_argument("--logs-per-task", default=str(MAX_LOGS_PER_TASK),
                    help="most logs per task, comma separated (each with every worker count)")
    ap.add_argument("--rounds", type=int, default=5,
                    help="rounds of every run; the speed-up is their median")
    ap.add_argument("--repeat", type=int, default=3,
                    help="fleet runs per cluster in a round; the fastest counts")
    ap.add_argument("--dask", default="tuned",
                    help="tuned (the command's local cluster) and/or default (Dask's settings)")
    args = ap.parse_args()
    if args.rounds < 1 or args.repeat < 1:
        ap.error("--rounds and --repeat must be at least 1")
    counts = [int(w) for w in args.workers.split(",")]
    dask_settings = args.dask.split(",")
    per_task = [int(k) for k in args.logs_per_task.split(",")]
    variants = [(k, d) for d in dask_settings for k in per_task]
    result: dict = {"python": platform.python_version(), "machine": platform.machine(),
                    "cpus": os.cpu_count(), "load_before": list(os.getloadavg())}
    configs = EstimateConfigs(load_vehicle("jaguar_s_type"), load_gains(args.gains),
                              load_estimator_settings(None))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        result["fleet"] = make_fleet(tmp / "logs", args.logs, args.hours)
        result["fleet"]["make_s"] = time.perf_counter() - t0
        jobs = log_jobs(expand_logs([str(tmp / "logs")]))
        warmup = jobs[:4]
        # rounds: each variant's worker counts one after the other, so that the two runs
        # of a speed-up are close in time on this shared machine, in alternating order
        # (1, 2 then 2, 1: neither count always runs first), the machine's scaling
        # measured before each round
        runs, rounds = [], []
        for rnd in range(args.rounds):
            scaling = machine_scaling()
            order = counts if rnd % 2 == 0 else counts[::-1]
            these = [dict(run_one(w, jobs, warmup, tmp / f"r{rnd}-w{w}-k{k}-{d}", configs,
                                  k, d, args.repeat), round=rnd)
                     for k, d in variants for w in order]
            runs += these
            by = {(r["workers"], r["max_logs_per_task"], r["dask"]): r for r in these}
            rounds.append({"round": rnd, "machine_scaling": scaling, "speedup": {
                f"{k} logs/task, {d}": by[2, k, d]["logs_per_s"] / by[1, k, d]["logs_per_s"]
                for k, d in variants if (1, k, d) in by and (2, k, d) in by}})
    result["runs"] = runs
    result["rounds"] = rounds
    result["load_after"] = list(os.getloadavg())
    result["machine_scaling_after"] = machine_scaling()
    pairs = list(rounds[0]["speedup"]) if rounds else []
    speedups = {v: float(np.median([r["speedup"][v] for r in rounds])) for v in pairs}
    if speedups:
        # the median over the rounds: one round can be hit by another job on either side
        result["speedup_2_over_1"] = next(iter(speedups.values()))
        result["speedup_2_over_1_by_variant"] = speedups
        result["speedup_2_over_1_range"] = [
            min(r["speedup"][pairs[0]] for r in rounds),
            max(r["speedup"][pairs[0]] for r in rounds)]
    for r in runs:
        r["cpu_ms_per_log"] = (r["worker_cpu_ms_per_log"]
                               + r["client_and_scheduler_cpu_ms_per_log"])
    # the speed-up two idle cores would give, from the CPU time per log (the other
    # engineers' processes take a share of this machine's cores that varies by run): one
    # worker at its CPU time per log (the client and scheduler on the other core), two
    # workers, the client and the scheduler sharing two cores; an underestimate, since
    # the one worker also waits for the scheduler between tasks (medians over the rounds)
    def cpu(workers, k, d, key):
        return float(np.median([r[key] for r in runs if (r["workers"], r["max_logs_per_task"],
                                                         r["dask"]) == (workers, k, d)]))
    result["speedup_2_over_1_idle_cores_estimate"] = {
        f"{k} logs/task, {d}": 2.0 * cpu(1, k, d, "worker_cpu_ms_per_log")
        / cpu(2, k, d, "cpu_ms_per_log") for k, d in variants if {1, 2} <= set(counts)}
    result["targets"] = {
        "speedup_ge_1.8": result.get("speedup_2_over_1", 0.0) >= 1.8,
        "overhead_le_50_ms_per_log": all(r["overhead_ms_per_log"] <= 50.0 for r in runs),
        "worker_growth_below_fleet_data": all(
            r["worker_rss_growth_mb"] < result["fleet"]["data_mb"] for r in runs),
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
