"""The layering of docs/architecture.md, as import-linter checks it (contracts in pyproject.toml)."""

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _lint(cwd: Path) -> subprocess.CompletedProcess:
    exe = shutil.which("lint-imports")
    # import-linter is in the test extra: missing, it fails (a skip would pass silently)
    assert exe is not None, "lint-imports not found: pip install '.[test]'"
    return subprocess.run([exe], cwd=cwd, capture_output=True, text=True, timeout=120)


def test_layers_are_kept():
    r = _lint(ROOT)
    assert r.returncode == 0, r.stdout[-3000:]
    assert "0 broken" in r.stdout


def test_an_upward_import_breaks_the_contract(tmp_path):
    """A copy of the package with ``fem`` importing the lattice side fails the check."""
    shutil.copytree(ROOT / "femgran", tmp_path / "femgran")
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    with open(tmp_path / "femgran" / "fem" / "magnet.py", "a") as f:
        f.write("\nimport femgran.lattice  # an upward import, on purpose\n")
    r = _lint(tmp_path)
    assert r.returncode != 0
    assert "femgran.fem is not allowed to import femgran.lattice" in r.stdout


def test_import_femgran_stays_light():
    code = ("import sys, femgran, femgran.cli; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('gmsh', 'skfem', 'pyvista', 'matplotlib', 'meshio', 'vtk')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
