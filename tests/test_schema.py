"""The model file's JSON Schema: printed from the loader's field table, committed, and
agreeing with the loader on good and bad files."""

from __future__ import annotations

import json

import jsonschema
import pytest
import yaml

from gradflow_codegen.cli import main
from gradflow_codegen.errors import ModelError
from gradflow_codegen.frontend.python_api import model_from_dict

from .conftest import MODELS, ROOT
from .test_model import DELETE, variant

SCHEMA_FILE = ROOT / "schema" / "model.schema.json"
TEST_MODELS = sorted((ROOT / "tests" / "models").glob("*.yaml"))


@pytest.fixture(scope="module")
def validator():
    schema = json.loads(SCHEMA_FILE.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_the_committed_schema_is_what_the_tool_prints(capsys):
    assert main(["schema"]) == 0
    assert capsys.readouterr().out == SCHEMA_FILE.read_text()


@pytest.mark.parametrize("path", MODELS + TEST_MODELS, ids=lambda p: p.stem)
def test_every_shipped_and_test_model_is_valid(path, validator):
    assert path.read_text().startswith("# yaml-language-server: $schema=")
    errors = [error.message for error in validator.iter_errors(yaml.safe_load(path.read_text()))]
    assert errors == []


def edited(path, value):
    """test_model's base model with one edit (KeyError: remove the key), as a mapping."""
    return yaml.safe_load(variant((path, DELETE if value is KeyError else value)))


BAD = [
    ("unknown top-level key", edited(("colour",), "red")),
    ("missing potential", edited(("potential",), KeyError)),
    ("states not a list", edited(("states",), "x1")),
    ("unknown controller key", edited(("controller", "speed"), 3)),
    ("basis without brackets", edited(("basis", "brackets"), KeyError)),
    ("kappa zero", edited(("basis", "kappa"), [0])),
    ("substeps not whole", edited(("simulation", "substeps"), 2.5)),
    ("unknown simulation key", edited(("simulation", "dt"), 0.1)),
    ("field not a list", edited(("vector_fields", "f1"), "cos(x3)")),
    ("bracket of one name", edited(("basis", "brackets"), [["f1"]])),
    ("plot without position", edited(("plot",), {"heading": "x3"})),
    ("disk without radius", edited(("obstacles",), {"coordinates": ["x1", "x2"],
                                                    "disks": [{"center": [0, 0]}]})),
    ("limits not a mapping", edited(("controller", "limits"), [1, 2])),
]


@pytest.mark.parametrize("case, data", BAD, ids=[case for case, _ in BAD])
def test_bad_files_are_refused_by_the_loader_and_by_the_schema(case, data, validator):
    assert list(validator.iter_errors(data)), f"the schema accepts: {case}"
    with pytest.raises(ModelError):
        model_from_dict(data, "bad.yaml")
