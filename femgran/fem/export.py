"""Mode shapes as files: VTU through meshio (opens in ParaView); pictures are drawn in femgran.report."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._io import atomic_write_mesh
from .elasticity import ElasticModel

__all__ = ["mode_to_meshio", "write_mode_vtu"]


def mode_to_meshio(model: ElasticModel, shape: np.ndarray, name: str = "displacement"):
    """A meshio.Mesh of the body with the mode's nodal displacement as point data."""
    import meshio

    mesh = model.mesh
    cell_type = "tetra10" if mesh.order == 2 else "tetra"
    u = model.nodal_displacement(shape)
    return meshio.Mesh(mesh.points, [(cell_type, mesh.tets)],
                       point_data={name: u, f"{name}_magnitude": np.linalg.norm(u, axis=1)})


def write_mode_vtu(model: ElasticModel, shape: np.ndarray, path) -> Path:
    """Write one mode shape to a VTU file (atomically)."""
    return atomic_write_mesh(path, mode_to_meshio(model, shape))
