"""The README's example of real actuators runs as written and says what it prints.

The code blocks after the ``<!-- readme-example: actuators -->`` and
``<!-- readme-example: actuators-python -->`` markers are taken from README.md itself: every
``vgt …`` line is run through the command line's entry point, the Python block is executed,
and the numbers the prose quotes are checked against what they return.
"""

import contextlib
import io
import json
import os
import re
import shlex

import pytest

from vgtcli import main

from repo import ROOT


def block(marker: str) -> str:
    """The fenced code block right after ``<!-- readme-example: marker -->``."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    found = re.search(rf"<!-- readme-example: {re.escape(marker)} -->\n```\w*\n(.*?)```", text,
                      re.S)
    assert found, f"README.md has no example {marker!r}"
    return found.group(1)


@pytest.fixture
def in_root(monkeypatch):
    monkeypatch.chdir(ROOT)


def run(line: str) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(shlex.split(line)[1:]) == 0, line
    return out.getvalue()


def test_the_readme_commands_run_and_print_what_the_readme_says(in_root):
    lines = [l for l in block("actuators").splitlines() if l.startswith("vgt ")]
    assert len(lines) == 2
    corrected = json.loads(run(lines[0]))
    assert round(corrected["beta_unbounded"], 3) == 0.855 and round(corrected["beta"], 3) == 0.920
    assert corrected["active_bounds"] == {"b5": "stroke", "t4": "stroke", "d3": None}
    searched = run(lines[1])
    assert "u = 3 meets the requirement" in searched and "b4, b5, t6" in searched
    assert "0.05926 m" in searched                               # 59.3 mm


def test_the_readme_python_example_runs(in_root):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(block("actuators-python"), "README.md", "exec"), {})
    assert out.getvalue().startswith("u = 3 meets the requirement")
    assert os.path.isfile(ROOT / "studies" / "paper_vgt_limits.toml")
