"""A magnet given in NumPy scalars meshes (their repr, np.float64(...), once aborted gmsh's parser)."""

import numpy as np
import pytest


@pytest.mark.gmsh
def test_numpy_scalar_geometry_meshes():
    from femgran.fem.magnet import MagnetSpec
    from femgran.fem.meshing import mesh_cylinder

    spec = MagnetSpec(diameter=np.float64(8.0) * 1e-3, height=np.float64(20.0) * 1e-3, mesh_size=4e-3)
    mesh = mesh_cylinder(spec.cylinder(), cache=False)
    assert mesh.tets.shape[0] > 0
    assert mesh.volume() == pytest.approx(np.pi * 4e-3**2 * 20e-3, rel=2e-2)
