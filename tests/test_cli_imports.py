"""Issue 22: ``femgran --version`` and ``femgran stiffness --json`` import only what they use.

Each command runs in a fresh interpreter (``sys.modules`` of this test process holds whatever other
tests imported); the test asserts which modules are *not* imported, never how long start-up takes
(wall times depend on the machine and its load: docs/validation.md, "CLI start-up").
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

# The FEM, meshing, plotting, magnetostatics and parallel stacks, and SciPy's heavy subpackages:
# no light command needs any of them.
HEAVY = ("gmsh", "skfem", "meshio", "pyvista", "vtk", "matplotlib", "magpylib", "dask", "pypardiso",
         "scipy.sparse", "scipy.sparse.linalg", "scipy.linalg", "scipy.optimize", "scipy.integrate",
         "scipy.interpolate", "scipy.special", "scipy.spatial", "scipy.stats")

# femgran's layers above the contact laws, and the other command groups: a rigid-magnet contact
# stiffness needs neither the FEM, the Bloch cell and its bands, the coupling nor the study.
NOT_FOR_STIFFNESS = ("femgran.fem", "femgran.coupling", "femgran.study", "femgran.lattice.cell",
                     "femgran.lattice.bands", "femgran.lattice.analysis", "femgran.lattice.complex",
                     "femgran.lattice.chain", "femgran.report.markdown", "femgran.report.figures",
                     "femgran._cache", "femgran._parallel", "femgran._eigen",
                     "femgran.cli.magnet", "femgran.cli.coupling", "femgran.cli.force", "femgran.cli.array_force",
                     "femgran.cli.array_force_table", "femgran.cli.run")

# The version is printed by the top-level parser: no command group, no output helpers, no numpy.
NOT_FOR_VERSION = ("numpy", "scipy", "femgran._io", "femgran.report", "femgran.cli.json_output",
                   "femgran.cli.lattice")

_CHILD = """
import contextlib, io, json, sys
from femgran.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    try:
        code = main({argv!r})
    except SystemExit as exc:  # argparse's --version action exits
        code = exc.code
print(json.dumps({{"code": code, "stdout": out.getvalue(), "modules": sorted(sys.modules)}}))
"""


def _run_fresh(argv: list[str]) -> dict:
    """``femgran.cli.main(argv)`` in a new interpreter: its exit code, its stdout and the modules it left loaded."""
    p = subprocess.run([sys.executable, "-c", _CHILD.format(argv=argv)], capture_output=True, text=True,
                       timeout=120, env=dict(os.environ))
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def _loaded(modules: list[str], names) -> list[str]:
    """The loaded modules among ``names`` and their submodules."""
    return sorted(m for m in modules if any(m == n or m.startswith(n + ".") for n in names))


def test_version_imports_no_numpy_and_no_command():
    r = _run_fresh(["--version"])
    assert r["code"] == 0 and r["stdout"].startswith("femgran ")
    assert _loaded(r["modules"], HEAVY + NOT_FOR_STIFFNESS + NOT_FOR_VERSION) == []


def test_stiffness_json_imports_only_the_contact_laws():
    r = _run_fresh(["stiffness", "--json"])
    assert r["code"] == 0
    assert {"K_N", "eta2"} <= set(json.loads(r["stdout"]))  # the command ran (its keys: test_cli_golden.py)
    assert _loaded(r["modules"], HEAVY + NOT_FOR_STIFFNESS) == []


@pytest.mark.parametrize("name", ["femgran.cli._options", "femgran.cli"])
def test_cli_core_imports_no_numpy(name):
    """The top-level parser's modules stay numpy-free (they are imported by every command, --version too)."""
    r = subprocess.run([sys.executable, "-c", f"import json, sys, {name}; print(json.dumps(sorted(sys.modules)))"],
                       capture_output=True, text=True, timeout=120, check=True)
    assert _loaded(json.loads(r.stdout), ("numpy", "scipy", "femgran._io", "femgran.fem")) == []
