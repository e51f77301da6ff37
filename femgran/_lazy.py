"""Lazy package namespaces (PEP 562): a name is imported from its module when first used.

``femgran``, ``femgran.lattice`` and ``femgran.fem`` export many names from modules that pull in
SciPy's optimisers, scikit-fem or meshio; a command that needs one contact law should not pay for
them. :func:`attach` gives a package a module ``__getattr__`` that imports the owning module on the
first access of a name (then caches it in the package), and a ``__dir__`` listing every export.
"""

from __future__ import annotations

import importlib

__all__ = ["attach"]


def attach(package: str, exports: dict) -> tuple:
    """(``__getattr__``, ``__dir__``, ``__all__``) for ``package`` exporting ``exports``.

    ``exports`` maps a submodule, relative to ``package`` (``".contact"``), to the names it
    provides. Assign the three in the package's ``__init__``:
    ``__getattr__, __dir__, __all__ = attach(__name__, {...})``.
    """
    owner = {name: module for module, names in exports.items() for name in names}
    names = sorted(owner)

    def __getattr__(name: str):
        module = owner.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module, package), name)
        setattr(importlib.import_module(package), name, value)
        return value

    def __dir__():
        return names

    return __getattr__, __dir__, names
