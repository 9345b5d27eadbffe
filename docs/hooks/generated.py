"""An mkdocs hook: the reference pages generated from the code when the site is built.

A page that holds `<!-- generated: cli -->` gets every command of the typer app (usage, help,
arguments and options with their defaults); one that holds `<!-- generated: job-schema -->` gets
the job file's sections as tables, from the pydantic models' JSON schema. So the reference
cannot drift from the code (tests/test_docs.py builds the site with --strict).
"""

from __future__ import annotations

import html
import json
from typing import Any


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    markers = {
        "<!-- generated: cli -->": cli_reference,
        "<!-- generated: job-schema -->": job_schema_reference,
    }
    for marker, generate in markers.items():
        if marker in markdown:
            markdown = markdown.replace(marker, generate())
    return markdown


def _cell(text: str) -> str:
    """Text safe inside a Markdown table cell."""
    return html.escape(" ".join(text.split()), quote=False).replace("|", "\\|")


def _code_cell(text: str) -> str:
    """Text as inline code inside a Markdown table cell: a code span needs no HTML escapes, and
    Python-Markdown's tables do not split a row at a pipe inside one."""
    return "`" + " ".join(text.split()) + "`"


def cli_reference() -> str:
    """Every command of `dpfractal`, in the order `--help` lists them."""
    import typer

    from pipeline.cli import app

    group = typer.main.get_command(app)
    root = group.context_class(group, info_name="dpfractal")
    out = []
    for name in group.list_commands(root):
        command = group.get_command(root, name)
        context = command.context_class(command, info_name=name, parent=root)
        usage = " ".join(command.collect_usage_pieces(context))
        out += [f"## `dpfractal {name}`", "", "```", f"dpfractal {name} {usage}", "```", ""]
        if command.help:
            out += [command.help.strip(), ""]
        rows = []
        for param in command.get_params(context):
            record = param.get_help_record(context)
            if record is None or param.name == "help":  # hidden, or the same everywhere
                continue
            names, help_text = record
            # The parser appends "  [default: ...]", "  [required]" or a range in brackets.
            help_text, _, notes = help_text.partition("  [")
            rows.append((names, help_text, notes.rstrip("]")))
        if rows:
            out += ["| argument or option | meaning | default, range |", "|---|---|---|"]
            out += [f"| {_code_cell(a)} | {_cell(b)} | {_cell(c)} |" for a, b, c in rows]
            out.append("")
        if command.epilog:
            # "Example:  dpfractal ...", as --help ends: shown as a command.
            label, _, example = command.epilog.strip().partition(":")
            out += [f"{label}:", "", "```", example.strip(), "```", ""]
    return "\n".join(out)


def _type(schema: dict[str, Any]) -> str:
    """A field's type, from its JSON schema, in a few words."""
    if "$ref" in schema:
        name = schema["$ref"].rsplit("/", 1)[-1]
        return f"[{name}](#{name.lower()})"  # its own table, below
    if "anyOf" in schema:
        return " or ".join(_type(x) for x in schema["anyOf"])
    if "enum" in schema:
        return " | ".join(json.dumps(x) for x in schema["enum"])
    if "const" in schema:
        return json.dumps(schema["const"])
    kind = schema.get("type", "any")
    if "format" in schema:
        return f"{kind} ({schema['format']})"
    if kind == "array":
        if "prefixItems" in schema:
            return "[" + ", ".join(_type(x) for x in schema["prefixItems"]) + "]"
        if "items" in schema:
            return f"list of {_type(schema['items'])}"
    if kind == "object" and "additionalProperties" in schema:
        extra = schema["additionalProperties"]
        return f"mapping of name to {_type(extra) if isinstance(extra, dict) else 'any'}"
    return kind


def _constraints(schema: dict[str, Any]) -> str:
    words = {
        "minimum": "≥",
        "exclusiveMinimum": ">",
        "maximum": "≤",
        "exclusiveMaximum": "<",
        "minLength": "length ≥",
    }
    found = [f"{word} {schema[key]}" for key, word in words.items() if key in schema]
    for option in schema.get("anyOf", []):
        found += [f"{word} {option[key]}" for key, word in words.items() if key in option]
    return ", ".join(found)


def _table(model: dict[str, Any]) -> list[str]:
    required = set(model.get("required", []))
    rows = ["| key | type | default | constraints |", "|---|---|---|---|"]
    for key, field in model.get("properties", {}).items():
        if key in required:
            default = "required"
        elif "default" in field:
            default = _code_cell(json.dumps(field["default"], ensure_ascii=False))
        else:
            default = ""
        kind, limits = _cell(_type(field)), _cell(_constraints(field))
        rows.append(f"| `{key}` | {kind} | {default} | {limits} |")
    return rows


def job_schema_reference() -> str:
    """The job's sections, one table per model, from `Job.model_json_schema()`."""
    from pipeline.config import Job

    schema = Job.model_json_schema(mode="validation")
    definitions = schema.get("$defs", {})
    out = ["## The job", ""]
    if schema.get("description"):
        out += [schema["description"].strip(), ""]
    out += _table(schema) + [""]
    for name, model in definitions.items():
        if "properties" not in model:
            continue
        out += [f"## `{name}`", ""]
        if model.get("description"):
            out += [model["description"].strip(), ""]
        out += _table(model) + [""]
    out += [
        '??? note "The JSON schema itself"',
        "    ```json",
        *("    " + line for line in json.dumps(schema, indent=2, ensure_ascii=False).splitlines()),
        "    ```",
        "",
    ]
    return "\n".join(out)
