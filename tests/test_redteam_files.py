"""User folders and data: nothing the tool did not create is deleted or overwritten.

Build and run folders carry a marker; foreign non-empty folders are refused; outputs
equal to inputs are refused; failed and interrupted writes leave no temporary file; a
failed run says so and never shows an earlier run's report; native builds follow the
documented policy (tampered library refused, missing manifest rebuilt with a notice in
the tool's own folder, compiler-free reuse, malformed manifests are clear errors).
Report and plot folders are owned folders too; an existing single-file output is replaced
only if it is the tool's own (signature, header or columns) or with --overwrite; an
existing build folder is filled in place, never replaced; a modified library is a failure
(exit 1) whether it is loaded or rebuilt.
The test run's shared C build (``estimator_lib``) plus two small rebuilds; the rest copies
it or fakes the compiler.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import threading
import time
from pathlib import Path

import pytest
from runtime_support import GAINS, inputs

from frictionlab.cli import main
from frictionlab.errors import FrictionlabFailure, UserInputError
from frictionlab.output_files import (
    MARKER,
    TMP_TAG,
    OutputFolderError,
    atomic_file,
    prepare_output_folder,
    read_marker,
    write_text_atomic,
)
from frictionlab.runtime import codegen
from frictionlab.runtime.api import Estimator
from frictionlab.runtime.native import LibraryMismatchError, NativeEstimator


@pytest.fixture(scope="module")
def lib(estimator_lib) -> Path:
    """The default build the whole test run shares (conftest.py); read-only."""
    return estimator_lib


@pytest.fixture(scope="module")
def log_csv(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("rtf_log") / "d.csv"
    assert main(["simulate", "--scenario", "combined", "--out", str(path)]) == 0
    return path


def _temps(folder: Path) -> list[str]:
    """Temporary entries of the tool anywhere below ``folder``."""
    return [str(p) for p in folder.rglob(f"*{TMP_TAG}*")]


def _copy_build(lib: Path, dest: Path) -> Path:
    shutil.copytree(lib, dest)
    return dest


def _user_folder(root: Path) -> Path:
    p = root / "p"
    (p / "sub").mkdir(parents=True)
    (p / "thesis.tex").write_text("x\n")
    return p


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(f.relative_to(folder)): f.read_bytes() for f in sorted(folder.rglob("*"))
            if f.is_file()}


# ---- foreign folders are refused and untouched -----------------------------------------


def test_codegen_refuses_a_foreign_folder(tmp_path, capsys):
    p = _user_folder(tmp_path)
    assert main(["codegen", "--out", str(p)]) == 2
    err = capsys.readouterr().err
    assert str(p) in err and "not empty" in err and "Traceback" not in err
    assert (p / "thesis.tex").read_text() == "x\n" and (p / "sub").is_dir()
    assert sorted(os.listdir(p)) == ["sub", "thesis.tex"]
    assert _temps(tmp_path) == []


def test_estimate_lib_refuses_a_foreign_folder(tmp_path, log_csv, capsys):
    p = _user_folder(tmp_path)
    out = tmp_path / "e.csv"
    assert main(["estimate", str(log_csv), "--lib", str(p), "--out", str(out)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert sorted(os.listdir(p)) == ["sub", "thesis.tex"] and not out.exists()


def test_run_refuses_a_foreign_folder(tmp_path, capsys):
    p = _user_folder(tmp_path)
    assert main(["run", "--quick", "--out", str(p)]) == 2
    err = capsys.readouterr().err
    assert "not empty" in err and "frictionlab-out" in err
    assert sorted(os.listdir(p)) == ["sub", "thesis.tex"]


def test_run_out_dot_inside_a_project_keeps_its_build(tmp_path, monkeypatch, capsys):
    proj = tmp_path / "proj"
    (proj / "build").mkdir(parents=True)
    (proj / "build" / "x.o").write_bytes(b"\x7fELF")
    (proj / "setup.py").write_text("pass\n")
    before = _snapshot(proj)
    monkeypatch.chdir(proj)
    assert main(["run", "--quick", "--out", "."]) == 2
    assert _snapshot(proj) == before and not (proj / MARKER).exists()


@pytest.mark.parametrize("spelling", ["cwd", "dot"])
def test_codegen_out_cwd_is_refused(tmp_path, monkeypatch, spelling):
    p = _user_folder(tmp_path)
    monkeypatch.chdir(p)
    out = str(Path.cwd()) if spelling == "cwd" else "."
    assert main(["codegen", "--out", out]) == 2
    assert sorted(os.listdir(p)) == ["sub", "thesis.tex"]


def test_a_run_folder_is_not_a_build_folder(tmp_path):
    run = prepare_output_folder(tmp_path / "r", "run")
    (run / "notes.txt").write_text("mine")
    with pytest.raises(OutputFolderError, match="run folder, not a build folder"):
        codegen.ensure_build(inputs(), run)
    assert (run / "notes.txt").read_text() == "mine"


def test_prepare_output_folder_marks_new_and_empty_folders(tmp_path):
    assert read_marker(prepare_output_folder(tmp_path / "new", "run"))["kind"] == "run"
    (tmp_path / "empty").mkdir()
    assert read_marker(prepare_output_folder(tmp_path / "empty", "run"))["kind"] == "run"
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputFolderError, match="is a file"):
        prepare_output_folder(tmp_path / "f", "run")


# ---- outputs equal to inputs ---------------------------------------------------------


def test_estimate_out_equal_to_the_log_is_refused(tmp_path, log_csv, capsys):
    log = tmp_path / "x.csv"
    shutil.copy(log_csv, log)
    before = log.read_bytes()
    for out in (log, tmp_path / "sub" / ".." / "x.csv"):
        (tmp_path / "sub").mkdir(exist_ok=True)
        assert main(["estimate", str(log), "--out", str(out)]) == 2
    (tmp_path / "link.csv").symlink_to(log)
    assert main(["estimate", str(tmp_path / "link.csv"), "--out", str(log)]) == 2
    assert "never overwrites an input" in capsys.readouterr().err
    assert log.read_bytes() == before


def test_outputs_equal_to_a_config_are_refused(tmp_path, log_csv):
    from frictionlab.config import resolve_config

    veh = tmp_path / "v.yaml"
    shutil.copy(resolve_config("jaguar_s_type", "vehicles"), veh)
    before = veh.read_bytes()
    assert main(["identify", str(log_csv), "--vehicle", str(veh), "--out", str(veh)]) == 2
    assert main(["design", "--vehicle", str(veh), "--out", str(veh)]) == 2
    est = tmp_path / "e.csv"
    est.write_text("t,mu_hat,alpha_f_hat,mode,mu_lower\n")
    assert main(["evaluate", str(est), "--log", str(log_csv), "--json", str(est)]) == 2
    assert veh.read_bytes() == before and est.read_text().startswith("t,mu_hat")


# ---- temporary files: named as such, beside the target, removed on failure ---------


@pytest.mark.parametrize("exc", [ValueError("boom"), KeyboardInterrupt()])
def test_a_failing_writer_leaves_the_target_and_no_temp_file(tmp_path, exc):
    target = tmp_path / "t.csv"
    target.write_text("old\n")
    with pytest.raises(type(exc)):
        with atomic_file(target, "w") as fh:
            fh.write("half")
            (tmp,) = set(os.listdir(tmp_path)) - {"t.csv"}  # beside the target, named so
            assert tmp.startswith(f".t.csv{TMP_TAG}")
            raise exc
    assert target.read_text() == "old\n" and os.listdir(tmp_path) == ["t.csv"]


def test_interrupted_estimate_log_yaml_and_plot_writes_leave_no_temp(tmp_path, monkeypatch,
                                                                    log_csv):
    import csv

    import matplotlib.pyplot as plt
    import numpy as np

    from frictionlab.config import load_gains, save_yaml
    from frictionlab.estimates import write_estimate
    from frictionlab.io import writer
    from frictionlab.logs import write_log
    from frictionlab.plots import save_figure
    from frictionlab.runtime.api import EstimateResult

    def interrupt(*a, **k):
        raise KeyboardInterrupt

    r = EstimateResult(*(np.zeros(3) for _ in range(5)))
    with monkeypatch.context() as m:
        m.setattr(csv, "writer", lambda fh: type("W", (), {"writerow": interrupt})())
        with pytest.raises(KeyboardInterrupt):
            write_estimate(r, tmp_path / "est.csv")
    with monkeypatch.context() as m:
        m.setattr(writer, "_write_csv", interrupt)
        with pytest.raises(KeyboardInterrupt):
            write_log({"t": [0.0, 1.0]}, tmp_path / "log.csv")
    with monkeypatch.context() as m:
        m.setattr(os, "replace", interrupt)
        with pytest.raises(KeyboardInterrupt):
            save_yaml(load_gains(), tmp_path / "g.yaml")
    fig = plt.figure()
    with monkeypatch.context() as m:
        m.setattr(fig, "savefig", interrupt)
        with pytest.raises(KeyboardInterrupt):
            save_figure(fig, tmp_path / "f.png")
    assert os.listdir(tmp_path) == []


def test_an_interrupted_build_leaves_no_temp_folder(tmp_path, monkeypatch):
    def interrupt(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(codegen, "build", interrupt)
    with pytest.raises(KeyboardInterrupt):
        codegen.ensure_build(inputs(), tmp_path / "b")
    assert os.listdir(tmp_path) == []


def test_full_disk_is_a_clear_failure_without_temp_files(tmp_path, monkeypatch, capsys):
    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    out = tmp_path / "x.csv"
    assert main(["simulate", "--scenario", "combined", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "No space left on device" in err and str(out) in err and "Traceback" not in err
    assert os.listdir(tmp_path) == []


def test_read_only_output_folder_is_a_clear_failure(tmp_path, monkeypatch, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() == 0:  # root ignores permissions: refuse writes below ro as the OS would
        real_open, real_mkdir = os.open, os.mkdir

        def guarded(real):
            def call(path, *a, **k):
                if str(path).startswith(str(ro)):
                    raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(path))
                return real(path, *a, **k)
            return call

        monkeypatch.setattr(os, "open", guarded(real_open))
        monkeypatch.setattr(os, "mkdir", guarded(real_mkdir))
    else:
        ro.chmod(0o500)
    try:
        for argv in (["simulate", "--scenario", "combined", "--out", str(ro / "x.csv")],
                     ["codegen", "--out", str(ro / "b")],
                     ["run", "--quick", "--out", str(ro / "r")]):
            assert main(argv) == 1, argv
            err = capsys.readouterr().err
            assert "Permission denied" in err and "Traceback" not in err, err
    finally:
        ro.chmod(0o700)
    assert os.listdir(ro) == []


def test_stale_temps_are_cleaned_only_when_they_match_the_pattern(tmp_path):
    old = time.time() - 7200
    stale = tmp_path / f".x.csv{TMP_TAG}0123abcd"
    young = tmp_path / f".x.csv{TMP_TAG}4567cdef"
    legacy = tmp_path / ".x.csv.abcdefgh"  # mkstemp-like: maybe the user's, never touched
    other = tmp_path / f".y.csv{TMP_TAG}89abcdef"
    for p in (stale, young, legacy, other):
        p.write_text("leftover")
    for p in (stale, legacy, other):
        os.utime(p, (old, old))
    write_text_atomic(tmp_path / "x.csv", "t\n")
    assert not stale.exists() and young.exists() and legacy.exists() and other.exists()


# ---- native builds: policy --------------------------------------------------------------


def test_tampered_library_is_refused_and_kept(lib, tmp_path, log_csv, capsys):
    copy = _copy_build(lib, tmp_path / "b")
    so = copy / json.loads((copy / "manifest.json").read_text())["library"]["file"]
    data = bytearray(so.read_bytes())
    data[-10] ^= 0xFF
    so.write_bytes(bytes(data))
    with pytest.raises(FrictionlabFailure, match="library modified after build"):
        codegen.ensure_build(inputs(), copy)
    assert main(["codegen", "--gains", GAINS, "--out", str(copy)]) == 1
    assert main(["estimate", str(log_csv), "--gains", GAINS, "--lib", str(copy),
                 "--out", str(tmp_path / "e.csv")]) == 1
    err = capsys.readouterr().err
    assert err.count("library modified after build") == 2 and "--lib" in err
    assert so.read_bytes() == bytes(data) and not (tmp_path / "e.csv").exists()


@pytest.mark.slow
def test_missing_manifest_policy(lib, tmp_path):
    # the tool's own folder (marker): rebuilt, with a notice
    own = _copy_build(lib, tmp_path / "own")
    (own / "manifest.json").unlink()
    (own / "notes.txt").write_text("mine")
    info = codegen.ensure_build(inputs(), own)
    assert not info.reused and "manifest.json is missing" in info.notice
    assert (own / "notes.txt").read_text() == "mine"
    assert codegen.inspect_build(own, inputs().key()).state == "match"
    # a folder without marker or manifest: refused, untouched
    bare = _copy_build(lib, tmp_path / "bare")
    (bare / "manifest.json").unlink()
    (bare / MARKER).unlink()
    before = _snapshot(bare)
    with pytest.raises(OutputFolderError, match="no frictionlab build"):
        codegen.ensure_build(inputs(), bare)
    assert _snapshot(bare) == before
    # the runtime never loads a folder without manifest
    with pytest.raises(LibraryMismatchError, match="manifest"):
        NativeEstimator(bare, inputs().key())
    assert _temps(tmp_path) == []


@pytest.mark.slow
def test_a_build_for_other_configs_is_rebuilt_keeping_other_files(lib, tmp_path):
    folder = _copy_build(lib, tmp_path / "b")
    (folder / "notes.txt").write_text("mine")
    (folder / "mine").mkdir()
    other = inputs("paper_eq22")
    info = codegen.ensure_build(other, folder)
    assert not info.reused and "another gains config" in info.notice
    assert (folder / "notes.txt").read_text() == "mine" and (folder / "mine").is_dir()
    assert json.loads((folder / "manifest.json").read_text())["build_key"] == other.key()
    assert _temps(tmp_path) == []


@pytest.mark.parametrize("text", ['"a string"', "[1, 2]", "null", "{not json",
                                  '{"build_key": "x", "library": null}',
                                  '{"build_key": "x", "library": ["libx.so"]}',
                                  '{"build_key": 3, "library": {}}'])
def test_malformed_manifests_are_clear_errors(lib, tmp_path, log_csv, capsys, text):
    folder = _copy_build(lib, tmp_path / "b")
    (folder / "manifest.json").write_text(text)
    before = _snapshot(folder)
    with pytest.raises(LibraryMismatchError, match="manifest"):
        codegen.ensure_build(inputs(), folder)
    with pytest.raises(LibraryMismatchError, match="manifest"):
        NativeEstimator(folder, inputs().key())
    assert main(["codegen", "--gains", GAINS, "--out", str(folder)]) == 2
    assert main(["estimate", str(log_csv), "--gains", GAINS, "--lib", str(folder),
                 "--out", str(tmp_path / "e.csv")]) == 2
    err = capsys.readouterr().err
    assert "manifest" in err and "Traceback" not in err and "AttributeError" not in err
    assert _snapshot(folder) == before


def test_a_matching_manifest_missing_keys_is_a_clear_error(lib, tmp_path):
    folder = _copy_build(lib, tmp_path / "b")
    m = json.loads((folder / "manifest.json").read_text())
    del m["functions"]
    (folder / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(LibraryMismatchError, match="malformed manifest.*functions"):
        codegen.ensure_build(inputs(), folder)


def test_a_prebuilt_library_loads_without_a_compiler(lib, tmp_path, log_csv, monkeypatch):
    shipped = _copy_build(lib, tmp_path / "shipped")

    def no_compiler():
        raise FrictionlabFailure("no C compiler found")

    monkeypatch.setattr(codegen, "find_compiler", no_compiler)
    monkeypatch.setenv("PATH", str(tmp_path / "empty-bin"))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    # the key does not depend on the compiler: a cc build is a gcc build is no-compiler build
    assert inputs().key("/usr/bin/cc") == inputs().key("gcc") == inputs().key()
    out = tmp_path / "e.csv"
    assert main(["estimate", str(log_csv), "--gains", GAINS, "--lib", str(shipped),
                 "--out", str(out)]) == 0
    assert out.exists()
    i = inputs()
    with Estimator(i.vehicle, i.gains, i.settings, "c", build_dir=shipped) as est:
        assert est.build.reused and est.build.notice == ""


# ---- concurrent builds ------------------------------------------------------------------


def _fake_toolchain(monkeypatch, lib: Path, n_threads: int):
    """generate/build that copy the module's build (each library slightly different) and
    meet at a barrier before publishing, so that the publications race."""
    m = json.loads((lib / "manifest.json").read_text())
    barrier = threading.Barrier(n_threads, timeout=30)

    def generate(inp, folder, prefix=codegen.PREFIX):
        folder = Path(folder)
        for name in m["sources"]:
            shutil.copy(lib / name, folder / name)
        return codegen.GeneratedSource(folder, (f"{prefix}_step.c", f"{prefix}_batch.c"),
                                       f"{prefix}.h", tuple(m["layout"]["memory"]),
                                       tuple(m["initial_memory"]), m["substeps"])

    def build(src, prefix=codegen.PREFIX):
        out = src.folder / codegen.library_name(prefix)
        # bytes after the end of an ELF file are ignored by the loader
        out.write_bytes((lib / m["library"]["file"]).read_bytes()
                        + threading.current_thread().name.encode())
        barrier.wait()
        return out

    monkeypatch.setattr(codegen, "generate", generate)
    monkeypatch.setattr(codegen, "build", build)


@pytest.mark.parametrize("start", ["absent", "stale"])
def test_concurrent_builds_to_one_folder_end_with_a_valid_build(lib, tmp_path, monkeypatch,
                                                               start):
    folder = tmp_path / "b"
    if start == "stale":
        _copy_build(lib, folder)
        m = json.loads((folder / "manifest.json").read_text())
        m["build_key"] = "0" * 64
        (folder / "manifest.json").write_text(json.dumps(m))
        (folder / "notes.txt").write_text("mine")
    n = 3
    _fake_toolchain(monkeypatch, lib, n)
    results, errors = [], []

    def work():
        try:
            results.append(codegen.ensure_build(inputs(), folder))
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, name=f"t{i}") for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert errors == [] and len(results) == n
    key = inputs().key()
    assert codegen.inspect_build(folder, key).state == "match"
    with NativeEstimator(folder, key) as nat:
        assert nat.n_mem == len(nat.manifest["layout"]["memory"])
    if start == "stale":
        assert (folder / "notes.txt").read_text() == "mine"
    assert sorted(os.listdir(tmp_path)) == ["b"]


# ---- run folders: complete or saying they are not ----------------------------------


def _earlier_run(folder: Path) -> None:
    prepare_output_folder(folder, "run")
    files = ["report.md", "report.html", "summary.json", "design/gains.yaml"]
    for rel in files:
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        (folder / rel).write_text("from the earlier run\n")
    (folder / "run-status.json").write_text(json.dumps({"status": "complete", "files": files}))
    (folder / "notes.txt").write_text("mine")  # the user's: not listed, kept


def test_a_failing_run_removes_the_earlier_report_and_names_its_stage(tmp_path, monkeypatch,
                                                                      capsys):
    from frictionlab import pipeline
    from frictionlab.simulator.engine import SimulationError

    def spin(*a, **k):
        raise SimulationError("scenario 'steady_state': the vehicle spun out")

    out = tmp_path / "run"
    _earlier_run(out)
    monkeypatch.setattr(pipeline, "simulate", spin)
    assert main(["run", "--quick", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "error: run failed in stage simulate-id" in err and "spun out" in err
    assert "Traceback" not in err
    for rel in ("report.md", "report.html", "summary.json", "design/gains.yaml"):
        assert not (out / rel).exists(), rel
    assert (out / "notes.txt").read_text() == "mine"
    status = json.loads((out / "run-status.json").read_text())
    assert status["status"] == "failed" and status["failed_stage"] == "simulate-id"
    assert "spun out" in status["error"] and status["previous_run"] == "complete"
    assert "configs/run.yaml" in status["files"] and "notes.txt" not in status["files"]


@pytest.mark.slow
def test_an_interrupted_run_says_so(tmp_path, monkeypatch, capsys):
    import frictionlab.identification.api as id_api

    def interrupt(*a, **k):
        raise KeyboardInterrupt

    out = tmp_path / "run"
    _earlier_run(out)
    monkeypatch.setattr(id_api, "identify", interrupt)
    assert main(["run", "--quick", "--out", str(out)]) == 130
    status = json.loads((out / "run-status.json").read_text())
    assert status["status"] == "failed" and status["failed_stage"] == "identify"
    assert status["stages_done"] == ["simulate-id"]
    assert "logs/identification/steady_state.csv" in status["files"]
    assert not (out / "report.html").exists()
    # the next run removes what this one wrote (it is listed), and keeps the user's file
    monkeypatch.setattr("frictionlab.pipeline.simulate", interrupt)
    assert main(["run", "--quick", "--out", str(out)]) == 130
    assert not (out / "logs/identification/steady_state.csv").exists()
    assert (out / "notes.txt").read_text() == "mine"


def test_a_run_folder_without_status_is_still_the_tools(tmp_path):
    from frictionlab.pipeline import RunFolder

    out = tmp_path / "run"
    _earlier_run(out)
    (out / "run-status.json").unlink()
    (out / "report.md").write_text("stale")
    folder = RunFolder(out)
    folder.start()
    assert not (out / "report.md").exists() and (out / "notes.txt").exists()
    assert json.loads((out / "run-status.json").read_text())["status"] == "running"


def test_an_output_folder_error_is_a_user_input_error():
    assert issubclass(OutputFolderError, UserInputError)


# ---- report and plot folders: owned folders like build and run folders ---------------------


def test_identify_report_refuses_a_foreign_folder_before_fitting(tmp_path, log_csv, capsys):
    p = _user_folder(tmp_path)
    out = tmp_path / "id.yaml"
    assert main(["identify", str(log_csv), "--vehicle", "jaguar_s_type", "--out", str(out),
                 "--report", str(p)]) == 2
    err = capsys.readouterr().err
    assert "--report" in err and "not empty" in err and str(p / "report") in err
    assert "reading" not in err  # refused before any log was read
    assert sorted(os.listdir(p)) == ["sub", "thesis.tex"] and not out.exists()


def test_design_plot_refuses_a_foreign_folder_and_reuses_its_own(tmp_path, monkeypatch,
                                                                capsys):
    import frictionlab.commands.design as design_cmd
    import frictionlab.design.plots as design_plots
    from frictionlab.config import load_gains

    calls = []

    def fake_design(vehicle, settings, progress=None, paper_gains=None, **_):
        calls.append(1)
        return type("R", (), {"gains": load_gains(GAINS), "rs_fraction": 0.5,
                              "rs_fraction_paper_gains": 0.4,
                              "rs_fraction_unit_gains": 0.3, "wall_time": 0.0,
                              "outcome": "designed", "fallback_reason": "",
                              "settings": None, "notes": (), "notices": (),
                              "header": lambda self: "designed (test stand-in)"})()

    def fake_plot(vehicle, settings, gains, folder, paper_gains=None):
        return [write_text_atomic(Path(folder) / "fig7_alpha_plane.png", "png")]

    monkeypatch.setattr(design_cmd, "run_design", fake_design)
    monkeypatch.setattr(design_plots, "plot_fig7", fake_plot)
    p = _user_folder(tmp_path)
    gains = tmp_path / "g.yaml"
    argv = ["design", "--vehicle", "jaguar_s_type", "--out", str(gains), "--plot"]
    assert main([*argv, str(p)]) == 2
    assert "not empty" in capsys.readouterr().err and calls == []  # before the design
    assert sorted(os.listdir(p)) == ["sub", "thesis.tex"] and not gains.exists()
    plots = tmp_path / "plots"
    for _ in range(2):  # a folder (and a gains file) the tool wrote is reused
        assert main([*argv, str(plots)]) == 0
    assert read_marker(plots)["kind"] == "plots" and len(calls) == 2
    assert main([*argv, str(tmp_path / "rep")]) == 0
    assert main(["design", "--vehicle", "jaguar_s_type", "--out", str(gains), "--plot",
                 str(plots / ".." / "rep")]) == 0
    # the kinds do not mix: a build or run folder is no plots folder
    prepare_output_folder(tmp_path / "r", "run")
    (tmp_path / "r" / "x").write_text("x")
    assert main([*argv, str(tmp_path / "r")]) == 2
    assert "run folder, not a plots folder" in capsys.readouterr().err


@pytest.mark.slow
def test_identify_twice_reuses_its_outputs_and_refuses_edited_ones(tmp_path, capsys):
    log = tmp_path / "s.csv"
    assert main(["simulate", "--scenario", "steady_state", "--out", str(log)]) == 0
    out, rep = tmp_path / "id.yaml", tmp_path / "rep"
    argv = ["identify", str(log), "--vehicle", "jaguar_s_type", "--only", "tire",
            "--out", str(out), "--report", str(rep)]
    assert main(argv) == 0
    assert read_marker(rep)["kind"] == "report" and (rep / "report.md").is_file()
    first = out.read_text()
    assert first.startswith("# written by frictionlab ") and ": vehicle file; digest" in first
    assert main(argv) == 0  # its own YAML, JSON and report folder: replaced
    capsys.readouterr()
    # an edited identified vehicle is the user's work now
    out.write_text(out.read_text().replace("mass:", "mass:  "))
    edited = out.read_bytes()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"{out} exists and was not written by frictionlab; choose another --out or pass " \
           "--overwrite" in err and "reading" not in err
    assert out.read_bytes() == edited
    # so is an edited report.json beside it
    out.write_text(first)  # the tool's again: unchanged since it was written
    js = tmp_path / "id.report.json"
    data = json.loads(js.read_text())
    data["notes"].append("my note")
    js.write_text(json.dumps(data))
    assert main(argv) == 2
    assert str(js) in capsys.readouterr().err and "my note" in js.read_text()


# ---- single-file outputs: replaced only if they are the tool's own -----------------------


def test_estimate_out_refuses_a_foreign_file_and_replaces_its_own(tmp_path, lib, log_csv,
                                                                  capsys):
    b = _copy_build(lib, tmp_path / "b")
    out = tmp_path / "e.csv"
    out.write_text("t,mu\n0,1\n")  # the user's: not an estimate of the tool
    argv = ["estimate", str(log_csv), "--gains", GAINS, "--lib", str(b), "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"{out} exists and was not written by frictionlab; choose another --out or pass " \
           "--overwrite" in err and "library" not in err  # refused before anything ran
    assert out.read_text() == "t,mu\n0,1\n"
    # five pinned columns only (an estimate file for `evaluate` made by hand): not the tool's
    out.write_text("t,mu_hat,alpha_f_hat,mode,mu_lower\n0,1,0,lateral,0\n")
    assert main(argv) == 2
    assert main([*argv, "--overwrite"]) == 0
    assert out.read_text().startswith(
        "t,mu_hat,alpha_f_hat,mode,mu_lower,rejected,mu_std,beta_hat\n")
    assert main(argv) == 0  # the tool's own estimate: replaced without --overwrite
    assert _temps(tmp_path) == []


@pytest.mark.slow
def test_simulate_replaces_its_own_logs_and_plots_only(tmp_path, capsys):
    csv, pq, png = tmp_path / "d.csv", tmp_path / "d.parquet", tmp_path / "d.png"
    for out in (csv, pq):  # the README's session, twice
        for _ in range(2):
            argv = ["simulate", "--scenario", "combined", "--out", str(out)]
            assert main([*argv, "--plot", str(png)] if out == csv else argv) == 0
    capsys.readouterr()
    real = "t,vx,ax,ay,r,delta,tau_s,tau_m,mu_ref\n0,20,0,0,0,0,0,0,1\n"  # a real log: refused
    for foreign in (real, "my notes\n"):
        csv.write_text(foreign)
        assert main(["simulate", "--scenario", "combined", "--out", str(csv)]) == 2
        assert "not written by frictionlab" in capsys.readouterr().err
        assert csv.read_text() == foreign
    import pyarrow as pa
    import pyarrow.parquet as papq

    papq.write_table(pa.table({"t": [0.0], "vx": [1.0]}), pq)
    assert main(["simulate", "--scenario", "combined", "--out", str(pq)]) == 2
    csv.unlink()
    import matplotlib.pyplot as plt

    plt.figure().savefig(png)  # a PNG of the user's (matplotlib, not frictionlab)
    before = png.read_bytes()
    assert main(["simulate", "--scenario", "combined", "--out", str(csv), "--plot",
                 str(png)]) == 2
    assert "--plot" in capsys.readouterr().err and not csv.exists()
    assert png.read_bytes() == before
    assert main(["simulate", "--scenario", "combined", "--out", str(csv), "--plot", str(png),
                 "--overwrite"]) == 0
    assert png.read_bytes() != before


def test_evaluate_json_is_signed_and_an_edited_one_refused(tmp_path, lib, log_csv, capsys):
    b = _copy_build(lib, tmp_path / "b")
    est = tmp_path / "e.csv"
    assert main(["estimate", str(log_csv), "--gains", GAINS, "--lib", str(b),
                 "--out", str(est)]) == 0
    js = tmp_path / "m.json"
    argv = ["evaluate", str(est), "--log", str(log_csv), "--json", str(js)]
    assert main(argv) == 0 and main(argv) == 0
    data = json.loads(js.read_text())
    assert data["written_by"]["kind"] == "evaluation" and "mean_steady_state_error" in data
    data["mean_steady_state_error"] = 0.0  # a "better" result typed in by hand
    js.write_text(json.dumps(data))
    capsys.readouterr()
    assert main(argv) == 2
    assert f"{js} exists and was not written by frictionlab; choose another --json" in \
        capsys.readouterr().err
    assert json.loads(js.read_text())["mean_steady_state_error"] == 0.0
    js.write_text('{"mine": 1}')
    assert main(argv) == 2 and main([*argv, "--overwrite"]) == 0
    assert "written_by" in json.loads(js.read_text())


@pytest.mark.slow
def test_links_fifos_and_folders_are_never_taken_as_the_tools(tmp_path, capsys):
    own = tmp_path / "own.csv"
    assert main(["simulate", "--scenario", "combined", "--out", str(own)]) == 0
    link = tmp_path / "link.csv"
    link.symlink_to(own)
    before = own.read_bytes()
    assert main(["simulate", "--scenario", "combined", "--out", str(link)]) == 2
    assert "is a symbolic link" in capsys.readouterr().err
    assert main(["simulate", "--scenario", "combined", "--seed", "7", "--out", str(link),
                 "--overwrite"]) == 0
    assert not link.is_symlink() and own.read_bytes() == before  # the link replaced, not its target
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    (tmp_path / "dir.csv").mkdir()
    for target, what in ((fifo, "not a regular file"), (tmp_path / "dir.csv", "is a folder")):
        assert main(["simulate", "--scenario", "combined", "--out", str(target),
                     "--overwrite"]) == 2
        assert what in capsys.readouterr().err
    assert fifo.exists() and (tmp_path / "dir.csv").is_dir()


def test_signatures_detect_edits(tmp_path):
    from frictionlab.output_files import json_kind, sign_json, sign_text, text_kind

    for d in (tmp_path,):
        p = Path(d) / "x.yaml"
        p.write_text(sign_text("# note\na: 1\n", "gains"))
        assert text_kind(p) == "gains"
        p.write_bytes(p.read_bytes().replace(b"\n", b"\r\n"))  # line ends are no edit
        assert text_kind(p) == "gains"
        p.write_text(p.read_text() + "# my comment\n")
        assert text_kind(p) is None
        p.write_text("# written by frictionlab 0.1.0: gains file; digest 0123456789abcdef\na: 1\n")
        assert text_kind(p) is None
        j = Path(d) / "x.json"
        j.write_text(json.dumps(sign_json({"a": [1.5, None], "b": "x"}, "evaluation"), indent=4))
        assert json_kind(j) == "evaluation"
        j.write_text(json.dumps(json.loads(j.read_text()), separators=(",", ":")))  # layout only
        assert json_kind(j) == "evaluation"
        data = json.loads(j.read_text())
        data["a"][0] = 2.5
        j.write_text(json.dumps(data))
        assert json_kind(j) is None


# ---- build folders: filled in place, never replaced -------------------------------------


@pytest.mark.parametrize("start", ["empty", "stale"])
def test_an_existing_build_folder_is_filled_in_place(lib, tmp_path, monkeypatch, start):
    folder = tmp_path / "b"
    if start == "empty":
        folder.mkdir()
    else:
        _copy_build(lib, folder)
        m = json.loads((folder / "manifest.json").read_text())
        m["build_key"] = "0" * 64
        (folder / "manifest.json").write_text(json.dumps(m))
        (folder / "notes.txt").write_text("mine")
    ino = os.stat(folder).st_ino
    _fake_toolchain(monkeypatch, lib, 1)
    monkeypatch.chdir(folder)  # a shell inside the folder
    info = codegen.ensure_build(inputs(), folder)
    assert not info.reused and os.stat(folder).st_ino == ino
    assert "manifest.json" in os.listdir(".")  # the shell's folder is the build, not a deleted one
    assert codegen.inspect_build(folder, inputs().key()).state == "match"
    assert read_marker(folder)["kind"] == "build"
    if start == "stale":
        assert (folder / "notes.txt").read_text() == "mine" and "another" in info.notice
    assert sorted(os.listdir(tmp_path)) == ["b"]


def test_an_interrupted_fill_leaves_no_build_that_is_taken(lib, tmp_path, monkeypatch):
    folder = tmp_path / "b"
    folder.mkdir()
    (folder / MARKER).write_text(json.dumps({"tool": "frictionlab", "kind": "build"}))
    _fake_toolchain(monkeypatch, lib, 1)
    real_replace = os.replace

    def interrupt_at_manifest(src, dst):
        if Path(dst) == folder / "manifest.json":
            raise KeyboardInterrupt
        return real_replace(src, dst)

    with monkeypatch.context() as m:
        m.setattr(os, "replace", interrupt_at_manifest)
        with pytest.raises(KeyboardInterrupt):
            codegen.ensure_build(inputs(), folder)
    assert not (folder / "manifest.json").exists() and read_marker(folder)["kind"] == "build"
    assert sorted(os.listdir(tmp_path)) == ["b"]  # no temporary folder left
    with pytest.raises(LibraryMismatchError, match="manifest"):
        NativeEstimator(folder, inputs().key())
    info = codegen.ensure_build(inputs(), folder)  # the tool's folder: rebuilt, with a notice
    assert "manifest.json is missing" in info.notice
    assert codegen.inspect_build(folder, inputs().key()).state == "match"


def test_a_modified_library_is_a_failure_when_loaded_too(lib, tmp_path, log_csv, capsys):
    from frictionlab.runtime.native import LibraryModifiedError

    copy = _copy_build(lib, tmp_path / "b")
    so = copy / json.loads((copy / "manifest.json").read_text())["library"]["file"]
    so.write_bytes(so.read_bytes() + b"x")
    with pytest.raises(LibraryModifiedError, match="library modified after build") as loaded:
        NativeEstimator(copy, inputs().key())
    with pytest.raises(LibraryModifiedError) as built:
        codegen.ensure_build(inputs(), copy)
    assert str(loaded.value) == str(built.value)
    assert isinstance(loaded.value, FrictionlabFailure)
    assert not isinstance(loaded.value, UserInputError)
    assert main(["codegen", "--gains", GAINS, "--out", str(copy)]) == 1


@pytest.mark.slow
def test_files_the_user_saves_during_a_run_are_not_the_runs(tmp_path, monkeypatch):
    """A run lists exactly what it wrote: a file saved into the folder while it runs, or
    one whose modification time lies in the future, is the user's and survives reruns;
    so does a run output the user edited afterwards."""
    import frictionlab.identification.api as id_api

    out = tmp_path / "run"
    _earlier_run(out)
    future = out / "future.txt"
    future.write_text("precious")
    os.utime(future, (time.time() + 86400, time.time() + 86400))

    def user_saves_then_interrupt(*a, **k):
        (out / "during.txt").write_text("notes taken during the run")
        (out / "logs" / "copy.md").write_text("a copy")
        raise KeyboardInterrupt

    monkeypatch.setattr(id_api, "identify", user_saves_then_interrupt)
    assert main(["run", "--quick", "--out", str(out)]) == 130
    status = json.loads((out / "run-status.json").read_text())
    listed = set(status["files"])
    assert "logs/identification/steady_state.csv" in listed
    assert not {"during.txt", "logs/copy.md", "future.txt", "notes.txt"} & listed
    edited = out / "logs" / "identification" / "steady_state.csv"
    edited.write_text(edited.read_text() + "\n")  # the user edits a run output
    assert main(["run", "--quick", "--out", str(out)]) == 130
    for rel in ("during.txt", "logs/copy.md", "future.txt", "notes.txt"):
        assert (out / rel).exists(), rel
    # the edited output was not removed by the clean-up (this run then rewrote it)
    assert edited.exists()


@pytest.mark.slow
def test_sigterm_cleans_up_like_ctrl_c(tmp_path):
    """``kill``/``timeout`` send SIGTERM: the temporary build folder is removed and the
    command exits 143 with one line (a fake compiler that sleeps keeps it busy)."""
    import signal
    import subprocess
    import sys

    slow_cc = tmp_path / "slowcc"
    slow_cc.write_text("#!/bin/sh\nsleep 30\n")
    slow_cc.chmod(0o755)
    out = tmp_path / "b"
    env = dict(os.environ, CC=str(slow_cc), FRICTIONLAB_CACHE=str(tmp_path / "cache"))
    proc = subprocess.Popen([sys.executable, "-m", "frictionlab.cli", "codegen", "--out",
                             str(out)], env=env, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and not any(p.name.startswith(".b.") for p in
                                             tmp_path.iterdir()):
        time.sleep(0.1)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "terminated" in err and "Traceback" not in err
    assert not [p.name for p in tmp_path.iterdir() if ".frictionlab-tmp-" in p.name]


def test_malformed_estimate_files_are_clear_errors(tmp_path, capsys):
    log = tmp_path / "d.csv"
    assert main(["simulate", "--scenario", "coast_down", "--out", str(log)]) == 0
    bad = tmp_path / "bad.csv"
    bad.write_bytes(b"\xff\xfe\x00garbage")
    assert main(["evaluate", str(bad), "--log", str(log)]) == 2
    assert "not UTF-8" in capsys.readouterr().err
    huge = tmp_path / "huge.csv"
    huge.write_text("t,mu_hat,alpha_f_hat,mode,mu_lower\n\"" + "x" * 200_000 + "\"\n")
    assert main(["evaluate", str(huge), "--log", str(log)]) == 2
    err = capsys.readouterr().err
    assert "not an estimate file" in err and "Traceback" not in err


def test_bad_run_settings_are_refused_before_the_folder_is_touched(tmp_path, capsys):
    from frictionlab.config import resolve_config

    text = resolve_config("quick", "run").read_text()
    bad = tmp_path / "bad-run.yaml"
    bad.write_text(text.replace("evaluation_scenarios: [daily_driving, lateral_excitation]",
                                "evaluation_scenarios: [daily_driving, nosuch]"))
    out = tmp_path / "run"
    t0 = time.perf_counter()
    assert main(["run", "--run-config", str(bad), "--out", str(out)]) == 2
    assert time.perf_counter() - t0 < 10.0  # no stage ran
    assert "unknown scenario 'nosuch'" in capsys.readouterr().err
    assert not out.exists()
