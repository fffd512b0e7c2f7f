"""Sphinx configuration: the Markdown pages of docs/ (myst-parser) and an API reference
generated from the docstrings of vgtcore, placement, vgtcli and vgtexamples.

Build (warnings are errors, as in CI's ``.ci/run``)::

    python -m sphinx -W --keep-going -b html docs docs/_build/html

The reference follows the package tree by itself (autosummary ``:recursive:`` from the four
top-level packages in ``reference.md``): moving or adding a module needs no edit here.
``nitpicky`` makes every cross-reference role of a docstring resolve or fail the build; the
only references allowed to stay unresolved are those to outside libraries, listed below,
because the build never reaches the network (no intersphinx inventories).
"""

import importlib
import importlib.util
import inspect
import os
import pkgutil
import re
import shutil
import sys
from pathlib import Path

from sphinx.ext import autosummary

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the checkout's packages win over any installed copy

project = "vgt"
author = "vgt contributors"
copyright = "vgt contributors"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
]

root_doc = "index"
# .rst first: autosummary writes its (reST) pages with the first suffix
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
templates_path = ["_templates"]
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]

# --- Markdown pages -----------------------------------------------------------------------
# `[text](page.md#a-heading)` links between the pages: GitHub-style anchors for every heading
myst_heading_anchors = 6

# --- API reference ------------------------------------------------------------------------
# one page per module, written at each build into docs/reference/ (ignored by git; emptied
# first, so that a module moved or removed leaves no page behind: _fresh_reference)
autosummary_generate = True
# every object on the page of the module that defines it, once: a package's page documents
# its own docstring, not the names its __init__ re-exports (``ignore-module-all``); the
# references to re-exported names (``vgtcore.load_model``) are resolved below
autodoc_default_options = {"members": True, "undoc-members": True, "show-inheritance": True,
                           "ignore-module-all": True,
                           # a callable object's call is part of its API (PoolBound, Callback)
                           "special-members": "__call__"}
autodoc_member_order = "bysource"
# `python -m vgtcli` runs the command line when imported: autosummary's walk of the package
# imports every module, so this one is mocked (it holds no API)
autodoc_mock_imports = ["vgtcli.__main__"]

# A page may link a Markdown file of the repository outside docs/ (``../studies/README.md``):
# GitHub follows the link, the HTML site does not hold the file, so there it keeps its text.
# Each such link is accepted only if its file exists.
DOCS = ROOT / "docs"
_LINKS_OUT = {(DOCS / link).resolve() for page in DOCS.glob("*.md")
              for link in re.findall(r"\]\((\.\./[^)#\s]+)\.md[)#]", page.read_text("utf-8"))}
# (myst-parser names the target by its absolute path, older versions (2.0) by its path from
# docs/)
nitpick_ignore = [("myst", name) for path in sorted(_LINKS_OUT)
                  if path.with_suffix(".md").is_file()
                  for name in (str(path), os.path.relpath(path, DOCS))]

# --- every role must resolve --------------------------------------------------------------
nitpicky = True
# Outside libraries have no inventory here (intersphinx would need the network), so their
# types in signatures and docstrings cannot resolve: they are ignored by module prefix. Names
# of vgt itself are never ignored.
_LIBRARIES = ["numpy", "np", "scipy", "pandas", "pd", "matplotlib", "plotly", "joblib", "dask",
              "distributed", "pygad", "meshio", "tqdm", "threadpoolctl", "psutil", "tomli_w"]
# ... and Python's standard library by dotted name (pathlib.Path, os.replace,
# collections.abc.Callable; a bare ``types`` or ``copy`` may be vgt's own and is not ignored);
# the builtins (int, dict, ...) Sphinx accepts by itself
nitpick_ignore_regex = [
    (r"py:.*", rf"({'|'.join(_LIBRARIES)})(\..+)?"),
    (r"py:.*", rf"({'|'.join(sorted(sys.stdlib_module_names))})\..+"),
]

# --- HTML ---------------------------------------------------------------------------------
html_theme = "alabaster"
# the theme's sidebar without its search box (there is no search page: _no_search_page)
html_sidebars = {"**": ["about.html", "navigation.html", "relations.html"]}
html_title = "vgt"


def _canonical(obj) -> str | None:
    """Where an object is documented: a module's name, a class's or function's
    ``__module__.__qualname__`` (a property by its getter); None for other values."""
    if inspect.ismodule(obj):
        return obj.__name__
    obj = getattr(obj, "fget", obj)
    module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if isinstance(module, str) and isinstance(qualname, str) and "<locals>" not in qualname:
        return f"{module}.{qualname}"
    return None


_MISSING = object()


def _python_object(dotted: str) -> tuple[object, str | None]:
    """What ``dotted`` names for Python, and the name it is documented under: the longest
    importable module prefix, then attributes, each one followed to where it is defined (a
    name imported into a module, a re-export of a package); a data member or a dataclass
    field keeps its owner's path. ``(_MISSING, None)`` when Python finds nothing there."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        path = obj.__name__
        for k, part in enumerate(parts[i:], start=i):
            try:
                get = inspect.getattr_static if inspect.isclass(obj) else getattr
                obj = get(obj, part)
            except AttributeError:
                fields = getattr(obj, "__dataclass_fields__", {}) if inspect.isclass(obj) else {}
                if k == len(parts) - 1 and part in fields:
                    return _MISSING, f"{path}.{part}"
                return _MISSING, None
            obj = getattr(obj, "__func__", obj)  # classmethod, staticmethod
            path = _canonical(obj) or f"{path}.{part}"
        return obj, path
    return _MISSING, None


def _documented(dotted: str, objects) -> str | None:
    """The documented name of what ``dotted`` names: its canonical path, or, for a value
    imported or re-exported from where it is defined (a constant), the one documented name
    with the same last part that holds the very same object."""
    obj, path = _python_object(dotted)
    if path is None or path in objects:
        return path
    if obj is _MISSING or _canonical(obj) is not None:
        return None
    last = "." + path.rsplit(".", 1)[-1]
    same = {name for name in objects if name.endswith(last) and _python_object(name)[0] is obj}
    return same.pop() if len(same) == 1 else None


def _resolve_as_python(app, env, node, contnode):
    """A role that Sphinx's exact lookup misses is looked up the way Python reads the name
    where the docstring stands: in its class, its module (following the module's imports),
    then the packages that enclose the module, then as an absolute path. So
    ``:class:`ModelError``` in a module that imports ModelError links to
    vgtcore.errors.ModelError, ``:class:`Model``` anywhere in vgtcore to the ``vgtcore.Model``
    of vgtcore's API (documented in vgtcore.model.types), ``:func:`vgtcore.load_model``` to
    vgtcore.model.files.load_model. The target must be of the role's kind (a
    ``:class:`list``` in a class with a method ``list`` is not that method). The summary line
    of a module in its package's table of modules is read in that module. Only documented
    targets are linked, and only when the reading is unique; a name Python does not find
    there stays a (fatal) nitpicky warning."""
    if node.get("refdomain") != "py":
        return None
    target, module, cls = node["reftarget"], node.get("py:module"), node.get("py:class")
    domain = env.get_domain("py")
    scopes = []
    if module:
        scopes += [f"{module}.{cls}"] if cls else []
        parts = module.split(".")
        scopes += [".".join(parts[:i]) for i in range(len(parts), 0, -1)]
    paths = [_documented(f"{scope}.{target}", domain.objects) for scope in scopes]
    paths.append(_documented(target, domain.objects))
    if str(node.source).endswith("<autosummary>") and module:
        package = sys.modules.get(module)
        inside = {_documented(f"{module}.{sub.name}.{target}", domain.objects)
                  for sub in pkgutil.iter_modules(getattr(package, "__path__", []))} - {None}
        paths.append(inside.pop() if len(inside) == 1 else None)
    kinds = domain.objtypes_for_role(node["reftype"]) or []
    for path in paths:
        if path and path != target and domain.objects[path].objtype in kinds:
            found = node.deepcopy()
            found["reftarget"], found["refspecific"] = path, False
            return domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"], path,
                                       found, contnode)
    return None


def _module_first(name: str, grouped_exception: bool = True):
    """autosummary's import of a name, except that a name which is a module is that module:
    ``placement.campaign.sweep`` is the module, not the function ``sweep`` that
    ``placement/campaign/__init__.py`` re-exports under the same name (likewise
    ``vgtcli.main``); Sphinx tries ``package.attribute`` first and documents the function."""
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        spec = None
    if spec is not None:
        return importlib.import_module(name), None, name
    return _sphinx_import_by_name(name, grouped_exception)


_sphinx_import_by_name = autosummary._import_by_name  # an AttributeError here: Sphinx moved it


def _valid_defaults(app, what, name, obj, options, signature, return_annotation):
    """A dataclass field with a ``default_factory`` shows as ``= <factory>``, which is not
    Python: Sphinx then splits the signature at every comma (``dict[str`` as a type). ``...``
    says the same and parses."""
    if signature and "<factory>" in signature:
        return signature.replace("<factory>", "..."), return_annotation
    return None


def _no_search_page(app):
    """The page of the search methods, search.md, is search.html: Sphinx's own search page
    would overwrite it (silently), so the HTML site has no search page and no search box."""
    if hasattr(app.builder, "search"):
        app.builder.search = False


def _fresh_reference(app):
    """The generated pages of the last build go, before autosummary writes them again."""
    shutil.rmtree(DOCS / "reference", ignore_errors=True)


def setup(app):
    app.connect("builder-inited", _fresh_reference, priority=100)  # before autosummary's
    autosummary._import_by_name = _module_first
    app.connect("builder-inited", _no_search_page)
    app.connect("missing-reference", _resolve_as_python)
    app.connect("autodoc-process-signature", _valid_defaults)

