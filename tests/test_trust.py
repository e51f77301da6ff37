"""Issue 19: no code runs from a user's file, no user file is deleted, no input hangs the machine.

Each case drives ``femgran.cli.main`` in-process and asserts the contract: exit 2 for bad
input (1 for a failed computation), one stderr line naming the option or file, no
traceback, nothing created, nothing that was there changed or removed.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from femgran.cli import main

ROOT = Path(__file__).resolve().parents[1]
TALL_VTU = ROOT / "meshes" / "tall_D10mm_H42.94mm.vtu"


def _snapshot(root: Path) -> dict:
    """Every path under ``root`` with its bytes (files) or None (folders, links)."""
    out = {}
    for p in sorted(root.rglob("*")):
        out[str(p.relative_to(root))] = p.read_bytes() if p.is_file() and not p.is_symlink() else None
    return out


def _refused(argv, capsys, code=2) -> str:
    rc = main(argv)
    _, err = capsys.readouterr()
    assert rc == code, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# ----------------------------------------------------------------------------- security: mesh files never run scripts

SCRIPTS = {
    "system.msh": 'System "echo pwned > {marker}";\n',
    "exit.msh": "Exit;\n",
    "include.msh": 'Include "system.msh";\n',
    "merge.msh": 'Merge "other.geo";\n',
    "leading-blank.msh": '\n\nSystem "echo pwned > {marker}";\n$MeshFormat\n',
    "geo-as.vtu": 'System "echo pwned > {marker}";\n',
    "geo-as.mesh": 'System "echo pwned > {marker}";\n',
    "comment-first.msh": '$Comments\nSystem "echo pwned > {marker}";\n$EndComments\n',
}


@pytest.mark.parametrize("command", ["modes", "compliance"])
@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_a_mesh_file_never_runs_a_gmsh_script(name, command, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "pwned"
    for n, text in SCRIPTS.items():
        (tmp_path / n).write_text(text.format(marker=marker))
    (tmp_path / "other.geo").write_text(f'System "echo pwned > {marker}";\n')
    before = _snapshot(tmp_path)
    argv = [command, "--mesh", name] + (["--interface", "1", "--fix", "2:xyz"] if command == "compliance" else [])
    line = _refused(argv, capsys)
    assert name in line
    assert not marker.exists(), "the file was run as a script"
    assert _snapshot(tmp_path) == before


def test_a_real_gmsh_mesh_is_still_read(tmp_path):
    """The header check lets gmsh's own files through (written by gmsh, format 4.1 and 2.2)."""
    import gmsh

    from femgran.fem import read_mesh

    for version in (4.1, 2.2):
        path = tmp_path / f"box{version}.msh"
        gmsh.initialize(readConfigFiles=False, interruptible=False)
        try:
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.model.occ.addBox(0, 0, 0, 1, 1, 1)
            gmsh.model.occ.synchronize()
            gmsh.model.addPhysicalGroup(3, [1], name="steel")
            gmsh.option.setNumber("Mesh.MeshSizeMax", 0.5)
            gmsh.model.mesh.generate(3)
            gmsh.option.setNumber("Mesh.MshFileVersion", version)
            gmsh.write(str(path))
        finally:
            gmsh.finalize()
        mesh = read_mesh(path)
        assert list(mesh.volumes) == ["steel"]
        # the unit cube's volume from its tetrahedra, to round-off
        p, t = mesh.points, mesh.tets
        a, b, c, d = (p[t[:, i]] for i in range(4))
        import numpy as np
        vol = np.abs(np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a)).sum() / 6
        assert vol == pytest.approx(1.0, rel=1e-9)


# ----------------------------------------------------------------------------- hangs and unbounded reads


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "folder"])
def test_a_mesh_that_is_not_a_regular_file_is_refused_without_reading(kind, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    path = {"fifo": tmp_path / "pipe.msh", "dev-zero": Path("/dev/zero"), "folder": tmp_path / "dir.vtu"}[kind]
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "folder":
        path.mkdir()
    line = _refused(["modes", "--mesh", str(path)], capsys)
    assert "regular file" in line
