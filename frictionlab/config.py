"""Configs by name: the packaged YAML files and the loaders of vehicles and gains.

A command takes a config as a path or as the name of a packaged file
(``jaguar_s_type``, ``paper_eq22``): :func:`resolve_config` turns either into a file,
:func:`load_vehicle` and :func:`load_gains` load the two records every command needs.
This is the top layer (CLI, pipeline): the stages never resolve names, they get their
records passed in.

The generic YAML <-> dataclass loader and saver, its limits and :class:`ConfigError`
live in the base layer, :mod:`frictionlab.io.yaml_files`; they are re-exported here
(``from frictionlab.config import load_dataclass, save_yaml, ConfigError`` keeps
working).
"""

from __future__ import annotations

import os
import re
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

from frictionlab.errors import UserInputError
from frictionlab.io.yaml_files import (
    MAX_YAML_ALIASES,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
    ConfigError,
    dump_dataclass,
    load_dataclass,
    save_yaml,
)
from frictionlab.models.parameters import ObserverGains, VehicleParameters

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable

    PathArg = str | os.PathLike[str] | Traversable
    """A file: a path, or a packaged resource from :func:`importlib.resources.files`."""

__all__ = [
    "CONFIG_KINDS",
    "MAX_YAML_ALIASES",
    "MAX_YAML_DEPTH",
    "MAX_YAML_NODES",
    "ConfigError",
    "available_configs",
    "default_gains_path",
    "default_vehicle_path",
    "dump_dataclass",
    "load_dataclass",
    "load_gains",
    "load_vehicle",
    "resolve_config",
    "save_yaml",
]

CONFIG_KINDS = ("vehicles", "gains", "simulator", "design", "estimator", "identification", "run",
                "channel_maps")
"""Sub-folders of the packaged ``frictionlab.configs`` that :func:`resolve_config` knows."""

DEFAULT_VEHICLE = "jaguar_s_type"
"""Packaged vehicle of the paper (Table 1, Table 2)."""

DEFAULT_GAINS = "paper_eq22"
"""Packaged observer gains of the paper (Eq. 22)."""

_NAME_RE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


# ------------------------------------------------------------------ packaged files


def _packaged(kind: str) -> Traversable:
    if kind not in CONFIG_KINDS:
        raise UserInputError(f"kind must be one of {CONFIG_KINDS}, got {kind!r}")
    return resources.files("frictionlab.configs") / kind


def available_configs(kind: str) -> list[str]:
    """Names of the packaged configuration files of one kind.

    Parameters
    ----------
    kind : {'vehicles', 'gains'}
        Sub-folder of ``frictionlab.configs``.

    Returns
    -------
    list of str
        Sorted file names without the ``.yaml`` suffix.
    """
    folder = _packaged(kind)
    if not folder.is_dir():
        return []
    return sorted(p.name[: -len(".yaml")] for p in folder.iterdir()
                  if p.is_file() and p.name.endswith(".yaml"))


def resolve_config(name_or_path: PathArg, kind: str) -> Path | Traversable:
    """Turn a user argument into a configuration file: a path or a packaged name.

    Parameters
    ----------
    name_or_path : str, os.PathLike or Traversable
        An existing file, or the name of a packaged file (``"jaguar_s_type"``, with or
        without ``.yaml``).  An existing file takes precedence over a packaged name.
    kind : {'vehicles', 'gains'}
        Which packaged folder a name refers to.

    Returns
    -------
    pathlib.Path or Traversable
        The file to pass to :func:`load_dataclass`.  A path that is not a bare name is
        returned unchanged even if it does not exist, so that loading reports
        "file not found" for it.

    Raises
    ------
    ConfigError
        A bare name that is neither an existing file nor a packaged configuration.
    ValueError
        ``kind`` is not one of :data:`CONFIG_KINDS`.
    """
    folder = _packaged(kind)
    if not isinstance(name_or_path, str | os.PathLike):
        return name_or_path  # already a packaged resource
    text = os.fspath(name_or_path)
    path = Path(text)
    if path.is_file():
        return path
    if isinstance(name_or_path, str) and _NAME_RE.fullmatch(text):
        stem = text.removesuffix(".yaml")
        candidate = folder / f"{stem}.yaml"
        if candidate.is_file():
            return candidate
        if path.is_symlink() or path.exists():
            return path  # a directory, FIFO, device, dangling link: the loader says which
        known = ", ".join(available_configs(kind)) or "none"
        raise ConfigError(text, None, f"no such file, and no packaged {kind} "
                                      f"configuration of that name (packaged: {known})")
    return path


def default_vehicle_path() -> Path | Traversable:
    """The packaged vehicle of the paper, ``configs/vehicles/jaguar_s_type.yaml``."""
    return _packaged("vehicles") / f"{DEFAULT_VEHICLE}.yaml"


def default_gains_path() -> Path | Traversable:
    """The packaged observer gains of the paper, ``configs/gains/paper_eq22.yaml``."""
    return _packaged("gains") / f"{DEFAULT_GAINS}.yaml"


def load_vehicle(path: PathArg | None = None) -> VehicleParameters:
    """Load a vehicle file (``configs/vehicles/*.yaml``).

    Parameters
    ----------
    path : str, os.PathLike or Traversable, optional
        A file or the name of a packaged vehicle (see :func:`resolve_config`);
        default: :func:`default_vehicle_path`.

    Returns
    -------
    VehicleParameters

    Raises
    ------
    ConfigError
        See :func:`load_dataclass`.
    """
    src = default_vehicle_path() if path is None else resolve_config(path, "vehicles")
    return load_dataclass(src, VehicleParameters)


def load_gains(path: PathArg | None = None) -> ObserverGains:
    """Load an observer-gains file (``configs/gains/*.yaml``).

    Parameters
    ----------
    path : str, os.PathLike or Traversable, optional
        A file or the name of a packaged gains file (see :func:`resolve_config`);
        default: :func:`default_gains_path`.

    Returns
    -------
    ObserverGains

    Raises
    ------
    ConfigError
        See :func:`load_dataclass`.
    """
    src = default_gains_path() if path is None else resolve_config(path, "gains")
    return load_dataclass(src, ObserverGains)
