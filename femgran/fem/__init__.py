"""Finite-element model of the magnets (gmsh geometry, scikit-fem elasticity, eigenmodes).

Importing this package imports scikit-fem; gmsh, meshio and pyvista are imported
only by the functions that use them.
"""

from .._lazy import attach

# names are imported from their modules when first used (femgran._lazy): a command that needs one
# contact law does not import SciPy's optimisers or scikit-fem
__getattr__, __dir__, _names = attach(__name__, {
    '.elasticity': ['ElasticModel', 'assemble_elasticity', 'to_skfem'],
    '.geometry': ['CylinderSpec', 'TetMesh'],
    '.meshing': ['build_cylinder_mesh', 'cache_dir', 'load_mesh', 'mesh_cylinder', 'read_mesh', 'save_mesh'],
})
__all__ = ['CylinderSpec', 'TetMesh', 'build_cylinder_mesh', 'mesh_cylinder', 'save_mesh', 'load_mesh', 'read_mesh',
    'cache_dir', 'ElasticModel', 'assemble_elasticity', 'to_skfem']
