"""The ``--json`` files carry their ``schema`` and match ``jaxtraj/schemas/output.schema.json``,
which describes every field and admits no field it does not describe."""

import json

import jsonschema
import pytest

from jaxtraj._output import OUTPUT_SCHEMA, SCHEMA_VERSION, schema_id
from jaxtraj.cli import main


@pytest.fixture(scope="module")
def validator():
    schema = json.loads(OUTPUT_SCHEMA.read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def described(schema: dict, where: str = "") -> list[str]:
    """The properties anywhere in ``schema`` with neither a description nor a reference."""
    missing = []
    for name, sub in schema.get("properties", {}).items():
        if name != "schema" and "description" not in sub and "$ref" not in sub:
            missing.append(f"{where}/{name}")
    for key in ("properties", "$defs"):
        for name, sub in schema.get(key, {}).items():
            if isinstance(sub, dict):
                missing += described(sub, f"{where}/{name}")
                if isinstance(sub.get("items"), dict):
                    missing += described(sub["items"], f"{where}/{name}[]")
    return missing


def test_every_field_is_described(validator):
    assert described(validator.schema) == []


def run(kind: str, argv: list[str], tmp_path) -> dict:
    out = tmp_path / f"{kind}.json"
    main([kind, *argv, "--json", str(out), "--quiet"] if kind != "path" else [kind, *argv, "--json", str(out)])
    return json.loads(out.read_text(encoding="utf-8"))


@pytest.mark.parametrize(
    "kind, argv",
    [
        ("path", ["--world", "forest", "--clearance"]),
        ("solve", ["--world", "simple2", "--points", "15", "--guess", "position", "--no-cache"]),
        ("solve", ["--world", "simple2", "--points", "15", "--max-iter", "3", "--no-cache"]),  # failed: -1
        ("plan", ["--world", "simple2", "--method", "psem", "--guess", "position", "--max-iterations", "2"]),
    ],
)
def test_outputs_match_the_schema(kind, argv, tmp_path, validator):
    report = run(kind, argv, tmp_path)
    assert next(iter(report)) == "schema" and report["schema"] == schema_id(kind) == f"jaxtraj.{kind}/{SCHEMA_VERSION}"
    assert list(validator.iter_errors(report)) == []
    # the schema is closed: a field it does not describe, or the wrong kind, is an error
    assert list(validator.iter_errors({**report, "undocumented": 1}))
    assert list(validator.iter_errors({**report, "schema": "jaxtraj.other/1"}))
    if kind == "plan":
        assert report["history"] and list(
            validator.iter_errors({**report, "history": [{**report["history"][0], "x": 1}]})
        )
