"""One exception root: every frictionlab error is a user input or a failure, and the CLI
maps the branch to the exit code (``frictionlab/errors.py``, ``docs/architecture.md``)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

from frictionlab import cli
from frictionlab.commands import inspect as inspect_cmd
from frictionlab.config import ConfigError
from frictionlab.errors import FrictionlabError, FrictionlabFailure, UserInputError
from frictionlab.io.input_files import InputFileError
from frictionlab.io.output_files import OutputFolderError
from frictionlab.logs import LogError, MissingColumnError
from frictionlab.runtime.native import LibraryMismatchError, LibraryModifiedError
from frictionlab.simulator.engine import SimulationError

PACKAGES = ("frictionlab", "frictionlab.models", "frictionlab.identification",
            "frictionlab.design", "frictionlab.runtime")


def _modules() -> list[str]:
    names = []
    for package in PACKAGES:
        pkg = importlib.import_module(package)
        names.append(package)
        names += [m.name for m in pkgutil.walk_packages(pkg.__path__, f"{package}.")]
    return sorted(set(names))


def _error_classes() -> dict[str, type[BaseException]]:
    """Every exception class defined in the package (not warnings, not interrupts such as
    the CLI's SIGTERM ``Terminated(KeyboardInterrupt)``, not private helpers that never
    leave their module), by qualified name."""
    found: dict[str, type[BaseException]] = {}
    for name in _modules():
        module = importlib.import_module(name)
        for obj in vars(module).values():
            if (inspect.isclass(obj) and issubclass(obj, BaseException)
                    and not issubclass(obj, (Warning, KeyboardInterrupt))
                    and obj.__module__.split(".")[0] == "frictionlab"
                    and not obj.__name__.startswith("_")):
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return found


ERRORS = _error_classes()


def test_the_known_errors_are_found():
    for cls in (ConfigError, LogError, MissingColumnError, InputFileError, OutputFolderError,
                LibraryMismatchError, LibraryModifiedError, SimulationError, UserInputError,
                FrictionlabFailure, FrictionlabError):
        assert cls in ERRORS.values(), cls


@pytest.mark.parametrize("name", sorted(ERRORS))
def test_every_error_has_one_root_and_exactly_one_branch(name):
    cls = ERRORS[name]
    assert issubclass(cls, FrictionlabError)
    if cls is FrictionlabError:
        return
    assert issubclass(cls, UserInputError) != issubclass(cls, FrictionlabFailure), name


def test_the_branches_keep_the_builtin_types():
    assert issubclass(UserInputError, ValueError)
    assert issubclass(FrictionlabFailure, RuntimeError)
    for cls in (ConfigError, LogError, LibraryMismatchError, OutputFolderError):
        assert issubclass(cls, UserInputError)
    assert issubclass(MissingColumnError, KeyError)  # the Mapping protocol of a Log
    for cls in (LibraryModifiedError, SimulationError):  # a tampered build is no user input
        assert issubclass(cls, FrictionlabFailure)


USER_INPUT = [
    ConfigError("v.yaml", "tire.cp", "must be > 0, got -3.0"),
    LogError("non-finite value (NaN)", "d.csv", column="vx", rows=(3, 3)),
    UserInputError("--out: directory x does not exist"),
    LibraryMismatchError("build: a build for other configs"),
]
FAILURES = [
    FrictionlabFailure("IPOPT did not converge"),
    SimulationError("CVODES failed at t = 3 s"),
    LibraryModifiedError("build/x.so: sha256 differs from manifest.json"),
]


def _run_raising(monkeypatch, exc: BaseException, capsys) -> tuple[int, str]:
    def run(args):
        raise exc

    monkeypatch.setattr(inspect_cmd, "run", run)  # the parser binds it when it is built
    code = cli.main(["inspect", "some.csv"])
    return code, capsys.readouterr().err


@pytest.mark.parametrize("exc", USER_INPUT, ids=lambda e: type(e).__name__)
def test_the_cli_exits_2_on_user_input(monkeypatch, capsys, exc):
    code, err = _run_raising(monkeypatch, exc, capsys)
    assert code == cli.EXIT_USAGE == 2
    assert err == f"frictionlab inspect: error: {exc}\n"
    assert "Traceback" not in err


@pytest.mark.parametrize("exc", FAILURES, ids=lambda e: type(e).__name__)
def test_the_cli_exits_1_on_a_failure(monkeypatch, capsys, exc):
    code, err = _run_raising(monkeypatch, exc, capsys)
    assert code == cli.EXIT_FAILURE == 1
    assert err == f"frictionlab inspect: failed: {exc}\n"


def test_the_cli_exits_130_on_an_interrupt(monkeypatch, capsys):
    code, err = _run_raising(monkeypatch, KeyboardInterrupt(), capsys)
    assert code == 130 and err == "frictionlab inspect: interrupted\n"


@pytest.mark.parametrize("exc", [ValueError("a bug"), KeyError("k"), RuntimeError("bug")])
def test_anything_else_is_a_bug_and_propagates(monkeypatch, capsys, exc):
    with pytest.raises(type(exc)):
        _run_raising(monkeypatch, exc, capsys)
