"""The (r, z) mesh of magnet, sphere, air and its Kelvin image, by gmsh (one analytic size field)."""

from __future__ import annotations


from dataclasses import replace

import numpy as np

from ...errors import ComputationError
from ..meshing import _gmsh_session
from .model import _Setup


def _half_disc(occ, zc: float, rad: float) -> int:
    pts = [occ.addPoint(0, zc - rad, 0), occ.addPoint(rad, zc, 0), occ.addPoint(0, zc + rad, 0)]
    c = occ.addPoint(0, zc, 0)
    arcs = [occ.addCircleArc(pts[0], c, pts[1]), occ.addCircleArc(pts[1], c, pts[2])]
    s = occ.addPlaneSurface([occ.addCurveLoop(arcs + [occ.addLine(pts[2], pts[0])])])
    occ.remove([(0, c)])
    return s


def _size_expr(st: _Setup, R0: float) -> str:
    """gmsh MathEval mesh size: each body's size growing into the air, graded at the gap, corners and probes."""
    s, Lm = st.level, min(st.R, st.H)
    f = lambda v: f"({float(v)!r})"  # bracketed plain numbers: gmsh's parser aborts the process on a bad token
    terms = [f(s * R0 / 10)]
    if st.R > 0:
        d = f"Sqrt(Max(0, x - {f(st.R)})^2 + Max(0, Max(-y, y - {f(st.H)}))^2)"  # distance to the magnet
        terms.append(f"{f(s * Lm / 8)} + {f(0.3 * s)} * {d}")
        for zc in (0.0, st.H):  # the magnetisation current ends at the corners: log-singular field
            terms.append(f"{f(s * Lm / 80)} + {f(0.25 * s)} * Sqrt((x - {f(st.R)})^2 + (y - {f(zc)})^2)")
    if st.a > 0:
        terms.append(f"{f(s * st.a / 12)} + {f(0.3 * s)} * Max(0, Sqrt(x^2 + (y - {f(st.zs)})^2) - {f(st.a)})")
    if st.R > 0 and st.a > 0:  # two elements across the gap g + r²/2a, growing away from its mid-plane
        zg = st.H + 0.5 * st.g
        terms.append(f"{f(0.5 * s)} * ({f(st.g)} + x^2 / {f(2 * st.a)}) + {f(0.25 * s)} * Abs(y - {f(zg)})")
    h_probe = s * min(Lm or st.a, st.a or Lm) / 100
    for r, z in st.probes:  # pointwise B of P2 is only O(h²): refine where it is read
        terms.append(f"{f(h_probe)} + {f(0.12 * s)} * Sqrt((x - {f(r)})^2 + (y - {f(z)})^2)")
    expr = terms[0]
    for t in terms[1:]:
        expr = f"Min({expr}, {t})"
    return expr


def _on_circle(gmsh, tag: int, zc: float, rad: float) -> bool:
    lo, hi = gmsh.model.getParametrizationBounds(1, tag)
    xyz = np.reshape(gmsh.model.getValue(1, tag, [lo[0], 0.5 * (lo[0] + hi[0]), hi[0]]), (3, 3))
    return bool(np.allclose(np.hypot(xyz[:, 0], xyz[:, 1] - zc), rad, rtol=1e-9))


def _gmsh_mesh(st: _Setup):
    """Vertices (2, n) [m] and triangles per region of the (r, z) model with its Kelvin image.

    gmsh works in units of the largest body size: OpenCASCADE's tolerance (1e-7) is absolute.
    """
    L = max(st.R, st.H, st.a)
    st = replace(st, R=st.R / L, H=st.H / L, a=st.a / L, g=st.g / L, R0=st.R0 / L, reach=st.reach / L,
                 probes=tuple((r / L, z / L) for r, z in st.probes))
    zc, R0, zK = st.kelvin()
    with _gmsh_session() as gmsh:
        occ = gmsh.model.occ
        gmsh.model.add("magnetostatics")
        air, tools = _half_disc(occ, zc, R0), {}
        if st.R > 0:
            tools["magnet"] = occ.addRectangle(0, 0, 0, st.R, st.H)
        if st.a > 0:
            tools["sphere"] = _half_disc(occ, st.zs, st.a)
        _, pieces = occ.fragment([(2, air)], [(2, t) for t in tools.values()])
        names = {t: name for name, piece in zip(tools, pieces[1:]) for _, t in piece}
        names[_half_disc(occ, zK, R0)] = "kelvin"
        occ.synchronize()
        arcs = {}
        for key, z in (("air", zc), ("kel", zK)):
            arcs[key] = sorted((t for _, t in gmsh.model.getEntities(1) if _on_circle(gmsh, t, z, R0)),
                               key=lambda t: occ.getCenterOfMass(1, t)[1])
        T = [1, 0, 0, 0, 0, 1, 0, zK - zc, 0, 0, 1, 0, 0, 0, 0, 1]
        for k, a in zip(arcs["kel"], arcs["air"]):
            gmsh.model.mesh.setPeriodic(1, [k], [a], T)
        f = gmsh.model.mesh.field.add("MathEval")
        gmsh.model.mesh.field.setString(f, "F", _size_expr(st, R0))
        gmsh.model.mesh.field.setAsBackgroundMesh(f)
        for opt, v in (("MeshSizeExtendFromBoundary", 0), ("MeshSizeFromPoints", 0),
                       ("MeshSizeFromCurvature", 0), ("Algorithm", 6)):
            gmsh.option.setNumber(f"Mesh.{opt}", v)
        try:
            gmsh.model.mesh.generate(2)
        except Exception as exc:  # gmsh raises bare Exceptions
            raise ComputationError(f"gmsh could not mesh the (r, z) model: {exc}") from None
        tags, xyz, _ = gmsh.model.mesh.getNodes()
        index = np.zeros(int(tags.max()) + 1, dtype=np.int64)
        index[tags.astype(np.int64)] = np.arange(len(tags))
        regions = {}
        for _, s in gmsh.model.getEntities(2):
            _, _, nodes = gmsh.model.mesh.getElements(2, s)
            regions.setdefault(names.get(s, "air"), []).append(index[np.asarray(nodes[0], dtype=np.int64)])
        p = np.ascontiguousarray(L * np.reshape(xyz, (-1, 3))[:, :2].T)
        return p, {n: np.concatenate(v).reshape(-1, 3).T for n, v in regions.items()}
