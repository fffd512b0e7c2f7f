"""The import contracts of pyproject.toml (docs/architecture.md) hold, and would catch a break.

import-linter reads the contracts from pyproject.toml: the layers vgtcli → placement.campaign
→ placement.search → placement.parallel → placement.errors → vgtcore, the independence of the
search methods, and no import cycle between the modules of any package.
"""

import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def lint(folder: Path) -> subprocess.CompletedProcess:
    code = "import sys; from importlinter.cli import lint_imports_command; " \
           "sys.exit(lint_imports_command())"
    return subprocess.run([sys.executable, "-c", code, "--no-cache"], cwd=folder,
                          capture_output=True, text=True,
                          env={"PYTHONPATH": str(folder), "PATH": ""})


def test_the_project_keeps_its_import_contracts():
    out = lint(ROOT)
    assert out.returncode == 0, out.stdout + out.stderr
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    assert "0 broken" in out.stdout
    assert f"{len(contracts['contracts'])} kept" in out.stdout


@pytest.mark.parametrize("module, absent", [
    ("placement.search", ("matplotlib", "placement.campaign", "vgtcli")),
    ("placement", ("matplotlib", "placement.campaign", "placement.search")),
    ("vgtcore", ("placement", "matplotlib", "vgtexamples")),
])
def test_a_lower_layer_imports_without_the_upper_ones(module, absent):
    """Imported in a fresh interpreter, a layer loads nothing above it (nor matplotlib)."""
    code = f"import sys, {module}; print(' '.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, env={"PYTHONPATH": str(ROOT), "PATH": ""}, check=True)
    loaded = set(out.stdout.split())
    assert module in loaded
    assert not {m for m in loaded if m.split(".")[0] in absent or m in absent
                or any(m.startswith(a + ".") for a in absent)}


def test_the_package_names_resolve_lazily_to_their_definitions():
    import placement
    from placement.campaign import run_study
    from placement.search import Problem
    assert placement.run_study is run_study and placement.Problem is Problem
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        placement.nope  # noqa: B018


def test_a_cycle_or_an_upward_import_breaks_the_contracts(tmp_path):
    """The same kinds of contracts on a small package with a cycle and an upward import."""
    pkg = tmp_path / "demo"
    (pkg / "low").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "low" / "__init__.py").write_text("")
    (pkg / "low" / "a.py").write_text("from demo.low import b\n")
    (pkg / "low" / "b.py").write_text("from demo.low import a\nimport demo.high\n")
    (pkg / "high.py").write_text("import demo.low.a\n")
    (tmp_path / "pyproject.toml").write_text(textwrap.dedent("""
        [tool.importlinter]
        root_packages = ["demo"]
        [[tool.importlinter.contracts]]
        id = "layers"
        name = "high above low"
        type = "layers"
        layers = ["demo.high", "demo.low"]
        [[tool.importlinter.contracts]]
        id = "no-cycles"
        name = "no cycles"
        type = "acyclic_siblings"
        ancestors = ["demo"]
    """))
    out = lint(tmp_path)
    assert out.returncode == 1
    assert "high above low BROKEN" in out.stdout and "no cycles BROKEN" in out.stdout
    (pkg / "low" / "b.py").write_text("")          # the cycle and the upward import gone
    out = lint(tmp_path)
    assert out.returncode == 0 and "0 broken" in out.stdout, out.stdout
