"""The examples of the docs are tests: every ```python block of docs/api.md runs, in order, in
one namespace, in a fresh folder (the way scikit-fem runs its docs examples); each block holds
its own checks against independent computations (superposition, vgtcore.correct)."""

import re
from pathlib import Path

import pandas as pd

from repo import ROOT

DOCS = ROOT / "docs"


def python_blocks(page: Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", page.read_text(encoding="utf-8"),
                      flags=re.S | re.M)


def test_api_page_has_examples():
    assert len(python_blocks(DOCS / "api.md")) >= 5


def test_api_examples_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "docs_api"}
    for k, block in enumerate(python_blocks(DOCS / "api.md")):
        exec(compile(block, f"docs/api.md block {k + 1}", "exec"), namespace)
    # what the page promises it made: a model file read back, a DataFrame sweep, a plot
    assert (tmp_path / "warren.toml").is_file() and (tmp_path / "sweep.png").stat().st_size > 0
    frame = namespace["frame"]
    assert isinstance(frame, pd.DataFrame)
    assert list(frame.columns[:3]) == ["A_diagonal", "u", "method"]
    assert "links: u = 99 is more than the 23 candidate rods" in capsys.readouterr().out


def test_readme_python_examples_run(monkeypatch, capsys):
    """The README's library examples run from the repository root."""
    monkeypatch.chdir(DOCS.parent)
    blocks = python_blocks(DOCS.parent / "README.md")
    assert len(blocks) >= 2
    namespace = {"__name__": "readme"}
    for k, block in enumerate(blocks):
        exec(compile(block, f"README.md block {k + 1}", "exec"), namespace)
    best = namespace["result"].best
    assert list(best.index) == [1, 2, 3] and best["objective"].is_monotonic_decreasing
