"""Reading a job's YAML file: any file a user points at is read into plain data or refused in
one line (too large, not UTF-8, not YAML, nested too deeply), never a traceback; and what is
wrong with the data, field by field.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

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


def describe_errors(error: ValidationError) -> str:
    """One line per validation error, each starting with the dotted field path."""
    lines = []
    for item in error.errors():
        path = ""
        for part in item["loc"]:
            path += f"[{part}]" if isinstance(part, int) else f".{part}" if path else str(part)
        message = item["msg"].removeprefix("Value error, ")
        if item["type"] == "missing":
            message = "is required"
        elif item["type"] == "extra_forbidden":
            message = "unknown key"
        lines.append(f"{path or 'config'}: {message}")
    return "\n".join(lines)
