"""Property-based fuzzing of the model and study readers (hypothesis).

Random mutations of the bundled model and study files — a value replaced by one of another
type or size (NaN, infinities, integers beyond a double, deep lists, long strings), a key or
an item removed or added, the text cut or overwritten — must end in a result or in the
project's own error class (:class:`vgtcore.errors.VGTError`), never in another exception.
A model that reads is then checked by ``vgt check`` and ``vgt static``, which must exit with
0 or with 2 and one ``vgt: error:`` line. Bounded (``max_examples``) and derandomized, so
that the suite stays fast and repeatable; the database is off, so nothing is written into
the repository.
"""

import json
import math
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from placement.campaign import load_study, study_from_dict
from vgtcli import main
from vgtcore import VGTError, load_model

from repo import ROOT

MODEL_FILES = sorted((ROOT / "studies" / "models").glob("*.toml"))
STUDY_FILES = sorted((ROOT / "studies").glob("*.toml"))
FUZZ = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])

NUMBERS = (st.integers(-2 ** 70, 2 ** 70) | st.floats(allow_nan=True, allow_infinity=True)
           | st.sampled_from([0, -1, 1, 2, 3, 1e-300, 1e300, 1e308, -0.0, 2 ** 63]))
WORDS = st.text(max_size=6) | st.sampled_from(["x", "y", "z", "rod", "actuator", "F1", "P",
                                               "energy", "points", "ga", "all", "a1", "max"])


def values(null: bool):
    """Random values of the file's types (``null``: JSON's null too)."""
    leaves = st.booleans() | NUMBERS | WORDS | (st.none() if null else st.nothing())
    return st.recursive(leaves, lambda inner: st.lists(inner, max_size=4)
                        | st.dictionaries(WORDS, inner, max_size=3), max_leaves=6)


def mutate(data, draw, null: bool, steps: int):
    """``data`` (parsed file contents) with ``steps`` random edits at random places."""
    for _ in range(steps):
        data = _edit(data, draw, null, depth=0)
    return data


def _edit(node, draw, null: bool, depth: int):
    """One edit inside ``node``: the root is always entered, deeper nodes mostly; a value is
    replaced by one of its own kind (a number by a number, NaN and 1e308 included) or of any."""
    children = list(node.items()) if isinstance(node, dict) else \
        list(enumerate(node)) if isinstance(node, list) else []
    if children and (depth == 0 or draw(st.integers(0, 4)) > 0):
        inner = [c for c in children if isinstance(c[1], (dict, list)) and c[1]]
        pool = inner if inner and draw(st.integers(0, 3)) > 0 else children   # mostly deeper
        key, child = pool[draw(st.integers(0, len(pool) - 1))]
        action = draw(st.sampled_from(["into"] * 4 + ["replace", "drop", "copy"]))
        if action == "into":
            node[key] = _edit(child, draw, null, depth + 1)
        elif action == "replace":
            node[key] = _like(child, draw, null)
        elif action == "drop":
            del node[key]
        elif isinstance(node, list):
            node.append(child)
        elif depth > 0:
            node[draw(WORDS)] = child
        return node
    if isinstance(node, dict) and depth > 0 and draw(st.integers(0, 3)) == 0:
        node[draw(WORDS)] = draw(values(null))
        return node
    return _like(node, draw, null)


def _like(value, draw, null: bool):
    """A value of the same kind as ``value`` (most of the time), or any value."""
    if draw(st.integers(0, 2)) == 0:
        return draw(values(null))
    if isinstance(value, bool):
        return not value
    if isinstance(value, (int, float)):
        return draw(NUMBERS)
    if isinstance(value, str):
        return draw(WORDS)
    if isinstance(value, list):
        return draw(st.lists(NUMBERS | WORDS, max_size=4))
    return draw(values(null))


def _json(data) -> str:
    return json.dumps(data, allow_nan=True)


def assert_clean_exit(argv, capsys):
    code = main(argv)
    err = capsys.readouterr().err
    assert code in (0, 2), (code, err)
    assert "Traceback" not in err
    if code == 2:
        assert err.splitlines()[-1].startswith("vgt: error: "), err
        assert err.endswith("\n") and "\n" not in err.splitlines()[-1]


@FUZZ
@given(data=st.data(), source=st.sampled_from(MODEL_FILES), steps=st.integers(1, 3))
def test_mutated_model_files_read_or_fail_with_a_vgt_error(tmp_path, capsys, data, source,
                                                          steps):
    parsed = tomllib.loads(source.read_text(encoding="utf-8"))
    mutated = mutate(parsed, data.draw, null=True, steps=steps)
    path = tmp_path / f"{source.stem}.json"
    try:
        path.write_text(_json(mutated), encoding="utf-8")
    except (ValueError, RecursionError):       # not writable as JSON: nothing to read
        return
    try:
        model = load_model(path)
    except VGTError:
        return
    assert_clean_exit(["check", str(path)], capsys)
    if model.load_names:
        assert_clean_exit(["static", str(path), "--case", model.load_names[0]], capsys)


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    """A copy of ``studies/`` (study files and ``models/``), to write mutated files into."""
    root = tmp_path_factory.mktemp("studies")
    for path in MODEL_FILES + STUDY_FILES + [ROOT / "studies" / "models" / "fig7_trajectory.csv"]:
        target = root / path.relative_to(ROOT / "studies")
        target.parent.mkdir(exist_ok=True)
        target.write_bytes(path.read_bytes())
    return root


@FUZZ
@given(data=st.data(), source=st.sampled_from(MODEL_FILES + STUDY_FILES))
def test_mutated_text_of_a_file_reads_or_fails_with_a_vgt_error(tree, data, source):
    text = source.read_text(encoding="utf-8")
    start = data.draw(st.integers(0, len(text)))
    stop = data.draw(st.integers(start, min(len(text), start + 40)))
    insert = data.draw(st.text(max_size=12) | st.sampled_from(["[", "{", "\"", "=", "nan",
                                                               "1e999", "\n[[rods]]\n"]))
    path = tree / source.relative_to(ROOT / "studies")
    path = path.with_name(f"fuzz_{path.name}")          # beside the copies: relative paths hold
    path.write_text(text[:start] + insert + text[stop:], encoding="utf-8",
                    errors="surrogatepass")
    try:
        load_model(path) if path.parent.name == "models" else load_study(path)
    except VGTError:
        pass


@FUZZ
@given(data=st.data(), source=st.sampled_from(STUDY_FILES), steps=st.integers(1, 3))
def test_mutated_study_files_read_or_fail_with_a_vgt_error(data, source, steps):
    parsed = tomllib.loads(source.read_text(encoding="utf-8"))
    mutated = mutate(parsed, data.draw, null=False, steps=steps)
    if not isinstance(mutated, dict):
        mutated = {"name": mutated}
    try:
        study = study_from_dict(mutated, source)       # relative paths from the studies folder
    except VGTError:
        return
    assert study.configurations.count >= 1 and all(u >= 1 for u in study.links)
    assert all(math.isfinite(f) for s in study.loads for f in s.cases.values())


def test_the_fuzzers_reach_both_outcomes(tmp_path):
    """The mutations are neither all fatal nor all harmless: a replaced description reads,
    a replaced dim does not."""
    parsed = tomllib.loads(MODEL_FILES[0].read_text(encoding="utf-8"))
    path = tmp_path / "m.json"
    path.write_text(_json({**parsed, "description": "edited"}), encoding="utf-8")
    assert load_model(path).description == "edited"
    path.write_text(_json({**parsed, "dim": [2]}), encoding="utf-8")
    with pytest.raises(VGTError, match="dim must be 2 or 3"):
        load_model(path)
