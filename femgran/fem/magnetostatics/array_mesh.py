"""The 3D tetrahedral mesh of a bead chain on a magnet array (gmsh, one analytic size field).

Frame (DESIGN §1): x along the chain, y vertical (the magnets' axes, their bases at y = 0), z
transverse. Only z >= 0 is meshed (the vertical plane through the chain axis is a mirror plane) and
x >= 0 (a finite chain is mirror symmetric about its middle; the periodic cell is 0 <= x <= a/2,
the plane x = 0 through a bead's centre and x = a/2 through its contact with the next bead).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import ComputationError
from ..meshing import _gmsh_session


@dataclass(frozen=True)
class _ArrayGeometry:
    """Everything that defines the mesh, SI [m]. Beads indexed 0..N-1 along x; ``xs`` their centres.

    ``n_beads = 0`` is the periodic cell. Contacts: with ``gap > 0`` the beads are whole spheres at
    that gap from the magnet face and from each other (pitch ``2 Rb + gap``); with ``gap = 0`` each
    contact is a flat of radius ``flat_m`` (bead–magnet) / ``flat_b`` (bead–bead) with the flats
    ``sep`` apart (pitch ``2 (Rb - s_b) + sep``).
    """

    n_beads: int
    Rm: float
    H: float
    Rb: float
    gap: float
    flat_m: float
    flat_b: float
    sep: float
    box: float  # half-size of the air box, in units of the system's extent
    level: float

    @property
    def periodic(self) -> bool:
        return self.n_beads == 0

    @property
    def s_m(self) -> float:
        return self.Rb - math.sqrt(self.Rb**2 - self.flat_m**2) if self.gap == 0 else 0.0

    @property
    def s_b(self) -> float:
        return self.Rb - math.sqrt(self.Rb**2 - self.flat_b**2) if self.gap == 0 else 0.0

    @property
    def delta(self) -> float:
        """The separation at a contact (flats apart, or the gap) [m]."""
        return self.gap if self.gap > 0 else self.sep

    @property
    def pitch(self) -> float:
        return 2 * self.Rb + self.gap if self.gap > 0 else 2 * (self.Rb - self.s_b) + self.sep

    @property
    def yc(self) -> float:
        """Height of the bead centres."""
        return self.H + self.delta + self.Rb - self.s_m

    def xs(self) -> np.ndarray:
        """Bead (= magnet) centres along x, all of them (the mirror images included)."""
        if self.periodic:
            return np.array([0.0])
        return (np.arange(self.n_beads) - 0.5 * (self.n_beads - 1)) * self.pitch

    def modelled(self) -> np.ndarray:
        """Indices of the beads with a part in x >= 0."""
        return np.flatnonzero(self.xs() >= -1e-12 * self.Rb)

    def extent(self) -> tuple[float, float, float]:
        """The air box: x_max, (y_min, y_max), z_max."""
        top = self.yc + self.Rb
        span = max(top, float(self.xs().max()) + self.Rb if not self.periodic else 0.0, self.Rb, self.Rm)
        L = self.box * span
        xmax = 0.5 * self.pitch if self.periodic else float(self.xs().max()) + L
        return xmax, (-L, top + L), L


#: Near a contact the bead's surface is meshed so that a facet's sag h²/8Rb is ``_SAG`` of the local
#: gap (the gap, the force's seat, would be too wide by that much on straight facets).
#: At a contact: elements of ``_ALPHA`` x the local gap (P1 is exact for the gap's linear potential
#: profile, so one element across suffices), growing by ``_BETA`` per unit distance from its mid-surface.
_ALPHA, _BETA = 1.0, 0.4
_SAG = 0.005
#: Factors on each part's sizes (``level`` scales them all), tuned on the periodic cell at D = 10 mm by
#: halving one part at a time (F's change: facet sag +2.5 %, magnet edges +1 %, bead +0.5 %, magnet
#: and far air +0.3 %, contacts -0.1 % at 4x the unknowns): ``benchmarks/bench_array_force.py``.
_FACTORS = {"far": 1.0, "magnet": 1.0, "edge": 0.35, "bead": 0.7, "sag": 0.35, "contact": 2.0}
#: gmsh's 3D algorithm (HXT, 10) and the quality below which its optimiser reworks a tetrahedron. At
#: gmsh's default threshold (0.3) optimising took 85 % of an entry's time; at 0.1 it still removes the
#: slivers (without it Newton stalls) in a seventh of the time, and F and F0 stay as accurate for the
#: size (benchmarks/bench_array_force.py, 5.).
_ALGORITHM_3D = 10
_OPTIMIZE_THRESHOLD = 0.1


def _size_expr(g: _ArrayGeometry, scale: float) -> str:
    """gmsh MathEval size field in gmsh units (lengths / ``scale``)."""
    s = g.level
    f = lambda v: f"({float(v) / scale!r})"  # a length in gmsh units
    n = lambda v: f"({float(v)!r})"  # a pure number
    xmax, (ylo, yhi), zmax = g.extent()
    Lm, Rb, d = min(g.Rm, g.H), g.Rb, g.delta
    F = _FACTORS
    terms = [f(s * F["far"] * max(yhi - ylo, zmax) / 12)]
    xs = g.xs()[g.modelled()]
    for x0 in xs:
        rho = f"Sqrt((x - {f(x0)})^2 + z^2)"
        dm = f"Sqrt(Max(0, {rho} - {f(g.Rm)})^2 + Max(0, Max(-y, y - {f(g.H)}))^2)"  # to the magnet
        terms.append(f"{f(s * F['magnet'] * Lm / 5)} + {n(0.3 * s)} * {dm}")
        for ye in (0.0, g.H):  # the magnet's edges: the field is log-singular there
            terms.append(f"{f(s * F['edge'] * Lm / 12)} + {n(0.4 * s)} * Sqrt(({rho} - {f(g.Rm)})^2 + (y - {f(ye)})^2)")
        # bead-magnet contact: the gap d + (rho^2 - flat^2)/2Rb, one element across it
        ym = g.H + 0.5 * d
        gm = f"({f(d)} + Max(0, (x - {f(x0)})^2 + z^2 - {f(g.flat_m)}^2) / {f(2 * Rb)})"
        db = f"Max(0, Sqrt((x - {f(x0)})^2 + (y - {f(g.yc)})^2 + z^2) - {f(Rb)})"
        terms.append(f"{f(s * F['bead'] * Rb / 7)} + {n(0.3 * s)} * {db}")
        ds = f"Abs(Sqrt((x - {f(x0)})^2 + (y - {f(g.yc)})^2 + z^2) - {f(Rb)})"  # to the bead's surface
        terms.append(f"{n(s * F['sag'] * math.sqrt(8 * _SAG * Rb / scale))} * Sqrt({gm}) + {n(0.3 * s)} * {ds}")
        sc = s * F["contact"]
        terms.append(f"Max({f(sc * d)}, {n(_ALPHA * sc)} * {gm} + {n(_BETA * sc)} * Abs(y - {f(ym)}))")
    contacts = [0.5 * g.pitch] if g.periodic else [x0 + 0.5 * g.pitch for x0 in g.xs()[:-1] if x0 + 0.5 * g.pitch > -g.Rb]
    for xc in contacts:  # bead-bead contacts: the gap d + (rho^2 - flat^2)/Rb
        gb = f"({f(d)} + Max(0, (y - {f(g.yc)})^2 + z^2 - {f(g.flat_b)}^2) / {f(Rb)})"
        sc = s * F["contact"]
        terms.append(f"Max({f(sc * d)}, {n(_ALPHA * sc)} * {gb} + {n(_BETA * sc)} * Abs(x - {f(xc)}))")
        for x0 in (xc - 0.5 * g.pitch, xc + 0.5 * g.pitch):
            ds = f"Abs(Sqrt((x - {f(x0)})^2 + (y - {f(g.yc)})^2 + z^2) - {f(Rb)})"
            terms.append(f"{n(s * F['sag'] * math.sqrt(8 * _SAG * Rb / scale))} * Sqrt({gb}) + {n(0.3 * s)} * {ds}")
    expr = terms[0]
    for t in terms[1:]:
        expr = f"Min({expr}, {t})"
    return expr


def _gmsh_array_mesh(g: _ArrayGeometry):
    """Vertices (n, 3) [m], tetrahedra (m, 4) and their region labels (m,), and the region names.

    Regions: ``"air"``, ``"magnet:k"``, ``"bead:k"`` (k the bead/magnet index along the chain).
    gmsh works in units of the bead radius (OpenCASCADE's tolerance is absolute).
    """
    L = g.Rb
    xmax, (ylo, yhi), zmax = g.extent()
    xs = g.xs()
    with _gmsh_session() as gmsh:
        occ = gmsh.model.occ
        gmsh.model.add("array")
        box = occ.addBox(0, ylo / L, 0, xmax / L, (yhi - ylo) / L, zmax / L)
        bodies = {}
        for k in g.modelled():
            x0 = xs[k] / L
            cyl = occ.addCylinder(x0, 0, 0, 0, g.H / L, 0, g.Rm / L)
            sph = occ.addSphere(x0, g.yc / L, 0, g.Rb / L)
            if g.gap == 0:  # the flats: cut the caps off
                big = 4 * g.Rb / L
                cuts = [occ.addBox(x0 - big, g.yc / L - big, -big, 2 * big, big - (g.Rb - g.s_m) / L, 2 * big)]
                xf = (g.Rb - g.s_b) / L
                if g.periodic or k < g.n_beads - 1:
                    cuts.append(occ.addBox(x0 + xf, g.yc / L - big, -big, big, 2 * big, 2 * big))
                if g.periodic or k > 0:
                    cuts.append(occ.addBox(x0 - xf - big, g.yc / L - big, -big, big, 2 * big, 2 * big))
                out, _ = occ.cut([(3, sph)], [(3, c) for c in cuts])
                sph = out[0][1]
            for name, tag in ((f"magnet:{k}", cyl), (f"bead:{k}", sph)):
                clip = occ.addBox(0, ylo / L, 0, xmax / L, (yhi - ylo) / L, zmax / L)
                out, _ = occ.intersect([(3, tag)], [(3, clip)])
                if out:
                    bodies[name] = out[0][1]
        names = list(bodies)
        _, pieces = occ.fragment([(3, box)], [(3, bodies[nm]) for nm in names])
        label = {t: nm for nm, piece in zip(names, pieces[1:]) for _, t in piece}
        occ.synchronize()
        fld = gmsh.model.mesh.field.add("MathEval")
        gmsh.model.mesh.field.setString(fld, "F", _size_expr(g, L))
        gmsh.model.mesh.field.setAsBackgroundMesh(fld)
        for opt, v in (("MeshSizeExtendFromBoundary", 0), ("MeshSizeFromPoints", 0), ("MeshSizeFromCurvature", 0),
                       ("Algorithm", 6), ("Algorithm3D", _ALGORITHM_3D), ("Optimize", 1), ("OptimizeThreshold", _OPTIMIZE_THRESHOLD),
                       ("LcIntegrationPrecision", 1e-3)):
            gmsh.option.setNumber(f"Mesh.{opt}", v)
        gmsh.option.setNumber("General.NumThreads", 1)  # reproducible meshes
        try:
            gmsh.model.mesh.generate(3)
        except Exception as exc:  # gmsh raises bare Exceptions
            raise ComputationError(f"gmsh could not mesh the array: {exc}") from None
        tags, xyz, _ = gmsh.model.mesh.getNodes()
        index = np.zeros(int(tags.max()) + 1, dtype=np.int64)
        index[tags.astype(np.int64)] = np.arange(len(tags))
        regions = ["air"] + names
        tets, lab = [], []
        for _, v in gmsh.model.getEntities(3):
            types, _, nodes = gmsh.model.mesh.getElements(3, v)
            for t, nd in zip(types, nodes):
                if t != 4:
                    raise ComputationError(f"gmsh returned volume elements of type {t}, not linear tetrahedra")
                tt = index[np.asarray(nd, dtype=np.int64)].reshape(-1, 4)
                tets.append(tt)
                lab.append(np.full(len(tt), regions.index(label.get(v, "air"))))
        p = L * np.reshape(xyz, (-1, 3))
        return p, np.concatenate(tets), np.concatenate(lab), regions
