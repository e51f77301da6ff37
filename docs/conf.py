"""Sphinx configuration of femgran's documentation site.

Build: ``python -m pip install ".[docs]" && python -m sphinx -W --keep-going -b html docs docs/_build/html``

The API reference (``docs/api/``) and the command-line reference (``docs/cli.rst``) are written
here at each build from the package itself (every public module, the names of its ``__all__``),
so neither can fall behind the code; both are ignored by git (``docs/.gitignore``). The gallery
(``docs/examples/``) is executed by sphinx-gallery at each build.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import os
import pkgutil
import re
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import femgran  # noqa: E402

project = "femgran"
author = "the femgran developers"
copyright = "femgran developers, BSD-3-Clause"
release = femgran.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "sphinx_copybutton",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "examples/*.py", "examples/GALLERY_HEADER.rst", "auto_examples/*.ipynb",
                    "auto_examples/*.py", "auto_examples/*.zip", "auto_examples/*.md5", "**.codeobj.json"]

html_theme = "furo"
html_title = f"femgran {release}"
html_static_path: list = []

# the Markdown pages (physics, user guide, validation, architecture) as they are in the repository
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

# docstrings: numpydoc style read by napoleon; attributes as fields (no duplicate object entries)
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_ivar = True
napoleon_use_rtype = False
# a numpydoc type such as "ndarray, shape (nk, ndof)" makes each word a cross-reference: a word that
# names two documented attributes (BlochCell.ndof, ElasticModel.ndof) is ambiguous, not an error
suppress_warnings = ["ref.python"]
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"show-inheritance": True}
toc_object_entries = False  # the sidebar lists pages and sections, not every function (and builds fast)
autosummary_generate = False  # the API pages are written below, not by autosummary

sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/ex\d+_",  # every example is executed
    "run_stale_examples": True,  # at every build, also where an earlier one left its output
    "ignore_pattern": r"__init__\.py",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "show_memory": False,
    "image_scrapers": ("matplotlib",),
    "matplotlib_animations": False,
    "reset_modules": ("matplotlib",),
    "min_reported_time": 1,
}

# ---------------------------------------------------------------------------------------------
# The API reference: one page per public module (no path component starting with "_").


def public_modules() -> list[str]:
    """Every public module of the package, the package first, sorted by name."""
    names = [m.name for m in pkgutil.walk_packages(femgran.__path__, "femgran.")
             if not any(part.startswith("_") for part in m.name.split("."))]
    return ["femgran"] + sorted(names)


def _assigned_names(module) -> set:
    """The names a module's own source binds at top level (assignments, not imports)."""
    try:
        tree = ast.parse(inspect.getsource(module))
    except (OSError, TypeError):
        return set()
    out = set()
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(
            node, (ast.AnnAssign, ast.AugAssign)) else []
        for t in targets:
            for n in ast.walk(t):
                if isinstance(n, ast.Name):
                    out.add(n.id)
    return out


def exported_names(module) -> list[str]:
    """``__all__`` (dunder names left out), or the public names the module itself defines."""
    names = getattr(module, "__all__", None)
    if names is None:
        own = _assigned_names(module)
        names = [n for n, obj in vars(module).items() if not n.startswith("_") and (
            getattr(obj, "__module__", None) == module.__name__ and (inspect.isclass(obj) or inspect.isfunction(obj))
            or n in own and not inspect.ismodule(obj))]
    return [n for n in names if not (n.startswith("__") and n.endswith("__"))]


def _home(obj, name: str, modules: list[str]) -> str | None:
    """The public module documenting ``obj``: the one that defines it (or its first public exporter)."""
    mod = getattr(obj, "__module__", None)
    if (inspect.isclass(obj) or inspect.isfunction(obj)) and mod in modules and getattr(obj, "__name__", None) == name \
            and name in exported_names(importlib.import_module(mod)):
        return mod
    return None


def _kind(obj) -> str:
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if inspect.isfunction(obj) or inspect.isbuiltin(obj):
        return "function"
    return "data"


def _short_value(obj) -> bool:
    return isinstance(obj, (int, float, str, bool)) and len(repr(obj)) <= 60 or (
        isinstance(obj, tuple) and len(repr(obj)) <= 60)


def _title(text: str, ch: str = "=") -> str:
    return f"{text}\n{ch * len(text)}\n"


def module_page(modname: str, modules: list[str], homes: dict) -> str:
    """The reStructuredText page of one module: its docstring, its own names in full, its re-exports linked."""
    module = importlib.import_module(modname)
    own, elsewhere = [], []
    for name in exported_names(module):
        obj = getattr(module, name)
        key = (modname, name)
        if homes.get(key, modname) == modname:
            own.append((name, obj))
        else:
            elsewhere.append(homes[key])
    submodules = [m for m in modules if m.rsplit(".", 1)[0] == modname and m != modname]
    # the tables name every object in full (autosummary warns on names relative to a current module)
    lines = [_title(f"``{modname}``"), f".. automodule:: {modname}", "   :no-members:", "",
             ".. currentmodule:: None", ""]
    if submodules:
        lines += [".. rubric:: Modules", "", ".. autosummary::", ""] + [f"   ~{m}" for m in submodules] + [""]
    if elsewhere:
        lines += [".. rubric:: Names available here, documented where they are defined", "",
                  ".. autosummary::", ""] + [f"   ~{target}" for target in elsewhere] + [""]
    if own:
        lines += [".. rubric:: Contents", "", ".. autosummary::", ""] + [
            f"   ~{modname}.{n}" for n, _ in own] + [""]
        for name, obj in own:
            kind = _kind(obj)
            if kind in ("class", "exception"):
                lines += [f".. auto{kind}:: {modname}.{name}", "   :members:", ""]
            elif kind == "function":
                lines += [f".. autofunction:: {modname}.{name}", ""]
            else:
                lines += [f".. autodata:: {modname}.{name}"] + ([] if _short_value(obj) else ["   :no-value:"]) + [""]
    return "\n".join(lines)


LAYERS = [
    ("The package", ["femgran"]),
    ("Command line (``cli``)", ["femgran.cli"]),
    ("Report (``report``)", ["femgran.report"]),
    ("Study (``study``)", ["femgran.study"]),
    ("Coupling (``coupling``)", ["femgran.coupling"]),
    ("Lattice (``lattice``)", ["femgran.lattice"]),
    ("Finite elements (``fem``)", ["femgran.fem"]),
    ("Base", ["femgran.materials", "femgran.paper", "femgran.limits", "femgran.errors"]),
]


def write_api(folder: Path) -> None:
    """Write ``folder/index.rst`` and one page per public module; rewrite only what changed."""
    modules = public_modules()
    homes = {}  # (module, name) -> module itself if documented there, else the full name of the entry
    documented: dict = {}  # id(obj) of a class/function -> its home
    # the defining module first (deepest first), so a package's re-export links to its definition
    for modname in sorted(modules, key=lambda m: -m.count(".")):
        module = importlib.import_module(modname)
        own = _assigned_names(module)
        for name in exported_names(module):
            obj = getattr(module, name)
            home = _home(obj, name, modules)
            if home is None:  # data, or defined in a private module: documented by the first that binds it
                if inspect.isclass(obj) or inspect.isfunction(obj):
                    home = documented.setdefault(id(obj), f"{modname}.{name}").rsplit(".", 1)[0]
                elif name in own:
                    home = modname
                else:
                    home = _data_home(module, name, modules) or modname
            homes[(modname, name)] = f"{home}.{name}" if home != modname else modname
    pages = {"index.rst": api_index(modules)}
    for m in modules:
        pages[f"{m}.rst"] = module_page(m, modules, homes)
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in pages.items():
        path = folder / name
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
    for stale in folder.glob("*.rst"):
        if stale.name not in pages:
            stale.unlink()


def _data_home(module, name: str, modules: list[str]) -> str | None:
    """The public module whose source assigns the data ``name`` that ``module`` re-exports."""
    obj = getattr(module, name)
    for other in sorted(modules, key=lambda m: -m.count(".")):
        mod = importlib.import_module(other)
        if other != module.__name__ and getattr(mod, name, None) is obj and name in _assigned_names(mod) \
                and name in exported_names(mod):
            return other
    return None


def api_index(modules: list[str]) -> str:
    lines = [_title("API reference"),
             "Every public module of every layer (``docs/architecture.md``: each imports only those below it),",
             "with the names of its ``__all__``. A package page lists what it re-exports and links each",
             "name to the module that defines it.", ""]
    placed = set()
    for title, roots in LAYERS:
        group = [m for m in modules if any(m == r or r != "femgran" and m.startswith(r + ".") for r in roots)]
        placed.update(group)
        lines += [_title(title, "-"), ".. toctree::", "   :maxdepth: 1", ""] + [f"   {m}" for m in group] + [""]
    rest = [m for m in modules if m not in placed]
    if rest:
        lines += [_title("Other modules", "-"), ".. toctree::", "   :maxdepth: 1", ""] + [f"   {m}" for m in rest]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------
# The command-line reference: every subcommand's --help, as argparse prints it.


def write_cli(path: Path) -> None:
    from femgran.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    lines = [_title("Command-line reference"),
             "Every subcommand of ``femgran`` with its options, as ``femgran COMMAND --help`` prints them",
             "(generated from the parser at each build). The user guide shows each in use.", "",
             _title("femgran", "-"), "::", ""]
    os.environ["COLUMNS"] = "100"
    lines += ["   " + line for line in parser.format_help().splitlines()] + [""]
    for name, p in sub.choices.items():
        lines += [_title(f"femgran {name}", "-"), "::", ""]
        lines += ["   " + line if line else "" for line in p.format_help().splitlines()] + [""]
    text = "\n".join(lines) + "\n"
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


# ---------------------------------------------------------------------------------------------
# Docstrings are written as plain text with numpydoc sections: |x| is an absolute value there, not
# a reStructuredText substitution.

_LITERAL = re.compile(r"(``.+?``|:[a-z:]+:`[^`]*`|`[^`]*`_?)")


def _escape_bars(line: str) -> str:
    """``|`` outside inline literals and roles escaped (an absolute value, not a substitution)."""
    parts = _LITERAL.split(line)
    return "".join(p if i % 2 else p.replace("|", "\\|") for i, p in enumerate(parts))


def _plain_docstring(app, what, name, obj, options, lines) -> None:
    if what in ("data", "attribute") and obj is not None and not inspect.isclass(obj):
        inherited = inspect.getdoc(type(obj))  # autodoc falls back on the type's docstring (dict, tuple, ...)
        if inherited and "\n".join(lines).strip() == inherited.strip():
            lines[:] = []
    lines[:] = [_escape_bars(line) for line in lines]


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _plain_docstring)


write_api(HERE / "api")
write_cli(HERE / "cli.rst")
