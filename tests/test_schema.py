"""The scenario keys declared once: the door's ranges, the JSON Schema and the docs' key table."""

import json
import re
import tomllib
from pathlib import Path

import jsonschema
import pytest
from wingman.validation.loop import schema
from wingman.validation.loop.scenario import (
    ScenarioError,
    builtin_names,
    load_scenario,
    ranged_keys,
)

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "validation" / "scenarios"
VALIDATOR = jsonschema.Draft202012Validator(schema.json_schema())


def test_the_shipped_schema_and_the_docs_table_are_the_declarations():
    assert schema.shipped() == schema.json_schema(), (
        "regenerate: python -m wingman.validation.loop.schema > validation/scenario.schema.json"
    )
    jsonschema.Draft202012Validator.check_schema(schema.shipped())
    docs = (ROOT / "docs" / "scenarios.md").read_text()
    table = docs.split("<!-- keys: generated, do not edit -->\n", 1)[1]
    assert table == schema.markdown_table(), (
        "regenerate docs/scenarios.md's key table: python -m wingman.validation.loop.schema "
        "--markdown"
    )


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_scenario_file_follows_the_schema(name):
    table = tomllib.loads((SCENARIOS / f"{name}.toml").read_text())
    assert [e.message for e in VALIDATOR.iter_errors(table)] == []


def _outside(r) -> list[float]:
    """A value just below and just above the range (its open end itself)."""
    return [r.lo if r.open_lo else r.lo - 1, r.hi if r.open_hi else r.hi + 1]


CASES = [(k, r) for k, r, _ in ranged_keys(load_scenario("paper"))]


@pytest.mark.parametrize(("key", "allowed"), CASES, ids=[k for k, _ in CASES])
def test_a_value_out_of_a_declared_range_is_refused_by_the_door_and_the_schema(key, allowed):
    section, name = key.split(".")
    for value in _outside(allowed):
        value = int(value) if isinstance(allowed.lo, int) and float(value).is_integer() else value
        with pytest.raises(ScenarioError, match=re.escape(f"{key} must be in {allowed.text()}")):
            load_scenario("paper", {key: value})
        assert list(VALIDATOR.iter_errors({section: {name: value}})), (key, value)
    edge = allowed.hi if not allowed.open_hi else allowed.lo if not allowed.open_lo else None
    inside = {section: {name: (allowed.lo + allowed.hi) / 2 if edge is None else edge}}
    assert list(VALIDATOR.iter_errors(inside)) == [], (key, inside)  # a closed end holds


def test_a_typo_and_a_wrong_enum_are_flagged_as_the_door_flags_them():
    for table, door in (
        ({"gust": {"amplitud_mps": 3.0}}, "unknown key gust.amplitud_mps"),
        ({"turbulence": {"kind": "dryden"}}, "turbulence.kind: expected"),
    ):
        assert list(VALIDATOR.iter_errors(table)), table
        ((section, keys),) = table.items()
        ((key, value),) = keys.items()
        with pytest.raises(ScenarioError, match=re.escape(door)):
            load_scenario("paper", {f"{section}.{key}": value})


def test_the_schema_states_every_declared_range():
    props = schema.json_schema()["properties"]
    for key, allowed, _ in ranged_keys(load_scenario("paper")):
        section, name = key.split(".")
        prop = props[section]["properties"][name]
        assert prop["description"] == f"in {allowed.text()}"
        assert json.dumps(prop)  # JSON, as the shipped file
