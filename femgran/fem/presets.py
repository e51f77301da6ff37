"""Write the preset magnet meshes (tall and short, default resolution) to a folder.

    python -m femgran.fem.presets meshes/
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .magnet import short_magnet, tall_magnet
from .meshing import build_cylinder_mesh, save_mesh

__all__ = ["write_preset_meshes"]


def write_preset_meshes(folder) -> dict:
    """Mesh the presets with gmsh and save them (VTU + group table) with a ``presets.json`` index."""
    folder = Path(folder)
    index = {}
    for name, spec in (("tall", tall_magnet()), ("short", short_magnet())):
        mesh = build_cylinder_mesh(spec.cylinder())
        fname = f"{name}_D{spec.diameter * 1e3:g}mm_H{spec.height * 1e3:g}mm.vtu"
        save_mesh(mesh, folder / fname)
        index[name] = {"file": fname, "diameter_m": spec.diameter, "height_m": spec.height,
                       "nodes": int(mesh.points.shape[0]), "elements": int(mesh.tets.shape[0]),
                       "volume_m3": mesh.volume()}
    (folder / "presets.json").write_text(json.dumps(index, indent=2) + "\n")
    return index


if __name__ == "__main__":  # pragma: no cover
    print(json.dumps(write_preset_meshes(sys.argv[1] if len(sys.argv) > 1 else "meshes"), indent=2))
