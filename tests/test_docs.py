"""The documentation site cannot have holes: every public name has a docstring, every example a title.

The API reference (docs/conf.py) documents, for every public module (no path component starting
with ``_``), the names of its ``__all__`` (or, without one, the functions and classes it defines);
autodoc leaves out members without a docstring, so a missing one would be a missing entry.
The site itself is built, with the gallery executed, by ``.ci/run``
(``python -m sphinx -W --keep-going -b html docs OUTDIR``).
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
from pathlib import Path

import femgran

EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"


def public_modules() -> list[str]:
    names = [m.name for m in pkgutil.walk_packages(femgran.__path__, "femgran.")
             if not any(part.startswith("_") for part in m.name.split("."))]
    return ["femgran"] + sorted(names)


def exported(module) -> list[str]:
    """``__all__`` without dunder names, or the public functions and classes the module defines."""
    names = getattr(module, "__all__", None)
    if names is None:
        names = [n for n, obj in vars(module).items() if not n.startswith("_")
                 and getattr(obj, "__module__", None) == module.__name__
                 and (inspect.isclass(obj) or inspect.isfunction(obj))]
    return [n for n in names if not (n.startswith("__") and n.endswith("__"))]


def _members(cls):
    """The public methods and properties a class defines itself (what autodoc's :members: lists)."""
    for name, attr in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(attr, property):
            yield name, attr.fget
        elif isinstance(attr, (classmethod, staticmethod)):
            yield name, attr.__func__
        elif inspect.isfunction(attr):
            yield name, attr


def undocumented() -> list[str]:
    missing, seen = [], set()
    for modname in public_modules():
        module = importlib.import_module(modname)
        if not (module.__doc__ or "").strip():
            missing.append(modname)
        for name in exported(module):
            obj = getattr(module, name)  # a name in __all__ that does not exist fails here
            if not (inspect.isclass(obj) or inspect.isfunction(obj)) or id(obj) in seen:
                continue
            seen.add(id(obj))
            qual = f"{obj.__module__}.{obj.__qualname__}"
            if not (obj.__doc__ or "").strip():
                missing.append(qual)
            if inspect.isclass(obj):
                missing += [f"{qual}.{m}" for m, f in _members(obj) if not (f.__doc__ or "").strip()]
    return missing


def test_every_public_module_function_and_class_has_a_docstring():
    missing = undocumented()
    holes = sorted(set(missing))
    assert not holes, "public names without a docstring (the API reference would miss them):\n" + "\n".join(holes)


def test_every_public_module_is_importable_and_its_all_resolves():
    for modname in public_modules():
        module = importlib.import_module(modname)
        for name in getattr(module, "__all__", []):
            assert hasattr(module, name), f"{modname}.__all__ names {name!r}, which it does not have"


def test_gallery_examples_have_a_title():
    """sphinx-gallery takes each example's title from its docstring: a title line underlined with '='."""
    scripts = sorted(EXAMPLES.glob("ex*.py"))
    assert len(scripts) >= 8
    for script in scripts:
        doc = ast.get_docstring(ast.parse(script.read_text()), clean=False) or ""
        lines = doc.strip("\n").splitlines()
        assert len(lines) >= 2 and re.fullmatch(r"=+", lines[1]) and len(lines[1]) >= len(lines[0]), \
            f"{script.name}: the docstring must start with a title underlined by '='"
        assert re.search(r"^ex\d+_", script.name), "docs/conf.py executes the examples named ex<N>_*.py"
