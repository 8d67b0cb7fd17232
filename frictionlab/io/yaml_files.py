"""YAML files <-> frozen dataclasses: load, validate and save (the generic part of the configs).

The records themselves live in the stages (:mod:`frictionlab.models.parameters`, the
settings of each stage); this module only knows how to turn a YAML file into one of
them (and back), driven by their type hints and field metadata. Packaged names
(``jaguar_s_type``) are resolved on top, by :mod:`frictionlab.config`.  Validation is driven by
the dataclass type hints and the field metadata declared there:

``gt`` / ``ge`` / ``lt`` / ``le``
    bounds of a number (also applied to every element of a ``tuple[float, ...]``),
``choices``
    allowed values of a string,
``min_items`` / ``max_items``
    length bounds of a ``tuple[X, ...]`` field,
``free_mapping``
    the field takes any mapping (stored read-only as :class:`types.MappingProxyType`)
    or null,
``unit`` / ``doc``
    used in messages.

A field with a default is optional.  After a record is built its
``cross_field_problems()`` method (if any) is called and the first problem is raised.
Every problem is reported as a :class:`ConfigError` naming the file and the dotted key,
for example::

    configs/vehicles/x.yaml: key 'tire.cp': must be > 0, got -3.0 (N/m^2)

Notes
-----
A file must be a regular file of at most :data:`~frictionlab.io.input_files.MAX_CONFIG_BYTES`
(1 MiB; :func:`frictionlab.io.input_files.read_bounded`). YAML aliases are limited
(:data:`MAX_YAML_ALIASES`, none recursive, expanding to at most :data:`MAX_YAML_NODES`
values) and nesting to :data:`MAX_YAML_DEPTH` levels (``_ConfigLoader``), so that a
"billion laughs" file or 5 000 nested brackets are a clear error, not a hang or a
``RecursionError``; messages quote at most a short, escaped excerpt of the file.

Files are parsed with PyYAML's safe loader, i.e. YAML 1.1: a number in exponent
notation needs a dot and a signed exponent to be read as a number (``1.65e+6``, not
``1.65e6``, which YAML 1.1 reads as a string).  Such strings are rejected with a hint
instead of being converted silently.  Duplicate keys in a mapping, which PyYAML would
silently resolve to the last value, are rejected as well.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import re
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar, Union

import yaml

from frictionlab.errors import UserInputError
from frictionlab.io.input_files import (
    MAX_CONFIG_BYTES,
    InputFileError,
    clip,
    excerpt,
    read_bounded,
)
from frictionlab.io.output_files import write_text_atomic

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable

    PathArg = str | os.PathLike[str] | Traversable
    """A file: a path, or a packaged resource from :func:`importlib.resources.files`."""

__all__ = [
    "MAX_YAML_ALIASES",
    "MAX_YAML_DEPTH",
    "MAX_YAML_NODES",
    "ConfigError",
    "dump_dataclass",
    "load_dataclass",
    "save_yaml",
]

T = TypeVar("T")

MAX_YAML_DEPTH = 32
"""Deepest nesting of mappings and lists in a config file (the packaged ones use 4)."""

MAX_YAML_ALIASES = 100
"""Most YAML aliases (``*name``) in a config file; none may be recursive."""

MAX_YAML_NODES = 100_000
"""Most values (scalars, lists, mappings) a config file's aliases may expand it to."""

_YAML11_FLOAT_HINT_RE = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$")


class ConfigError(UserInputError):
    """A configuration file that cannot be loaded or fails validation.

    Parameters
    ----------
    path : str
        The file, as given by the caller.
    key : str or None
        Dotted key of the offending value (``"tire.cp"``,
        ``"longitudinal.stiffness_map[1].K"``), or None for file-level problems.
    message : str
        What is wrong.

    Attributes
    ----------
    path : str
        As above.
    key : str or None
        As above.
    message : str
        The message without the file and key prefix.
    """

    def __init__(self, path: str, key: str | None, message: str) -> None:
        self.path = path
        self.key = key
        self.message = message
        shown_key = key if key is None or len(key) <= 120 else key[:117] + "..."
        shown_path = path if str(path).isprintable() else excerpt(str(path), 200)
        where = f"{shown_path}: key '{shown_key}': " if key else f"{shown_path}: "
        super().__init__(where + message)


# --------------------------------------------------------------------------- loading


def load_dataclass(path: PathArg, cls: type[T], *, section: str | None = None) -> T:
    """Load a YAML file into the frozen dataclass ``cls``, validating every value.

    Parameters
    ----------
    path : str, os.PathLike or importlib.resources.abc.Traversable
        The YAML file.
    cls : type
        A dataclass (fields typed ``float``, ``int``, ``str``, ``bool``, nested
        dataclasses, ``tuple[X, ...]``, ``X | None`` or ``Any``).
    section : str, optional
        Build ``cls`` from this top-level key of the file instead of from the whole
        file (other top-level keys are then ignored).  Error keys are prefixed with it.

    Returns
    -------
    object
        An instance of ``cls``.

    Raises
    ------
    ConfigError
        File missing or unreadable, not valid YAML, empty, top level not a mapping,
        or any missing / unknown / mistyped / out-of-bounds value, or a failed
        ``cross_field_problems()`` check.
    """
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise TypeError(f"cls must be a dataclass type, got {cls!r}")
    shown = str(path)
    data = _read_yaml(path, shown)
    prefix = ""
    if section is not None:
        if section not in data:
            raise ConfigError(shown, section, "missing key")
        data = data[section]
        prefix = section
    return _build(cls, data, _Ctx(shown), prefix)


def _read_bytes(path: PathArg, shown: str) -> bytes:
    """The file's bytes: a regular file of at most :data:`MAX_CONFIG_BYTES`."""
    if isinstance(path, str | os.PathLike):
        try:
            return read_bounded(path, MAX_CONFIG_BYTES, "config")
        except InputFileError as exc:
            problem = "file not found" if exc.problem == "no such file" else exc.problem
            raise ConfigError(shown, None, problem) from None
    try:  # a packaged resource (importlib.resources Traversable)
        with path.open("rb") as fh:
            raw = fh.read(MAX_CONFIG_BYTES + 1)
    except FileNotFoundError:
        raise ConfigError(shown, None, "file not found") from None
    except IsADirectoryError:
        raise ConfigError(shown, None, "is a directory, not a config file") from None
    except OSError as exc:
        raise ConfigError(shown, None, f"cannot read file ({exc.strerror or exc})") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(shown, None, f"is larger than the limit of "
                                       f"{MAX_CONFIG_BYTES >> 20} MiB for a config file")
    return raw


class _Refused(yaml.YAMLError):
    """A construct frictionlab configs do not accept (an alias, too deep a nesting)."""

    def __init__(self, problem: str, mark: yaml.Mark | None) -> None:
        super().__init__(problem)
        self.problem = problem
        self.problem_mark = mark


class _ConfigLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with bounded aliases and nesting.

    Checked while composing, before any node is built or walked: at most
    :data:`MAX_YAML_ALIASES` aliases, none recursive (``&m [*m]``), and mappings and
    lists nested at most :data:`MAX_YAML_DEPTH` levels deep (5 000 nested brackets fail
    at once instead of exhausting the recursion limit). :func:`_check_expansion` then
    bounds what the aliases expand to ("billion laughs").
    """

    _depth = 0
    _aliases = 0
    _open: frozenset[str] = frozenset()  # anchors of the collections being composed

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            self._aliases += 1
            where = f"alias *{event.anchor[:40]} at line {event.start_mark.line + 1}"
            if self._aliases > MAX_YAML_ALIASES:
                raise _Refused(f"more than {MAX_YAML_ALIASES} YAML aliases ({where}); write "
                               "the values out", event.start_mark)
            if event.anchor in self._open:
                raise _Refused(f"recursive YAML alias ({where}: inside its own anchor)",
                               event.start_mark)
            return super().compose_node(parent, index)
        if not self.check_event(yaml.MappingStartEvent, yaml.SequenceStartEvent):
            return super().compose_node(parent, index)
        event = self.peek_event()
        if self._depth >= MAX_YAML_DEPTH:
            raise _Refused(f"mappings and lists nested deeper than {MAX_YAML_DEPTH} levels "
                           f"(at line {event.start_mark.line + 1})", event.start_mark)
        self._depth += 1
        if event.anchor:
            self._open = self._open | {event.anchor}
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1
            if event.anchor:
                self._open = self._open - {event.anchor}


def _check_expansion(root: yaml.Node) -> None:
    """Refuse a document whose aliases expand it beyond :data:`MAX_YAML_NODES` nodes or
    :data:`MAX_YAML_DEPTH` levels (iterative, each distinct node visited once)."""
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        if id(node) in size:
            continue
        if isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        elif isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        else:
            children = []
        if not children_done:
            stack.append((node, True))
            stack.extend((c, False) for c in children if id(c) not in size)
            continue
        size[id(node)] = 1 + sum(size[id(c)] for c in children)
        depth[id(node)] = (1 + max((depth[id(c)] for c in children), default=0)
                           if isinstance(node, yaml.CollectionNode) else 0)
        mark = node.start_mark
        if size[id(node)] > MAX_YAML_NODES:
            raise _Refused(f"YAML aliases expand the document to more than {MAX_YAML_NODES} "
                           f"values (at line {mark.line + 1}); write the values out", mark)
        if depth[id(node)] > MAX_YAML_DEPTH:
            raise _Refused(f"YAML aliases nest mappings and lists deeper than "
                           f"{MAX_YAML_DEPTH} levels (at line {mark.line + 1})", mark)


def _read_yaml(path: PathArg, shown: str) -> dict[Any, Any]:
    raw = _read_bytes(path, shown)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(shown, None, f"not UTF-8 text ({exc.reason} at byte "
                                       f"{exc.start}); is this a YAML file?") from None
    try:
        loader = _ConfigLoader(text)
    except yaml.reader.ReaderError as exc:  # a control character: binary, not YAML
        raise ConfigError(shown, None, f"not a YAML text file: {clip(exc.reason, 80)} "
                                       f"(character {exc.position})") from None
    try:
        node = loader.get_single_node()
        if node is not None and loader._aliases:
            _check_expansion(node)
        data = loader.construct_document(node) if node is not None else None
        _check_duplicate_keys(node, shown, "")
    except _Refused as exc:
        raise ConfigError(shown, None, exc.problem) from None
    except yaml.YAMLError as exc:
        raise ConfigError(shown, None, _yaml_error_message(exc, text)) from None
    except RecursionError:
        raise ConfigError(shown, None, "nested too deeply to read") from None
    except ConfigError:
        raise
    except (ValueError, TypeError, OverflowError) as exc:  # e.g. int() of 5000 digits
        problem = ("a number with thousands of digits" if "digits" in str(exc)
                   else clip(str(exc)))
        raise ConfigError(shown, None, f"not valid YAML: {problem}") from None
    finally:
        loader.dispose()
    if data is None:
        raise ConfigError(shown, None, "file is empty (expected a mapping of keys)")
    if not isinstance(data, dict):
        raise ConfigError(shown, None,
                          f"top level must be a mapping of keys, got {_kind(data)}")
    return data


def _yaml_error_message(exc: yaml.YAMLError, text: str) -> str:
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    problem = clip(problem)
    if mark is None:
        return f"not valid YAML: {problem}"
    lines = text.splitlines()
    source = lines[mark.line].strip() if 0 <= mark.line < len(lines) else ""
    where = f"line {mark.line + 1}, column {mark.column + 1}"
    shown_line = f" in line {excerpt(source)}" if source else ""
    return f"not valid YAML at {where}: {problem}{shown_line}"


def _check_duplicate_keys(node: yaml.Node | None, shown: str, key: str) -> None:
    if isinstance(node, yaml.MappingNode):
        seen: dict[str, int] = {}
        for k_node, v_node in node.value:
            name = str(k_node.value) if isinstance(k_node, yaml.ScalarNode) else "?"
            sub = f"{key}.{name}" if key else name
            line = k_node.start_mark.line + 1
            if isinstance(k_node, yaml.ScalarNode) and name in seen:
                raise ConfigError(shown, sub,
                                  f"duplicate key (lines {seen[name]} and {line})")
            seen[name] = line
            _check_duplicate_keys(v_node, shown, sub)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _check_duplicate_keys(item, shown, f"{key}[{i}]")


@dataclasses.dataclass(frozen=True)
class _Ctx:
    path: str

    def error(self, key: str, message: str) -> ConfigError:
        return ConfigError(self.path, key or None, message)


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, int):
        return f"integer {excerpt(value, 40)}"
    if isinstance(value, float):
        return f"number {value!r}"
    if isinstance(value, str):
        return f"string {excerpt(value)}"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, list | tuple):
        return "a list"
    return type(value).__name__


def _build(cls: type[T], data: Any, ctx: _Ctx, prefix: str) -> T:
    if not isinstance(data, Mapping):
        raise ctx.error(prefix, f"expected a mapping of keys, got {_kind(data)}")
    fields = [f for f in dataclasses.fields(cls) if f.init]
    names = [f.name for f in fields]
    for k in data:
        if k not in names:
            text = str(k) if isinstance(k, str) else excerpt(k, 40)
            close = difflib.get_close_matches(text, names, n=1) if len(text) <= 100 else []
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise ctx.error(_join(prefix, text[:100]),
                            f"unknown key {excerpt(text, 60)} (expected one of: "
                            f"{', '.join(names)}){hint}")
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for f in fields:
        key = _join(prefix, f.name)
        if f.name not in data:
            if (f.default is dataclasses.MISSING
                    and f.default_factory is dataclasses.MISSING):
                raise ctx.error(key, f"missing key ({_describe(f.metadata)})")
            continue
        kwargs[f.name] = _convert(data[f.name], hints[f.name], f.metadata, ctx, key)
    try:
        obj = cls(**kwargs)
    except (TypeError, ValueError) as exc:  # e.g. a __post_init__ check
        raise ctx.error(prefix, str(exc)) from None
    check = getattr(obj, "cross_field_problems", None)
    if callable(check):
        for sub, message in check():
            raise ctx.error(_join(prefix, sub), message)
    return obj


def _describe(meta: Mapping[str, Any]) -> str:
    parts = [str(meta[k]) for k in ("doc", "unit") if meta.get(k) and meta.get(k) != "-"]
    return ", ".join(parts) if parts else "required"


def _convert(value: Any, tp: Any, meta: Mapping[str, Any], ctx: _Ctx, key: str) -> Any:
    if meta.get("free_mapping"):
        if value is None:
            return None
        if not isinstance(value, Mapping):
            raise ctx.error(key, f"expected a mapping or null, got {_kind(value)}")
        return types.MappingProxyType(dict(value))
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (Union, types.UnionType) and type(None) in args:
        if value is None:
            return None
        rest = [a for a in args if a is not type(None)]
        if len(rest) != 1:
            raise TypeError(f"unsupported annotation {tp!r} for {key}")
        return _convert(value, rest[0], meta, ctx, key)
    if tp is Any:
        return value
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return _build(tp, value, ctx, key)
    if origin is tuple:
        return _convert_tuple(value, tp, args, meta, ctx, key)
    if tp is float or tp is int:
        return _convert_number(value, tp, meta, ctx, key)
    if tp is bool:
        if not isinstance(value, bool):
            raise ctx.error(key, f"expected true or false, got {_kind(value)}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ctx.error(key, f"expected a string, got {_kind(value)}")
        choices = meta.get("choices")
        if choices is not None and value not in choices:
            raise ctx.error(key, f"must be one of: {', '.join(map(str, choices))}; "
                                 f"got {excerpt(value)}")
        return value
    raise TypeError(f"unsupported annotation {tp!r} for {key}")


def _convert_tuple(value: Any, tp: Any, args: tuple[Any, ...], meta: Mapping[str, Any],
                   ctx: _Ctx, key: str) -> tuple[Any, ...]:
    if len(args) != 2 or args[1] is not Ellipsis:
        raise TypeError(f"unsupported annotation {tp!r} for {key}: use tuple[X, ...]")
    if not isinstance(value, list):
        raise ctx.error(key, f"expected a list, got {_kind(value)}")
    lo, hi = meta.get("min_items"), meta.get("max_items")
    if lo is not None and len(value) < lo:
        raise ctx.error(key, f"must have at least {lo} item(s), got {len(value)}")
    if hi is not None and len(value) > hi:
        raise ctx.error(key, f"must have at most {hi} item(s), got {len(value)}")
    item_meta = {k: v for k, v in meta.items() if k not in ("min_items", "max_items")}
    return tuple(_convert(item, args[0], item_meta, ctx, f"{key}[{i}]")
                 for i, item in enumerate(value))


_BOUNDS = (
    ("gt", ">", lambda v, b: v > b),
    ("ge", ">=", lambda v, b: v >= b),
    ("lt", "<", lambda v, b: v < b),
    ("le", "<=", lambda v, b: v <= b),
)


def _convert_number(value: Any, tp: type, meta: Mapping[str, Any], ctx: _Ctx,
                    key: str) -> float | int:
    unit = meta.get("unit")
    unit_txt = f" ({unit})" if unit and unit != "-" else ""
    if isinstance(value, bool) or not isinstance(value, int | float):
        hint = ""
        if isinstance(value, str) and _YAML11_FLOAT_HINT_RE.match(value.strip()):
            hint = (" (YAML 1.1 reads exponent notation without a dot and a signed "
                    "exponent as a string: write e.g. 1.65e+6 or 1650000.0)")
        what = "an integer" if tp is int else "a number"
        raise ctx.error(key, f"expected {what}{unit_txt}, got {_kind(value)}{hint}")
    if tp is int:
        if not isinstance(value, int):
            raise ctx.error(key, f"expected an integer{unit_txt}, got {_kind(value)}")
        if not -(2**63) <= value < 2**63:
            raise ctx.error(key, f"must be a 64-bit integer{unit_txt}, got {_kind(value)}")
        num: float | int = value
    else:
        try:
            num = float(value)
        except OverflowError:  # an integer beyond float64 (e.g. 400 digits)
            raise ctx.error(key, f"must be a finite number{unit_txt}, got {_kind(value)} "
                                 "(beyond the float64 range)") from None
        if not math.isfinite(num):
            raise ctx.error(key, f"must be a finite number{unit_txt}, got {num!r}")
    for name, op, ok in _BOUNDS:
        bound = meta.get(name)
        if bound is not None and not ok(num, bound):
            raise ctx.error(key, f"must be {op} {bound:g}, got {excerpt(num, 40)}{unit_txt}")
    return num


# ------------------------------------------------------------------------- saving


def dump_dataclass(obj: Any) -> dict[str, Any]:
    """Convert a dataclass instance to plain data for :func:`yaml.safe_dump`.

    Nested dataclasses become dicts, tuples become lists, mappings (including
    :class:`types.MappingProxyType`) become dicts; optional fields (those with a
    default) whose value is None are omitted.

    Parameters
    ----------
    obj : dataclass instance

    Returns
    -------
    dict
        Keys in field order; loading the saved file gives back an equal record.
    """
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        raise TypeError(f"expected a dataclass instance, got {type(obj).__name__}")
    return typing.cast(dict[str, Any], _plain(obj))


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out: dict[str, Any] = {}
        for f in dataclasses.fields(value):
            v = getattr(value, f.name)
            optional = (f.default is not dataclasses.MISSING
                        or f.default_factory is not dataclasses.MISSING)
            if v is None and optional:
                continue
            out[f.name] = _plain(v)
        return out
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, float | int | str | bool) or value is None:
        return value
    if hasattr(value, "item") and callable(value.item):  # numpy scalar
        return _plain(value.item())
    if hasattr(value, "tolist") and callable(value.tolist):  # numpy array
        return _plain(value.tolist())
    raise TypeError(f"cannot write a {type(value).__name__} to YAML")


def save_yaml(obj: Any, path: str | os.PathLike[str], *, header: str | None = None) -> Path:
    """Write a dataclass instance or a mapping to a YAML file, atomically.

    The text goes to a temporary file in the target directory, which then replaces
    the target with :func:`os.replace`; readers never see a half-written file.

    Parameters
    ----------
    obj : dataclass instance or mapping
        Converted with :func:`dump_dataclass` (mappings element-wise alike).
    path : str or os.PathLike
        The target file; its directory must exist.
    header : str, optional
        Comment text written at the top of the file, each line prefixed with ``# ``.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        data: Any = dump_dataclass(obj)
    elif isinstance(obj, Mapping):
        data = _plain(obj)
    else:
        raise TypeError(f"expected a dataclass instance or a mapping, "
                        f"got {type(obj).__name__}")
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=False,
                          allow_unicode=True)
    if header:
        text = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines()) + text
    # a new file's mode is 0o666 minus the umask, like a normal open(); temp file removed
    # on any failure
    return write_text_atomic(Path(path), text)
