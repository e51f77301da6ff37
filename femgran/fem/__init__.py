"""Finite-element model of the magnets (gmsh geometry, scikit-fem elasticity, eigenmodes).

Importing this package imports scikit-fem; gmsh, meshio and pyvista are imported
only by the functions that use them.
"""

from .elasticity import ElasticModel, assemble_elasticity, to_skfem
from .geometry import CylinderSpec, TetMesh
from .meshing import build_cylinder_mesh, cache_dir, load_mesh, mesh_cylinder, read_mesh, save_mesh

__all__ = [
    "CylinderSpec", "TetMesh", "build_cylinder_mesh", "mesh_cylinder", "save_mesh", "load_mesh", "read_mesh", "cache_dir",
    "ElasticModel", "assemble_elasticity", "to_skfem",
]
