"""gmsh meshes of the public benchmarks (written to .msh files, never committed).

Each function writes a plain gmsh ``.msh`` (format 4.1) with named physical groups, the file a
user would bring to ``femgran modes --mesh``: the benchmark scripts and tests/test_public_benchmarks.py
read them back through :func:`femgran.fem.read_mesh` like any user mesh.

    plate(path, a, b, t, h, layers, order)   volume "plate"; faces x0, x1, y0, y1, bottom, top
    sphere(path, R, h, order)                volume "ball"; face "surface"
    cylinder(path, D, H, h, order)           volume "rod" along y; faces "base" (y 0), "top" (y H), "side"
"""

from __future__ import annotations

import math
from pathlib import Path


def _session():
    import gmsh

    gmsh.initialize(readConfigFiles=False, interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", 1)
    return gmsh


def _finish(gmsh, path, order):
    if order == 2:
        gmsh.option.setNumber("Mesh.SecondOrderLinear", 0)  # mid-edge nodes on the true surface
        gmsh.model.mesh.setOrder(2)
    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    gmsh.write(str(path))


def plate(path, a: float, b: float, t: float, h: float, layers: int = 2, order: int = 2) -> Path:
    """A plate [0, a] x [0, b] x [-t/2, t/2] of element size h.

    ``layers`` > 0: a triangle mesh extruded in that many layers of tetrahedra (flat elements, for
    thin plates); 0: an unstructured (Delaunay) tetrahedral mesh of the box.
    """
    gmsh = _session()
    try:
        occ = gmsh.model.occ
        gmsh.model.add("plate")
        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        gmsh.option.setNumber("Mesh.MeshSizeMin", h if layers else h / 4)
        if layers:
            s = occ.addRectangle(0, 0, -t / 2, a, b)
            occ.synchronize()
            out = occ.extrude([(2, s)], 0, 0, t, numElements=[layers], recombine=False)
            occ.synchronize()
            vol = [e[1] for e in out if e[0] == 3]
        else:
            vol = [occ.addBox(0, 0, -t / 2, a, b, t)]
            occ.synchronize()
            gmsh.option.setNumber("Mesh.Algorithm3D", 1)
        gmsh.model.addPhysicalGroup(3, vol, name="plate")
        tol = 1e-9 * max(a, b)
        names = {}
        for _, f in gmsh.model.getEntities(2):
            c = occ.getCenterOfMass(2, f)
            name = ("x0" if abs(c[0]) < tol else "x1" if abs(c[0] - a) < tol else
                    "y0" if abs(c[1]) < tol else "y1" if abs(c[1] - b) < tol else
                    "bottom" if c[2] < 0 else "top")
            names.setdefault(name, []).append(f)
        for name, tags in names.items():
            gmsh.model.addPhysicalGroup(2, tags, name=name)
        gmsh.model.mesh.generate(3)
        _finish(gmsh, path, order)
    finally:
        gmsh.finalize()
    return Path(path)


def sphere(path, radius: float, h: float, order: int = 2) -> Path:
    """A ball of ``radius`` meshed at size h (curved second-order nodes when ``order`` = 2)."""
    gmsh = _session()
    try:
        occ = gmsh.model.occ
        gmsh.model.add("sphere")
        v = occ.addSphere(0, 0, 0, radius)
        occ.synchronize()
        gmsh.model.addPhysicalGroup(3, [v], name="ball")
        gmsh.model.addPhysicalGroup(2, [e[1] for e in gmsh.model.getEntities(2)], name="surface")
        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", max(12, int(math.ceil(2 * math.pi * radius / h))))
        gmsh.option.setNumber("Mesh.Algorithm3D", 1)
        gmsh.model.mesh.generate(3)
        _finish(gmsh, path, order)
    finally:
        gmsh.finalize()
    return Path(path)


def cylinder(path, diameter: float, height: float, h: float, order: int = 2) -> Path:
    """A circular rod along y, base y = 0, top y = ``height``, meshed at size h (curved P2 when ``order`` = 2)."""
    gmsh = _session()
    try:
        occ = gmsh.model.occ
        gmsh.model.add("cylinder")
        v = occ.addCylinder(0, 0, 0, 0, height, 0, diameter / 2)
        occ.synchronize()
        gmsh.model.addPhysicalGroup(3, [v], name="rod")
        tol = 1e-9 * height
        names = {}
        for _, f in gmsh.model.getEntities(2):
            y = occ.getCenterOfMass(2, f)[1]
            names.setdefault("base" if abs(y) < tol else "top" if abs(y - height) < tol else "side", []).append(f)
        for name, tags in names.items():
            gmsh.model.addPhysicalGroup(2, tags, name=name)
        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", max(12, int(math.ceil(math.pi * diameter / h))))
        gmsh.model.mesh.generate(3)
        _finish(gmsh, path, order)
    finally:
        gmsh.finalize()
    return Path(path)


#: The hard simple support of the thick-plate benchmark: u_z and the tangential in-plane component
#: on each side face (x = 0, a: u_y, u_z; y = 0, b: u_x, u_z).
SIMPLE_SUPPORT = ("x0:yz", "x1:yz", "y0:xz", "y1:xz")
