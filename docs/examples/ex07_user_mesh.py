"""
Your own mesh: the modes of any body
====================================

``femgran modes --mesh FILE`` solves any tetrahedral body given as a mesh file with named groups
(gmsh ``.msh``, or anything meshio reads). The same from Python: here a small steel cantilever,
4 mm x 4 mm x 30 mm, written with meshio as a gmsh file with a volume group ``steel`` and the
surface groups ``base`` (clamped) and ``top``; read back with
:func:`femgran.fem.meshing.read_mesh`, assembled with P2 elements
(:func:`femgran.fem.elasticity.assemble_elasticity`) and solved
(:func:`femgran.fem.modes.solve_modes`). The first bending frequency is compared with
Euler–Bernoulli's. A second or two.

Run: ``python docs/examples/ex07_user_mesh.py``
"""

import itertools
import math
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import meshio
import numpy as np
from PIL import Image

from femgran import STEEL_440C
from femgran.fem.elasticity import assemble_elasticity
from femgran.fem.meshing import read_mesh
from femgran.fem.modes import solve_modes
from femgran.report.modeshapes import render_mode_png

# %%
# A structured tetrahedral mesh, in mm: the beam along y, each hexahedron cut into six tetrahedra.
b, L = 4.0, 30.0
nx, ny, nz = 2, 15, 2
grid = np.stack(np.meshgrid(np.linspace(0, b, nx + 1), np.linspace(0, L, ny + 1), np.linspace(0, b, nz + 1),
                            indexing="ij"), axis=-1).reshape(-1, 3)
index = np.arange(grid.shape[0]).reshape(nx + 1, ny + 1, nz + 1)
tets = []
for i, j, k in itertools.product(range(nx), range(ny), range(nz)):
    corner = {c: index[i + c[0], j + c[1], k + c[2]] for c in itertools.product((0, 1), repeat=3)}
    for order in itertools.permutations(range(3)):  # the six paths from corner 000 to 111
        path, c = [(0, 0, 0)], [0, 0, 0]
        for axis in order:
            c[axis] = 1
            path.append(tuple(c))
        tets.append([corner[p] for p in path])
tets = np.array(tets)
p = grid[tets]
flip = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0]) < 0
tets[flip] = tets[flip][:, [1, 0, 2, 3]]  # positive volumes

# the boundary triangles on y = 0 (base) and y = L (top): faces of the tetrahedra lying there
faces = np.vstack([tets[:, f] for f in ([0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3])])
base = faces[np.all(grid[faces][:, :, 1] == 0.0, axis=1)]
top = faces[np.all(grid[faces][:, :, 1] == L, axis=1)]

workdir = tempfile.TemporaryDirectory()
mesh_file = Path(workdir.name) / "cantilever.msh"
meshio.write(mesh_file, meshio.Mesh(
    grid, [("tetra", tets), ("triangle", np.vstack([base, top]))],
    cell_data={"gmsh:physical": [np.full(len(tets), 1), np.r_[np.full(len(base), 2), np.full(len(top), 3)]],
               "gmsh:geometrical": [np.full(len(tets), 1), np.r_[np.full(len(base), 2), np.full(len(top), 3)]]},
    field_data={"steel": np.array([1, 3]), "base": np.array([2, 2]), "top": np.array([3, 2])}),
    file_format="gmsh22", binary=False)

# %%
# Read, assemble, solve: the library calls behind ``femgran modes --mesh cantilever.msh
# --mesh-units mm --material steel-440C --fix base``.
mesh = read_mesh(mesh_file, units="mm")
print(f"{len(mesh.tets)} tetrahedra, volumes {sorted(mesh.volumes)}, surfaces {sorted(mesh.facets)}")
model = assemble_elasticity(mesh, STEEL_440C, element_order=2, clamp=("base",))
modes = solve_modes(model, 6)
for r in modes.records():
    print(f"{r['f_Hz']:10.1f} Hz  {r['kind']:<10} {r['polarisation'] or ''}")

E, rho = STEEL_440C.E, STEEL_440C.rho
bm, Lm = b * 1e-3, L * 1e-3
f_eb = 1.8751**2 / (2 * math.pi * Lm**2) * math.sqrt(E * bm**4 / 12 / (rho * bm**2))
print(f"first bending mode {modes.frequencies[0]:.0f} Hz; Euler-Bernoulli {f_eb:.0f} Hz "
      f"({100 * (modes.frequencies[0] / f_eb - 1):+.1f} %: shear and rotary inertia, and the coarse mesh)")

# %%
# The first two modes: the two bending directions of the square section.
fig, axes = plt.subplots(1, 2, figsize=(6, 4), layout="constrained")
for i, ax in enumerate(axes):
    png = render_mode_png(model, modes.shapes[:, i], Path(workdir.name) / f"mode{i}.png", window_size=(360, 560))
    ax.imshow(Image.open(png))
    ax.set_title(f"{modes.frequencies[i]:.0f} Hz", fontsize=9)
    ax.set_axis_off()
workdir.cleanup()
plt.show()
