"""The whole-workbench pipeline behind ``frictionlab run``.

truth vehicle (base x factors) -> simulate the identification maneuvers -> identify
from the base -> design gains for the identified vehicle -> code generation ->
simulate the evaluation maneuvers -> estimate with every method -> evaluate ->
report.  Each stage writes its artefacts into the run folder and reports progress
through a callback; the report is built from what the stages returned and wrote.

The run folder (docs/real-logs.md, "What we promise") is the tool's: new, empty, or
marked by an earlier run (:func:`frictionlab.output_files.prepare_output_folder`);
any other non-empty folder is refused.  ``run-status.json`` says whether the run in
it is ``running``, ``failed`` (with the stage) or ``complete``, and lists the files the
run wrote.  At the start of a run the files of the earlier run (that list, and
``report.md``, ``report.html``, ``summary.json``) are removed, so a failed or killed
run never leaves an earlier run's report beside its own results; files the tool did
not write are kept.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from frictionlab import __version__
from frictionlab.config import load_dataclass, resolve_config, save_yaml
from frictionlab.errors import UserInputError
from frictionlab.estimates import write_estimate
from frictionlab.evaluation import Evaluation, evaluate, tracked_delays
from frictionlab.io.output_files import (
    MARKER,
    prepare_output_folder,
    recording_writes,
    write_text_atomic,
)
from frictionlab.io.record import Log
from frictionlab.io.writer import write_log
from frictionlab.models.parameters import StiffnessPoint, VehicleParameters
from frictionlab.run_settings import RunSettings
from frictionlab.runtime.modes import MODES
from frictionlab.simulator.api import simulate
from frictionlab.simulator.engine import truth_model_record
from frictionlab.simulator.settings import SimulatorSettings

Progress = Callable[[str, str, float], None]
"""``progress(stage, message, seconds)``, called once per finished stage."""

STAGES = ("setup", "simulate-id", "identify", "design", "codegen", "simulate-eval", "estimate",
          "evaluate", "report", "summary")
"""The stages of a run in order: ``setup`` (folders, configs) and ``summary`` (writing
``summary.json``) are not reported through ``progress``; a failure is attributed to
the stage running (``setup`` before the first, ``summary`` after ``report``)."""

RUN_STATUS = "run-status.json"
"""Status file of a run folder (``status``: running, failed or complete)."""

RUN_RESULTS = ("report.md", "report.html", "summary.json")
"""The results of a complete run: removed at the start of every run in the folder."""


def load_run_settings(name_or_path: str | None, quick: bool) -> RunSettings:
    """Run settings (a path or packaged name; default ``default`` or ``quick``)."""
    return load_dataclass(resolve_config(name_or_path or ("quick" if quick else "default"),
                                         "run"), RunSettings)


def truth_vehicle(base: VehicleParameters, f) -> VehicleParameters:
    """The base vehicle with the truth factors applied (tire, steering, K map)."""
    smap = tuple(StiffnessPoint(p.mu, p.K * f.stiffness) for p in base.longitudinal.stiffness_map)
    return replace(
        base, name=f"{base.name} (simulated truth)",
        tire=replace(base.tire, cp=base.tire.cp * f.cp, l=base.tire.l * f.l),
        steering=replace(base.steering, J_eff=base.steering.J_eff * f.J_eff,
                         b_eff=base.steering.b_eff * f.b_eff, k=base.steering.k * f.k,
                         coulomb_friction=base.steering.coulomb_friction * f.coulomb_friction),
        longitudinal=replace(base.longitudinal, stiffness_map=smap))


@dataclass(frozen=True)
class RunResult:
    """What a run produced (everything is also in ``out_dir``)."""

    out_dir: Path
    timings: tuple[tuple[str, float], ...]
    identified: VehicleParameters
    truth: VehicleParameters
    parameters: tuple[dict, ...]
    design: dict
    evaluations: dict  # (method, scenario) -> Evaluation
    summary: dict  # method -> aggregated metrics
    throughput: dict
    truth_model: dict = field(default_factory=dict)  # which truth tire was simulated
    identification_warnings: tuple[str, ...] = ()


def _stage(timings, report, name):
    class _Timer:
        def __enter__(self):
            started = getattr(report, "started", None)  # RunFolder.begin via run_pipeline
            if started is not None:
                started(name)
            self.t0 = time.perf_counter()
            return self

        def __exit__(self, *exc):
            if exc[0] is None:
                dt = time.perf_counter() - self.t0
                timings.append((name, dt))
                report(name, self.message, dt)

    t = _Timer()
    t.message = ""
    return t


class RunFolder:
    """A run folder and its ``run-status.json`` (see the module notes)."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.status: dict = {}
        self._written_paths: list[Path] | None = None

    @property
    def status_path(self) -> Path:
        """The status file."""
        return self.out / RUN_STATUS

    def start(self) -> None:
        """Claim the folder, remove the earlier run's files, mark the run ``running``.

        Raises
        ------
        OutputFolderError
            A non-empty folder frictionlab did not create (nothing in it is touched).
        """
        prepare_output_folder(self.out, "run")
        previous = self._read()
        stamps = previous.get("file_stamps")
        stamps = stamps if isinstance(stamps, dict) else {}
        stale = set(RUN_RESULTS) | {f for f in previous.get("files", []) if isinstance(f, str)}
        for rel in sorted(stale):
            self._remove(rel, stamps.get(rel))
        self.status = {"status": "running", "stage": STAGES[0], "stages_done": [],
                       "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                       "frictionlab_version": __version__, "error": None,
                       "previous_run": previous.get("status"), "files": [],
                       "file_stamps": {}}
        self._write()

    @contextlib.contextmanager
    def recording(self) -> Iterator[RunFolder]:
        """Context of the stages: every file written through the atomic writers inside it
        is the run's (:func:`frictionlab.io.output_files.recording_writes`); the list
        outlives the block, for the final status."""
        with recording_writes() as written:
            self._written_paths = written
            yield self

    def begin(self, stage: str) -> None:
        """Record the stage now running (a failure is attributed to it)."""
        self.status["stage"] = stage

    def finished(self, stage: str) -> None:
        """Record a finished stage (and the files written so far)."""
        self.status["stages_done"].append(stage)
        if stage in STAGES and STAGES.index(stage) + 1 < len(STAGES):
            self.status["stage"] = STAGES[STAGES.index(stage) + 1]
        self._write()

    def failed(self, exc: BaseException) -> str:
        """Record the failure of the current stage; returns the stage."""
        stage = self.status.get("stage", STAGES[0])
        text = str(exc) if not isinstance(exc, OSError) else (
            f"{exc.strerror or exc}" + (f": {exc.filename}" if exc.filename else ""))
        self.status.update(status="failed", failed_stage=stage,
                           error=f"{type(exc).__name__}: {text}" if text else type(exc).__name__,
                           finished=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
        with contextlib.suppress(OSError):  # a full disk must not hide the original error
            self._write()
        return stage

    def complete(self) -> None:
        """Mark the run complete."""
        self.status.update(status="complete", stage=None,
                           finished=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
        self._write()

    def _read(self) -> dict:
        try:
            data = json.loads(self.status_path.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError):
            return {}
        return data if isinstance(data, dict) else {}

    def _write(self) -> None:
        if self._written_paths is not None:
            self.status["files"], self.status["file_stamps"] = self._written()
        write_text_atomic(self.status_path, json.dumps(self.status, indent=2) + "\n", fsync=False)

    def _written(self) -> tuple[list[str], dict[str, list[int]]]:
        """The files this run wrote into the folder (not the build, marker or status), and
        the ``[size, mtime_ns]`` of each as written."""
        out = self.out.resolve()
        files: dict[str, list[int]] = {}
        for path in self._written_paths or ():
            try:
                rel = Path(path).resolve().relative_to(out)
                st = os.lstat(path)
            except (ValueError, OSError):
                continue  # outside the run folder, or already gone
            if not rel.parts or rel.parts[0] == "build" or rel.as_posix() in (MARKER, RUN_STATUS):
                continue
            files[rel.as_posix()] = [st.st_size, st.st_mtime_ns]
        return sorted(files), files

    def _remove(self, rel: str, stamp=None) -> None:
        """Remove a file of the earlier run (relative path inside the folder, not the build)
        -- only if it is as that run left it (``stamp`` = ``[size, mtime_ns]``): a file
        changed since is the user's."""
        parts = Path(rel).parts
        if (not parts or Path(rel).is_absolute() or ".." in parts or parts[0] == "build"
                or rel in (MARKER, RUN_STATUS)):
            return
        path = self.out.joinpath(*parts)
        with contextlib.suppress(OSError):
            if not (path.is_symlink() or path.is_file()):
                return
            if isinstance(stamp, list) and len(stamp) == 2:
                st = os.lstat(path)
                if [st.st_size, st.st_mtime_ns] != stamp:
                    return
            path.unlink()



def run_pipeline(base: VehicleParameters, sim: SimulatorSettings, out_dir: Path,
                 settings: RunSettings, progress: Progress | None = None,
                 design_progress: Callable[[Any], None] | None = None) -> RunResult:
    """Run every stage and write the run folder (see the module notes).

    ``design_progress`` receives every iteration of the gain search
    (:class:`frictionlab.design.search.SearchProgress`), as ``frictionlab design`` prints.

    The folder's ``run-status.json`` says ``running`` until the report and
    ``summary.json`` are written, then ``complete``; on any failure ``failed`` with the
    stage (also set as the attribute ``run_stage`` of the exception re-raised).

    Raises
    ------
    OutputFolderError
        ``out_dir`` is a non-empty folder frictionlab did not create.
    UserInputError
        Bad settings (unknown scenario, method, config name).
    FrictionlabFailure
        A stage failed (integrator, IPOPT, compiler).
    """
    _check_before_start(settings)
    folder = RunFolder(Path(out_dir))
    folder.start()
    report = progress or (lambda stage, msg, sec: None)

    def tracked(stage: str, message: str, seconds: float) -> None:
        folder.finished(stage)
        report(stage, message, seconds)

    tracked.started = folder.begin  # type: ignore[attr-defined]

    try:
        with folder.recording():
            result = _run_stages(base, sim, folder.out, settings, tracked, design_progress)
    except BaseException as exc:
        stage = folder.failed(exc)
        with contextlib.suppress(AttributeError, TypeError):
            exc.run_stage = stage  # type: ignore[attr-defined]
        raise
    folder.complete()
    return result


def _check_before_start(settings: RunSettings) -> None:
    """Refuse bad run settings before the folder is touched or any stage runs: unknown
    scenario names and configs that do not load (each is loaded again by its stage).

    Raises
    ------
    UserInputError
        Naming the scenario or the config file and key.
    """
    from frictionlab.design.settings import DesignSettings
    from frictionlab.identification.settings import IdentificationSettings
    from frictionlab.settings_files import load_estimator_settings
    from frictionlab.simulator.scenarios import scenario_names

    known = scenario_names()
    for name in (*settings.identification_scenarios, *settings.evaluation_scenarios):
        if name not in known:
            raise UserInputError(f"unknown scenario {name!r} in the run settings; known: "
                                 f"{', '.join(known)}")
    load_estimator_settings(settings.estimator_config)
    load_dataclass(resolve_config(settings.design_config, "design"), DesignSettings)
    load_dataclass(resolve_config(settings.identification_config, "identification"),
                   IdentificationSettings)


def _run_stages(base: VehicleParameters, sim: SimulatorSettings, out_dir: Path,
                settings: RunSettings, progress: Progress,
                design_progress: Callable[[Any], None] | None = None) -> RunResult:
    """The stages of :func:`run_pipeline` (the folder is claimed by the caller).

    Raises
    ------
    UserInputError
        Bad settings (unknown scenario, method, config name).
    FrictionlabFailure
        A stage failed (integrator, IPOPT, compiler).
    """
    from frictionlab.design.pipeline import run_design
    from frictionlab.design.settings import DesignSettings
    from frictionlab.identification.api import identify
    from frictionlab.identification.report import write_outputs
    from frictionlab.identification.settings import IdentificationSettings
    from frictionlab.runtime.api import METHODS, create_estimator
    from frictionlab.runtime.codegen import BuildInputs, ensure_build
    from frictionlab.settings_files import load_estimator_settings, load_paper_gains

    for m in settings.methods:
        if m not in METHODS:
            raise UserInputError(f"run settings: unknown method {m!r}; known {sorted(METHODS)}")
    report = progress or (lambda stage, msg, sec: None)
    out = Path(out_dir)
    for sub in ("configs", "logs/identification", "logs/evaluation", "identification",
                "design", "estimates", "metrics", "plots"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    timings: list[tuple[str, float]] = []
    sim = replace(sim, sensors=replace(sim.sensors, seed=settings.seed))
    truth = truth_vehicle(base, settings.truth)
    est_settings = load_estimator_settings(settings.estimator_config)
    if settings.lateral_channel is not None:
        est_settings = replace(est_settings, lateral_channel=settings.lateral_channel)
    id_settings = load_dataclass(resolve_config(settings.identification_config,
                                                "identification"), IdentificationSettings)
    # Two properties of the car that the vehicle file does not hold but a user knows (or
    # measures on the bench): the wheel spin inertia and the body's load-transfer lag.
    # Without them K is biased by the wheels' rotating mass (z of about -18).
    id_settings = replace(
        id_settings, tire=replace(id_settings.tire, load_lag=sim.truth.load_lag),
        longitudinal=replace(id_settings.longitudinal, wheel_inertia=sim.truth.wheel_inertia))
    design_settings = load_dataclass(resolve_config(settings.design_config, "design"),
                                     DesignSettings)
    for name, obj in (("base_vehicle", base), ("truth_vehicle", truth), ("simulator", sim),
                      ("run", settings), ("estimator", est_settings)):
        save_yaml(obj, out / "configs" / f"{name}.yaml", header=f"{name} used by this run")

    # 1. identification maneuvers on the truth
    with _stage(timings, report, "simulate-id") as st:
        id_logs = []
        for name in settings.identification_scenarios:
            res = simulate(truth, name, sim)
            write_log(res.log, out / "logs" / "identification" / f"{name}.csv")
            id_logs.append(Log.from_columns(
                dict(res.log), source=out / "logs" / "identification" / f"{name}.csv"))
        st.message = (f"{len(id_logs)} identification maneuvers "
                      f"({', '.join(settings.identification_scenarios)})")

    # 2. identify from the base vehicle
    with _stage(timings, report, "identify") as st:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            idres = identify(id_logs, base, id_settings)
        write_outputs(idres, out / "identification" / "identified.yaml",
                      report_dir=out / "identification")
        identified = idres.vehicle
        params = []
        brush_truth = truth_model_record(sim)["tire"] == "brush"
        k_logs = {f.estimates[0].value: f.name.split("[", 1)[1].rstrip("]")
                  for f in idres.fits if f.name.startswith("longitudinal_stiffness[")}
        for p in idres.parameters:
            # a Magic-Formula truth has no cp, l or K(mu): its vehicle file's are not truth
            tire_like = p.name.startswith(("tire.", "longitudinal.K["))
            true_val = _lookup(truth, p.name) if brush_truth or not tire_like else None
            params.append({"name": p.name, "estimate": p.value, "std_error": p.std_error,
                           "ci95": list(p.ci95) if p.ci95 else None, "truth": true_val,
                           "base": _lookup(base, p.name), "identifiable": p.identifiable,
                           "source": k_logs.get(p.value), "unit": p.unit})
        n_ok = sum(1 for p in params if p["identifiable"])
        st.message = f"{n_ok} parameters identified -> identification/identified.yaml"
        if idres.warnings:
            st.message += "; WARNING: " + "; ".join(idres.warnings)

    # 3. design gains for the identified vehicle
    with _stage(timings, report, "design") as st:
        paper_gains = load_paper_gains(design_settings)
        rng = None
        if settings.design_grid == "logs":
            from frictionlab.design.operating_range import operating_range

            rng = operating_range(id_logs, design_settings.operating_range,
                                  mu_floor=design_settings.mu_max)
        dres = run_design(identified, design_settings, design_progress,
                          paper_gains=paper_gains, operating_range=rng)
        gains = dres.gains
        save_yaml(gains, out / "design" / "gains.yaml",
                  header="gains designed by this run" if dres.outcome != "fallback" else
                  "Eq. 22 gains: the design of this run FELL BACK (design.fallback_reason)")
        from frictionlab.design.plots import plot_fig7

        fig7 = [str(Path(p).relative_to(out)) for p in
                plot_fig7(identified, dres.settings or design_settings, gains, out / "design",
                          paper_gains=paper_gains)]
        design = {"rs_fraction": dres.rs_fraction,
                  "rs_fraction_paper_gains": dres.rs_fraction_paper_gains,
                  "rs_fraction_unit_gains": dres.rs_fraction_unit_gains,
                  "gains": {k: getattr(gains, k) for k in ("p1", "k1", "k2", "k3", "k4")},
                  "l1_form": gains.l1_form, "plots": fig7, "wall_time_s": dres.wall_time,
                  "outcome": dres.outcome, "fallback_reason": dres.fallback_reason,
                  "settling_s": gains.metrics.get("settling_s"),
                  "settling_s_paper_gains": gains.metrics.get("settling_s_paper_gains"),
                  "notes": list(dres.notes), "notices": list(dres.notices),
                  "operating_range": rng.as_dict() if rng is not None else None,
                  "grid": rng.line() if rng is not None else
                  (f"the design config's grid (vx {min(design_settings.validation_grid.vx):g}-"
                   f"{max(design_settings.validation_grid.vx):g} m/s, mu <= "
                   f"{design_settings.mu_max:g})")}
        if dres.outcome == "fallback":
            st.message = (f"FELL BACK to the Eq. 22 gains (RS {dres.rs_fraction:.4f}) -> "
                          f"design/gains.yaml; why: {dres.fallback_reason}")
        elif dres.outcome == "compromise":
            st.message = (f"COMPROMISE: RS {dres.rs_fraction:.4f} vs paper "
                          f"{dres.rs_fraction_paper_gains:.4f} -> design/gains.yaml; "
                          f"{dres.fallback_reason}")
        else:
            st.message = (f"RS fraction designed {dres.rs_fraction:.4f} vs paper "
                          f"{dres.rs_fraction_paper_gains:.4f} -> design/gains.yaml")
        for n in (*dres.notes, *dres.notices):
            st.message += f"; notice: {n}"
        if rng is not None:
            st.message += f"; {rng.line()}"

    # 4. code generation
    with _stage(timings, report, "codegen") as st:
        build = ensure_build(BuildInputs(identified, gains, est_settings), out / "build")
        st.message = (f"{'reused' if build.reused else 'built'} {build.library.name} "
                      f"(RK4 sub-steps {build.manifest['substeps']['n_sub']})"
                      + (f"; notice: {build.notice}" if build.notice else ""))

    # 5. evaluation maneuvers on the truth
    with _stage(timings, report, "simulate-eval") as st:
        eval_logs, truths = {}, {}
        for name in settings.evaluation_scenarios:
            res = simulate(truth, name, sim)
            write_log(res.log, out / "logs" / "evaluation" / f"{name}.csv")
            eval_logs[name] = res.log
            truths[name] = res.truth
        st.message = f"{len(eval_logs)} evaluation maneuvers"

    # 6. estimate with every method
    estimates: dict = {}
    throughput: dict = {}
    with _stage(timings, report, "estimate") as st:
        for method in settings.methods:
            (out / "estimates" / method).mkdir(exist_ok=True)
            est = create_estimator(identified, gains, est_settings,
                                   backend="c" if method != "ekf" else "casadi",
                                   build_dir=out / "build", method=method)
            with est:
                n_total, t_total = 0, 0.0
                for name, log in eval_logs.items():
                    est.reset()
                    t0 = time.perf_counter()
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        r = est.run(log)
                    t_total += time.perf_counter() - t0
                    n_total += len(r.t)
                    estimates[method, name] = r
                    write_estimate(r, out / "estimates" / method / f"{name}.csv")
            throughput[method] = {"samples": n_total, "seconds": t_total,
                                  "samples_per_s": n_total / max(t_total, 1e-12),
                                  "backend": "c" if method != "ekf" else "casadi"}
        rate = throughput.get("integrated", {}).get("samples_per_s", 0.0)
        st.message = (f"{len(settings.methods)} methods x {len(eval_logs)} maneuvers; "
                      f"integrated C {rate:,.0f} samples/s")

    # 7. evaluate
    with _stage(timings, report, "evaluate") as st:
        evaluations: dict = {}
        for (method, name), r in estimates.items():
            ev = evaluate(r.t, r.mu_hat, r.mode_names, eval_logs[name], identified.a,
                          r.alpha_f_hat, MODES, truth=truths[name],
                          mu_std=getattr(r, "mu_std", None))
            evaluations[method, name] = ev
            write_text_atomic(out / "metrics" / f"{method}__{name}.json",
                    json.dumps(ev.as_dict(), indent=2) + "\n")
        summary = _summarise(evaluations, settings)
        write_text_atomic(out / "metrics" / "summary.json", json.dumps(summary, indent=2) + "\n")
        st.message = "; ".join(
            f"{m}: err {s['mean_steady_state_error']:.3f}, delay "
            + ("-" if s["mean_delay"] is None else f"{s['mean_delay']:.2f} s")
            + f", untracked {s['untracked_changes']}/{s['changes']}"
            for m, s in summary.items())

    # 8. report
    with _stage(timings, report, "report") as st:
        from frictionlab.report import write_report

        result = RunResult(out, tuple(timings), identified, truth, tuple(params), design,
                           evaluations, summary, throughput, truth_model_record(sim),
                           idres.warnings)
        files = write_report(result, eval_logs, truths, estimates, settings,
                             idres_plots=sorted((out / "identification").glob("*.png")))
        st.message = f"{', '.join(str(Path(f).name) for f in files)}"
    timings_final = tuple(timings)
    payload = {
        "frictionlab_version": __version__, "casadi_version": ca.__version__,
        "python": platform.python_version(), "base_vehicle": base.name,
        "truth_model": truth_model_record(sim),
        "parameters": list(params), "design": design, "summary": summary,
        "lateral_channel": est_settings.lateral_channel or "observer",
        "throughput": throughput, "timings_s": dict(timings_final),
        "evaluations": {f"{m}/{s}": ev.as_dict() for (m, s), ev in evaluations.items()},
    }
    write_text_atomic(out / "summary.json", json.dumps(payload, indent=2, default=float) + "\n")
    return replace(result, timings=timings_final)


def _lookup(veh: VehicleParameters, dotted: str):
    """The value of an identified quantity in a vehicle record (None if it has none)."""
    if dotted == "tire.cp_l2":
        return veh.tire.cp * veh.tire.l**2
    if dotted.startswith("longitudinal.K[mu="):
        mu = float(dotted.split("=")[1].rstrip("]"))
        smap = veh.longitudinal.stiffness_map
        return float(np.interp(mu, [p.mu for p in smap], [p.K for p in smap]))
    obj = veh
    for part in dotted.split("."):
        if "[" in part or not hasattr(obj, part):
            return None
        obj = getattr(obj, part)
    return float(obj) if isinstance(obj, (int, float)) else None


def _summarise(evaluations: dict[tuple[str, str], Evaluation], settings: RunSettings) -> dict:
    """Per method: mean steady-state error over all patches, mean and max delay over the
    tracked surface changes of every evaluation maneuver, and the changes never tracked
    (the Fig. 23a comparison); ``mean_delay`` is None when no change was tracked."""
    out = {}
    for method in settings.methods:
        errs, delays, untracked, changes = [], [], 0, 0
        for (m, _), ev in evaluations.items():
            if m != method:
                continue
            errs += [p.steady_state_error for p in ev.patches]
            d, u = tracked_delays(ev.patches)
            delays += d
            untracked += u
            changes += len(d) + u
        out[method] = {"mean_steady_state_error": float(np.mean(errs)) if errs else float("nan"),
                       "max_steady_state_error": float(np.max(errs)) if errs else float("nan"),
                       "mean_delay": float(np.mean(delays)) if delays else None,
                       "max_delay": float(np.max(delays)) if delays else None,
                       "untracked_changes": untracked, "patches": len(errs),
                       "changes": changes}
    return out
