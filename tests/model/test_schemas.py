"""The JSON Schemas of model and study files agree with the readers: the same keys, every
bundled and documented file valid, every fault the schema can express refused by both (cases
generated from the schema), the faults it cannot express listed, and the documented keys
those of the schema."""

import copy
import json
import re
import tomllib
from pathlib import Path

import jsonschema
import pytest

from placement.campaign import study_from_dict, study_schema
from placement.campaign.study.reader import CAMPAIGN_KEYS, TOP_KEYS
from placement.campaign.study.schema import generated_schema
from placement.errors import StudyError
from placement.search.options import describe
from placement.search.registry import METHODS
from vgtcli import main
from vgtcore import ModelError, model_from_dict, model_schema
from vgtcore.model import files

from repo import ROOT

DOCS = ROOT / "docs"
MODEL = model_schema()
STUDY = study_schema()


def validator(schema):
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


def valid(schema, data) -> bool:
    return not list(validator(schema).iter_errors(data))


def blocks(page: Path, lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", page.read_text(encoding="utf-8"),
                      flags=re.S | re.M)


def test_the_shipped_study_schema_is_the_generated_one():
    assert STUDY == json.loads(json.dumps(generated_schema()))


def test_bundled_and_documented_files_validate():
    models = [tomllib.loads(p.read_text()) for p in (ROOT / "studies" / "models").glob("*.toml")]
    models += [tomllib.loads(b) for b in blocks(DOCS / "model-format.md", "toml")]
    models += [json.loads(b) for b in blocks(DOCS / "model-format.md", "json")]
    assert len(models) >= 7
    for data in models:
        assert valid(MODEL, data), data.get("name")
        model_from_dict(data)                                   # and the reader accepts it
    studies = [tomllib.loads(p.read_text()) for p in (ROOT / "studies").glob("*.toml")]
    studies += [tomllib.loads(b) for b in blocks(DOCS / "study-format.md", "toml")]
    assert len(studies) >= 4
    for data in studies:
        assert valid(STUDY, data), data.get("name")


def test_the_documented_study_runs(tmp_path):
    text = blocks(DOCS / "study-format.md", "toml")[0]
    path = ROOT / "studies" / "_doc_example.toml"      # where the page says it runs
    data = tomllib.loads(text)
    study = study_from_dict(data, path)
    from placement import run_study
    result = run_study(study, output=tmp_path / "out")
    assert sorted(result.best.index) == [1, 2, 3, 4]
    assert (tmp_path / "out" / "best_u4.vtu").is_file()
    assert (tmp_path / "out" / "best_u4_opensees.py").is_file()
    assert len(result.tables["coordinates"]) == 8 * study.model.n_nodes


def test_reader_keys_are_the_schema_keys():
    props = MODEL["properties"]
    defs = MODEL["definitions"]
    assert set(props) == files._TOP_KEYS
    assert set(props["defaults"]["properties"]) == files._DEFAULT_KEYS
    assert set(defs["rod"]["properties"]) == files._ROD_KEYS
    assert set(defs["fixed_load"]["properties"]) == files._LOAD_KEYS
    assert set(defs["random_load"]["properties"]) == files._RANDOM_KEYS
    assert set(defs["precision_point"]["properties"]) == files._POINT_KEYS
    assert set(STUDY["properties"]) == TOP_KEYS
    for name, cls in METHODS.items():
        expected = set(describe(cls.Options)) | {"checkpoint_every"}
        expected |= {"seed"} if cls.uses_seed else set()
        assert set(STUDY["properties"][name]["properties"]) == expected
        assert set(CAMPAIGN_KEYS) <= expected | {"seed"}


def documented(page: str) -> set[str]:
    """The keys in the first column (and, for method tables, the second) of a page's tables."""
    out = set()
    for line in (DOCS / page).read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and len(cells) > 1:
            for cell in cells[:2]:
                out |= set(re.findall(r"`([^`]+)`", cell)) if cell.startswith("`") else set()
    return out


def test_every_key_is_documented():
    model_keys = (set(MODEL["properties"]) | set(MODEL["properties"]["defaults"]["properties"])
                  | set().union(*(set(MODEL["definitions"][d]["properties"])
                                  for d in ("rod", "fixed_load", "random_load",
                                            "precision_point"))))
    assert model_keys <= documented("model-format.md")
    study_keys = set(STUDY["properties"])
    for name in METHODS:
        study_keys |= set(STUDY["properties"][name]["properties"]) - {"seed", "checkpoint_every"}
    assert study_keys <= documented("study-format.md")


def wrong_values(spec: dict) -> list:
    """Values a property of this schema must refuse: another type, out of range, off the enum."""
    if "$ref" in spec:
        spec = MODEL["definitions"][spec["$ref"].rsplit("/", 1)[1]]
    if "enum" in spec:
        return ["bogus"]
    kind = spec.get("type")
    out = {"number": ["x", True], "integer": [1.5, "1"], "string": [1, ["a"]],
           "array": ["x", 3], "object": [1, ["a"]], "boolean": [1]}.get(kind, [])
    if kind == "number" and ("exclusiveMinimum" in spec or "minimum" in spec):
        out.append(-1.0)
    return out


MODEL_BASE = {"name": "m", "dim": 2, "defaults": {"E": 1e9, "A": 1e-4, "density": 1.0},
              "nodes": {"A": [0.0, 0.0], "B": [1.0, 0.0], "C": [0.0, 1.0]},
              "rods": [{"id": "AB", "nodes": ["A", "B"], "kind": "actuator", "E": 1e9,
                        "A": 1e-4, "stiffness": 1.0, "component": "c", "density": 1.0,
                        "min_length": 0.5, "max_length": 1.5},
                       {"id": "BC", "nodes": ["B", "C"]}, {"id": "AC", "nodes": ["A", "C"]}],
              "supports": {"A": ["x", "y"], "C": ["x"]},
              "loads": [{"name": "p", "forces": {"B": [0.0, -1.0]}, "gravity": [0.0, -9.8]}],
              "precision_points": [{"node": "B", "dofs": ["y"], "weight": 2.0}]}


def model_cases():
    """(path, value) of every generated fault: each property of each item, set wrong."""
    items = [((), MODEL), (("defaults",), MODEL["properties"]["defaults"]),
             (("rods", 0), MODEL["definitions"]["rod"]),
             (("loads", 0), MODEL["definitions"]["fixed_load"]),
             (("precision_points", 0), MODEL["definitions"]["precision_point"])]
    for where, schema in items:
        yield where + ("colour",), 1                            # an unknown key
        for key, spec in schema["properties"].items():
            if key in ("$schema",):
                continue
            for value in wrong_values(spec):
                yield where + (key,), value
    yield ("nodes", "A"), [0.0]                               # dim numbers per vector
    yield ("nodes", "A"), [0.0, 0.0, 0.0]
    yield ("supports", "A"), ["z"]                            # no z in 2D
    yield ("supports", "A"), []
    yield ("rods",), []
    yield ("nodes",), {}


def put(data, path, value):
    data = copy.deepcopy(data)
    target = data
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return data


def test_generated_model_faults_are_refused_by_both():
    assert valid(MODEL, MODEL_BASE)
    model_from_dict(MODEL_BASE)
    cases = list(model_cases())
    assert len(cases) > 60
    for path, value in cases:
        data = put(MODEL_BASE, path, value)
        assert not valid(MODEL, data), (path, value)
        with pytest.raises(ModelError):
            model_from_dict(data)


def test_faults_only_the_reader_can_see():
    """The checks a schema cannot express (docs/model-format.md lists them): the schema
    accepts these files, the reader refuses each with its one line."""
    cases = [(("rods", 1, "nodes"), ["B", "Z"], "unknown node 'Z'"),
             (("rods", 1, "id"), "AB", "duplicate rod id"),
             (("rods", 0, "min_length"), 2.0, "min_length is larger than max_length"),
             (("nodes", "C"), [1.0, 0.0], "zero length"),
             (("supports", "Q"), ["x"], "unknown node 'Q'"),
             (("loads", 0, "forces"), {"B": [0.0, 0.0]}, None),
             (("precision_points", 0, "node"), "Q", "unknown node 'Q'")]
    for path, value, words in cases:
        data = put(MODEL_BASE, path, value)
        if words is None:                            # zero forces, and no gravity
            del data["loads"][0]["gravity"]
            words = "applies no load"
        assert valid(MODEL, data), path
        with pytest.raises(ModelError, match=re.escape(words)):
            model_from_dict(data)


def test_generated_study_faults_are_refused_by_both(tmp_path):
    base = {"model": str(ROOT / "studies" / "models" / "warren8.toml"), "links": [1, 2],
            "methods": ["ga", "random"], "ga": {"population": 10}, "random": {"samples": 10}}
    path = tmp_path / "s.toml"
    assert valid(STUDY, base)
    study_from_dict(base, path)
    n = 0
    for key, spec in STUDY["properties"].items():
        if key in ("$schema", "model", "reduced", "output", "description", "name"):
            continue                                     # strings the reader resolves itself
        table = spec.get("properties") if spec.get("type") == "object" else None
        values = [1.5, "x"] if table is None else [1]
        for value in values:
            data = put(base, (key,), value)
            if valid(STUDY, data):
                continue                                 # e.g. a table-or-string key
            n += 1
            with pytest.raises(StudyError):
                study_from_dict(data, path)
        if table and key in ("ga", "random"):
            for option, ospec in table.items():
                for value in wrong_values(ospec):
                    data = put(base, (key, option), value)
                    if not valid(STUDY, data):
                        n += 1
                        with pytest.raises(StudyError):
                            study_from_dict(data, path)
    assert n > 40


def test_vgt_schema_prints_the_shipped_schemas(capsys, tmp_path):
    for kind, schema in (("model", MODEL), ("study", STUDY)):
        assert main(["schema", kind]) == 0
        assert json.loads(capsys.readouterr().out) == schema
    assert main(["schema", "study", "-o", str(tmp_path / "s.json")]) == 0
    assert json.loads((tmp_path / "s.json").read_text()) == STUDY
    # a file that names the schema with $schema is read as it is
    data = {"$schema": "./model.schema.json", **MODEL_BASE}
    assert valid(MODEL, data) and model_from_dict(data).n_rods == 3
