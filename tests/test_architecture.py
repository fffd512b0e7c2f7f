"""The import contracts of pyproject.toml (docs/architecture.md) hold, and would catch a break.

import-linter reads the contracts from pyproject.toml: the layers vgtcli → placement.campaign
→ placement.search → placement.parallel → placement.errors → vgtcore, the independence of the
search methods, and no import cycle between the modules of any package. And the objective
kinds are objects: no module but :mod:`vgtcore.correction.kinds` switches on their names.
"""

import ast
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

from repo import ROOT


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


#: the names of the objective kinds, as files, the command line and JSON spell them
KIND_NAMES = {"energy", "points", "component"}
#: names of collections of kind names (a membership test on them is a switch too)
KIND_COLLECTIONS = {"OBJECTIVES", "OBJECTIVE_KINDS"}
KINDS_MODULE = Path("vgtcore", "correction", "kinds.py")
#: modules where one of those words names something else: a rod's "component" property
OTHER_MEANINGS = {Path("vgtcore", "model", "builder.py"): {"component"}}


def _kind_name(node) -> str | None:
    return node.value if isinstance(node, ast.Constant) and node.value in KIND_NAMES else None


def _kind_collection(node) -> str | None:
    name = node.id if isinstance(node, ast.Name) else getattr(node, "attr", None)
    if name in KIND_COLLECTIONS:
        return name
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return next(filter(None, map(_kind_name, node.elts)), None)
    return None


def kind_switches(source: str) -> list[tuple[int, str]]:
    """(line, name) of each switch in ``source`` on an objective kind's name: ``== "points"``
    (either side), ``in OBJECTIVES`` or ``in ("energy", ...)``, ``case "points":``, or a dict
    keyed by every kind name."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            for op, left, right in zip(node.ops, sides, sides[1:]):
                if isinstance(op, (ast.Eq, ast.NotEq, ast.Is, ast.IsNot)):
                    name = _kind_name(left) or _kind_name(right)
                else:
                    name = _kind_collection(right) if isinstance(op, (ast.In, ast.NotIn)) else None
                if name:
                    found.append((node.lineno, name))
        elif isinstance(node, ast.MatchValue) and _kind_name(node.value):
            found.append((node.lineno, node.value.value))
        elif isinstance(node, ast.Dict) and KIND_NAMES <= {
                k.value for k in node.keys if isinstance(k, ast.Constant)}:
            found.append((node.lineno, "a dict keyed by the kinds"))
    return sorted(found)


def test_only_the_kinds_module_switches_on_an_objective_kind():
    """What differs between the energy, points and component objectives (eqs 22-27, 28-30,
    2-17) is carried by their :class:`~vgtcore.correction.kinds.ObjectiveKind` objects; the
    rest of the library asks the kind, never compares its name."""
    found = [f"{path.relative_to(ROOT)}:{line} ({name})"
             for package in ("vgtcore", "placement", "vgtcli", "vgtexamples")
             for path in sorted((ROOT / package).rglob("*.py"))
             if path.relative_to(ROOT) != KINDS_MODULE
             for line, name in kind_switches(path.read_text(encoding="utf-8"))
             if name not in OTHER_MEANINGS.get(path.relative_to(ROOT), ())]
    assert not found, "a switch on the objective kind's name: " + ", ".join(found)


@pytest.mark.parametrize("code, switches", [
    ('if objective == "points": pass', True),
    ('x = 1 if "energy" != kind else 2', True),
    ("if objective not in OBJECTIVES: pass", True),
    ('ok = objective in ("energy", "component")', True),
    ('match objective:\n    case "component": pass', True),
    ('LABEL = {"energy": 1, "points": 2, "component": 3}', True),
    ('if "points" in spec: pass', False),              # a key of a table, not a kind
    ('out = {"points": 3, "unreachable": 0}', False),
    ('correct(statics, case, links, objective="energy")', False),
])
def test_the_kind_switch_scan_sees_the_forms_a_switch_takes(code, switches):
    assert bool(kind_switches(code)) is switches
