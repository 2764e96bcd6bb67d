"""The scenario file's JSON Schema, generated from the one declaration of its keys.

:class:`~validation.loop.scenario.Scenario` and its section dataclasses declare every key: its
type (the annotation the door converts by), its default and, for a scalar with bounds, its range
(:func:`~validation.loop.scenario.ranged`); the formation generator's keys are declared in
:data:`validation.loop.formations.GENERATOR_SCHEMA`. :func:`json_schema` turns that into a JSON
Schema (draft 2020-12) for editors: a TOML editor that reads JSON Schemas (Even Better TOML, taplo:
``#:schema PATH`` on a file's first line) completes the keys and flags a typo or a value out of
range as the door would. ``validation/scenario.schema.json`` is this schema, written by
``python -m wingman.validation.loop.schema``; a test keeps the two equal. Cross-field rules (sizes,
the delay grid, the spanning tree) stay the door's alone.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import types
import typing
from importlib import resources
from typing import Any, Literal

from wingman.validation.loop.formations import GENERATOR_SCHEMA
from wingman.validation.loop.scenario import Range, Scenario

SCHEMA_FILE = "scenario.schema.json"  # in the validation package


def _type_schema(tp: Any) -> dict[str, Any]:
    """The JSON Schema of one annotation (the types ``scenario._convert`` accepts)."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):  # T | None: a file leaves the key out
        (inner,) = [a for a in args if a is not type(None)]
        return _type_schema(inner)
    if dataclasses.is_dataclass(tp):  # a section: a file sets any of its keys
        return _table(tp)
    if origin is Literal:
        return {"enum": list(args)}
    if origin is dict:
        return {"type": "object"} if not args else {
            "type": "object", "additionalProperties": _type_schema(args[1])
        }  # fmt: skip
    if tp is dict:
        return {"type": "object"}
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            item = args[0]  # an array of tables is given whole: its keys without default are due
            whole = dataclasses.is_dataclass(item)
            return {"type": "array", "items": _table(item, True) if whole else _type_schema(item)}
        return {
            "type": "array",
            "prefixItems": [_type_schema(a) for a in args],
            "minItems": len(args),
            "maxItems": len(args),
        }
    simple = {bool: "boolean", int: "integer", float: "number", str: "string"}
    if tp in simple:
        return {"type": simple[tp]}
    raise TypeError(f"no JSON Schema for the annotation {tp!r}")


def _bounds(r: Range) -> dict[str, Any]:
    return {
        "exclusiveMinimum" if r.open_lo else "minimum": r.lo,
        "exclusiveMaximum" if r.open_hi else "maximum": r.hi,
    }


def _table(cls: type, whole: bool = False) -> dict[str, Any]:
    """A table's keys, no other; a ``whole`` one (in an array) requires those without default."""
    hints = typing.get_type_hints(cls)
    props: dict[str, Any] = {}
    required = []
    for f in dataclasses.fields(cls):
        prop = _type_schema(hints[f.name])
        r = f.metadata.get("range")
        if r is not None:
            prop.update(_bounds(r))
            prop["description"] = f"in {r.text()}"
        if f.default is not dataclasses.MISSING and not isinstance(f.default, tuple | dict):
            prop["default"] = f.default
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            required.append(f.name)
        props[f.name] = prop
    out: dict[str, Any] = {"type": "object", "properties": props, "additionalProperties": False}
    if whole and required:
        out["required"] = required
    return out


def json_schema() -> dict[str, Any]:
    """The JSON Schema of a scenario file: its sections and keys, types, defaults and ranges.

    No section or key is required at the top: a file with ``base`` takes the rest from it.
    """
    top = _table(Scenario)
    for section, keys in GENERATOR_SCHEMA.items():  # shape, count, graph, gain: formations.py
        top["properties"][section]["properties"].update(keys)
    top["properties"] = {
        "base": {"type": "string", "description": "a built-in scenario's name or a file's path"},
        **top["properties"],
    }
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "Wingman scenario",
        **top,
    }


def _kind(prop: dict[str, Any]) -> str:
    if "enum" in prop:
        return " \\| ".join(json.dumps(v) for v in prop["enum"])
    if prop.get("type") == "array":
        if "prefixItems" in prop:
            return f"{len(prop['prefixItems'])} numbers"
        item = prop["items"]
        return "tables" if "properties" in item else f"array of {_kind(item)}"
    return prop.get("type", "any")


def _range(prop: dict[str, Any]) -> str:
    lo = (
        ("(", prop["exclusiveMinimum"])
        if "exclusiveMinimum" in prop
        else ("[", prop.get("minimum"))
    )
    hi = (
        (")", prop["exclusiveMaximum"])
        if "exclusiveMaximum" in prop
        else ("]", prop.get("maximum"))
    )
    if lo[1] is None and hi[1] is None:
        return ""
    return f"{lo[0]}{lo[1]:g}, {hi[1]:g}{hi[0]}" if hi[1] is not None else f"{lo[0]}{lo[1]:g}, ..)"


def markdown_table(schema: dict[str, Any] | None = None) -> str:
    """Every key as a Markdown table: key, type, default, range (docs/scenarios.md's)."""
    schema = schema or json_schema()
    rows = ["| key | type | default | range |", "|---|---|---|---|"]
    for section, prop in schema["properties"].items():
        keys = prop.get("properties")
        for key, sub in (keys or {section: prop}).items():
            value = sub.get("default")
            default = f"{value:.6g}" if isinstance(value, float) else json.dumps(value)
            default = default if "default" in sub else ""
            text = sub.get("description", "")
            bounds = text.removeprefix("in ") if text.startswith("in ") else _range(sub)
            name = f"{section}.{key}" if keys else section
            rows.append(f"| `{name}` | {_kind(sub)} | {default} | {bounds} |")
    return "\n".join(rows) + "\n"


def shipped() -> dict[str, Any]:
    """The schema file shipped with the package."""
    text = (resources.files("wingman.validation") / SCHEMA_FILE).read_text(encoding="utf-8")
    return json.loads(text)


def main() -> int:
    """Write the schema to stdout (``python -m wingman.validation.loop.schema > FILE``).

    ``--markdown``: the key table of docs/scenarios.md instead.
    """
    markdown = sys.argv[1:] == ["--markdown"]
    sys.stdout.write(markdown_table() if markdown else json.dumps(json_schema(), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
