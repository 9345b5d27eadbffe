"""Reading a job's YAML file: any file a user points at is read into plain data or refused in
one line (too large, not UTF-8, not YAML, nested too deeply), never a traceback; and what is
wrong with the data, field by field.
"""

from __future__ import annotations

import difflib
import types
import typing
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from pipeline.errors import ConfigError
from pipeline.locations import parse_location

__all__ = [
    "MAX_BYTES",
    "MAX_DEPTH",
    "MAX_NODES",
    "describe_errors",
    "read_config_file",
    "resolve_paths",
]

# A job is a few hundred bytes; these bound what a mistaken path (a store, a log) or a crafted
# file (YAML aliases: a list that holds itself, "billion laughs") can cost.
MAX_BYTES = 1 << 20
MAX_DEPTH = 16
MAX_NODES = 100_000


def read_config_file(path: Path) -> Any:
    """The YAML document in `path` as plain data; ConfigError naming the file otherwise."""
    try:
        with path.open("rb") as file:
            raw = file.read(MAX_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the config ({exc.strerror})") from None
    if len(raw) > MAX_BYTES:
        raise ConfigError(f"{path}: too large for a job config (over {MAX_BYTES:,} bytes)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})"
        ) from None
    try:
        data = yaml.safe_load(text)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        what = exc.problem or exc.context or "cannot be parsed"
        raise ConfigError(f"{path}: not valid YAML: {what}{where}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {' '.join(str(exc).split())}") from None
    except RecursionError:
        raise ConfigError(f"{path}: nested too deeply to be a job config") from None
    _check_size(path, data)
    return data


def _check_size(path: Path, data: Any) -> None:
    # Iterative, so that the check cannot overflow the stack, and bounded in depth and in nodes
    # visited, so that aliases (shared or self-referencing nodes) cannot make it run forever.
    stack, nodes = [(data, 1)], 0
    while stack:
        item, depth = stack.pop()
        nodes += 1
        if depth > MAX_DEPTH:
            raise ConfigError(
                f"{path}: nested too deeply to be a job config (over {MAX_DEPTH} levels)"
            )
        if nodes > MAX_NODES:
            raise ConfigError(f"{path}: too many values for a job config (over {MAX_NODES:,})")
        if isinstance(item, dict):
            stack += [(value, depth + 1) for value in item.values()]
        elif isinstance(item, list):
            stack += [(value, depth + 1) for value in item]


def resolve_paths(data: dict[str, Any], folder: Path) -> dict[str, Any]:
    """The config with its paths made absolute: the store (or its URL kept) and the scheduler
    file, `~` expanded and relative to the config's own folder.
    """
    cluster = data.get("cluster")
    if isinstance(cluster, dict) and isinstance(cluster.get("scheduler_file"), str):
        path = Path(cluster["scheduler_file"]).expanduser()
        data["cluster"] = cluster | {"scheduler_file": str(folder / path)}
    if isinstance(data.get("store"), str | Path):
        try:
            data["store"] = parse_location(data["store"], folder)
        except ValueError as exc:
            raise ConfigError(f"store: {exc}") from None
    elif "store" in data:
        raise ConfigError("store: must be a non-empty path or URL")
    return data


def describe_errors(error: ValidationError, model: type[BaseModel] | None = None) -> str:
    """One line per validation error, each starting with the dotted field path.

    With the `model` validated, an unknown key says which known key it was probably meant to
    be (`grid.resolutoin: unknown key; did you mean resolution?`), and the "is required" of
    that key is left out: it is the same mistake.
    """
    items = error.errors()
    meant = {
        (*item["loc"][:-1], close)
        for item in items
        if item["type"] == "extra_forbidden" and (close := _closest(model, item["loc"])) is not None
    }
    lines = []
    for item in items:
        if item["type"] == "missing" and tuple(item["loc"]) in meant:
            continue
        message = item["msg"].removeprefix("Value error, ")
        if item["type"] == "missing":
            message = "is required"
        elif item["type"] == "extra_forbidden":
            message = "unknown key" + _suggestion(model, item["loc"])
        lines.append(f"{_dotted(item['loc']) or 'config'}: {message}")
    return "\n".join(lines)


def _dotted(loc: tuple[int | str, ...]) -> str:
    path = ""
    for part in loc:
        path += f"[{part}]" if isinstance(part, int) else f".{part}" if path else str(part)
    return path


def _closest(model: type[BaseModel] | None, loc: tuple[int | str, ...]) -> str | None:
    known = _known_keys(model, loc[:-1]) if model is not None else None
    close = difflib.get_close_matches(str(loc[-1]), known or [], n=1, cutoff=0.6)
    return close[0] if close else None


def _suggestion(model: type[BaseModel] | None, loc: tuple[int | str, ...]) -> str:
    # "; did you mean X?" from the keys the section at loc[:-1] knows, else the keys themselves
    # (tests/test_config.py::test_an_unknown_key_suggests_the_known_key_it_resembles).
    close = _closest(model, loc)
    if close is not None:
        return f"; did you mean {close}?"
    known = _known_keys(model, loc[:-1]) if model is not None else None
    return f" (known: {', '.join(known)})" if known else ""


def _known_keys(model: type[BaseModel], loc: tuple[int | str, ...]) -> list[str] | None:
    # Walk the model along the error's location: a field's type, through Optional and the
    # values of a dict (a zoom's name) or a tuple's items, to the model that forbids the key.
    kinds: list[Any] = [model]
    for part in loc:
        kinds = [inner for kind in kinds for inner in _inside(kind, part)]
    models = [kind for kind in kinds if isinstance(kind, type) and issubclass(kind, BaseModel)]
    return list(models[0].model_fields) if models else None


def _inside(kind: Any, part: int | str) -> list[Any]:
    if isinstance(kind, type) and issubclass(kind, BaseModel):
        field = kind.model_fields.get(str(part))
        return [] if field is None else _unwrap(field.annotation)
    origin = typing.get_origin(kind)
    if origin is dict:
        return _unwrap(typing.get_args(kind)[1])
    if origin in (list, tuple):
        return [inner for arg in typing.get_args(kind) for inner in _unwrap(arg)]
    return []


def _unwrap(kind: Any) -> list[Any]:
    # Annotated[X, ...] -> X; X | None -> X, None.
    if typing.get_origin(kind) is typing.Annotated:
        return _unwrap(typing.get_args(kind)[0])
    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        return [inner for arg in typing.get_args(kind) for inner in _unwrap(arg)]
    return [kind]
