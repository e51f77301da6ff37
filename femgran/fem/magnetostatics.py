"""The static pull of an axially magnetised NdFeB cylinder on a steel sphere on its axis (DESIGN §10).

Formulation
    Axisymmetric magnetostatics in the (r, z) half-plane (z the magnet's axis, base at z = 0, top
    face at z = H: DESIGN §1's y) with the azimuthal vector potential A_φ itself, not ψ = r A_φ:
    B_r = -∂A/∂z, B_z = A/r + ∂A/∂r. With A = 0 on the axis, A/r of a P2 function is bounded, so
    the energy density ν |B|² r is integrated accurately; the ψ form's weight 1/r makes the exact
    energy of discrete functions linear in r at the axis infinite, which quadrature only hides.
    Isoparametric P2 triangles (:class:`skfem.MeshTri2`): mid-edge nodes on the true circles.
    Magnet: B = μ0 μ_rec H + B_r e_z, i.e. reluctivity ν_m = 1/(μ0 μ_rec) and the source
    ∫ ν_m B_r e_z · curl v, the volume form of its side-surface magnetisation current (μ_rec = 1 is
    the rigid magnetisation of the closed-form field; μ_rec > 1 lets the field of the bead and of the
    magnet itself change M slightly).
Open boundary
    Exact, by a Kelvin transformation: the air is a half-disc of radius R0 about (0, z_c); the
    exterior ρ > R0 is inverted (x' = R0² x/ρ² about that centre, conformal in the (r, z) plane)
    onto a second half-disc. With A' = (R0/ρ')² A its energy is the same A-form weighted by
    (ρ'/R0)², and A' = A on the shared circle (its DOFs are identified; gmsh meshes the two arcs
    periodically). Infinity is the image disc's centre, on the axis (A' = 0).
Mesh
    gmsh (in-process) with one analytic size field: two elements across the gap g + r²/2a at its
    centre, growing away from the gap's mid-plane; graded at the magnet's corners (log-singular
    field); min(R, H)/8 in the magnet, a/12 in the sphere, growing 0.3 per unit distance into the air.
    ``level`` scales every size; level 1 gives F to ~1e-5 (F converges at about order 3 in h).
Sphere
    Linear μ_r, or the Fröhlich–Kennelly anhysteretic curve B = μ0 H + J_s H/(H + H_a),
    H_a = J_s/(μ0 (μ_i - 1)) (Fröhlich 1881, Kennelly 1891; common in FEM because H(B) is a root of
    a quadratic, so ν(|B|), dH/dB and the energy density ∫H dB are explicit), solved by Newton with
    an energy line search and the differential reluctivity ν I + (dH/dB - ν) B̂B̂ (SPD).
    ``"steel-440C"``: J_s = 1.6 T, μ_i = 200. These are NOT fitted to a measured 440C curve (we had
    none to cite): they are representative values for a hardened 17 %-Cr martensitic steel
    (polarisation diluted by Cr and carbides, below iron's 2.15 T; the modest permeability of
    quenched martensite). ``benchmarks/bench_force.py`` prints how F depends on them.
Force
    F_z = -∫_air T_zj ∂_j w dV, T = ν0 (B B - ½ B² I): the volume (weighted) Maxwell stress with w
    the P1 hat function equal to 1 on the sphere's nodes (Coulomb's one-element "eggshell"). On FEM
    fields this is the derivative of the discrete energy under a virtual motion of that layer, so it
    converges like the energy, where a contour integral of pointwise B² converges like B and is
    worst in the thin gap where the pull is made. Cross-check, virtual work: F = dΠ/dg from the
    energy Π = ∫ W(B) dV - ∫ source · A (minus the co-energy at the solution) at g ± δ, the mesh
    morphed by a harmonic displacement in a shell about the sphere, so both share one mesh
    (remeshing noise would swamp F δ).
Contact
    g = 0 is geometrically singular: ``gap=0`` solves at 20, 10, 5 µm and extrapolates the quadratic
    in g to 0 (F is linear in g there, the differences halve); its uncertainty is the change from
    the linear extrapolation through the two smallest gaps. The mesh error is a two-level Richardson
    estimate (sizes h and 2h, order 2 assumed: conservative).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from .. import paper
from ..errors import ComputationError
from .meshing import _gmsh_session

__all__ = ["BR_T", "RECOIL_MU", "MU0", "FrohlichCurve", "BH_CURVES", "ForceResult", "FieldResult",
           "bead_force", "magnet_field", "sphere_in_uniform_field"]

MU0 = 1.25663706212e-6  #: vacuum permeability [H/m] (CODATA 2018)
BR_T = 1.37  #: remanence of the paper's NdFeB magnets [T]
RECOIL_MU = 1.05  #: recoil relative permeability of sintered NdFeB
_BEAD_D = paper.BEAD_DIAMETER_M


@dataclass(frozen=True)
class FrohlichCurve:
    """Fröhlich–Kennelly B(H) = μ0 H + J_s H/(H + H_a), initial relative permeability μ_i.

    All functions take |B| [T] and return SI values; H(B) is the positive root of
    μ0 H² + (μ0 H_a + J_s - B) H - B H_a = 0 in its cancellation-free form.
    """

    Js_T: float
    mu_i: float

    @property
    def Ha(self) -> float:
        return self.Js_T / (MU0 * (self.mu_i - 1.0))

    def nu(self, b):
        """ν = H/B [m/H], and dH/dB [m/H]."""
        Ha, p = self.Ha, MU0 * self.Ha + self.Js_T - b
        disc = np.sqrt(p * p + 4 * MU0 * b * Ha)
        pos = p > 0
        nu = np.where(pos, 2 * Ha / np.where(pos, p + disc, 1.0), (disc - p) / (2 * MU0 * np.maximum(b, 1e-300)))
        H = nu * b
        return nu, 1.0 / (MU0 + self.Js_T * Ha / (H + Ha) ** 2)

    def energy(self, b):
        """Energy density W(B) = ∫_0^B H dB = B H - ∫_0^H B dH [J/m³]."""
        H = self.nu(b)[0] * b
        return b * H - (0.5 * MU0 * H * H + self.Js_T * (H - self.Ha * np.log1p(H / self.Ha)))


BH_CURVES = {"steel-440C": FrohlichCurve(Js_T=1.6, mu_i=200.0)}


@dataclass(frozen=True)
class ForceResult:
    """The pull on the bead.

    Attributes
    ----------
    F_N : float
        Attractive force magnet -> bead [N] (> 0 pulls the bead onto the face).
    F_error_estimate_rel : float
        Estimated relative error of F_N: two-level mesh Richardson, plus (gap 0) the
        extrapolation's uncertainty.
    gap_um : float
        The gap [µm] F_N is for (0 = touching, extrapolated).
    B_face_center_T : float
        B_z on the axis at the top face's centre [T], bead present (gap 0: extrapolated like F).
    method : str
    ndof : int
        Unknowns of the finest solve.
    timings_s : dict
    F_virtual_work_N : float or None
        The virtual-work cross-check at the (smallest solved) gap, when asked.
    gaps_solved_um, F_at_gaps_N : tuple
        The gaps solved and F there (finest mesh).
    field : FieldResult or None
        The finest solve's field (smallest gap), when asked.
    """

    F_N: float
    F_error_estimate_rel: float
    gap_um: float
    B_face_center_T: float
    method: str
    ndof: int
    timings_s: dict
    F_virtual_work_N: float | None = None
    gaps_solved_um: tuple = ()
    F_at_gaps_N: tuple = ()
    field: FieldResult | None = None


@dataclass(frozen=True)
class FieldResult:
    """B at points: ``points_m`` (n, 2) as (r, z) [m], ``B_T`` (n, 2) as (B_r, B_z) [T].

    For a whole field, ``triangles`` (m, 3) index ``points_m``, ``B_cells_T`` (m, 2) is B at their
    centroids (B_T at a vertex is one side's: B_t jumps across the magnet's side) and ``psi_Wb`` (n,)
    the flux function r A_φ [Wb/rad], whose contours are the field lines.
    """

    points_m: np.ndarray
    B_T: np.ndarray
    ndof: int
    triangles: np.ndarray | None = None
    B_cells_T: np.ndarray | None = None
    psi_Wb: np.ndarray | None = None


@dataclass(frozen=True)
class _Setup:
    """One configuration: magnet (R > 0) and/or sphere (a > 0), SI; ``level`` scales every mesh size."""

    R: float = 0.0
    H: float = 0.0
    Br: float = BR_T
    mu_rec: float = RECOIL_MU
    a: float = 0.0
    g: float = 0.0
    sphere: object = 100.0  # μ_r (float) or a FrohlichCurve
    B0: float = 0.0  # uniform applied B_z [T] (reduced-field problems)
    level: float = 1.0
    R0: float = 0.0  # Kelvin radius (0: from the extent)
    reach: float = 0.0  # points to probe lie within this distance of the origin
    probes: tuple = ()  # (r, z) points where B is wanted: the mesh is refined around them

    @property
    def zs(self) -> float:
        return self.H + self.g + self.a

    def kelvin(self) -> tuple[float, float, float]:
        """(z_c, R0, z_K): centre and radius of the air disc, centre of its Kelvin image."""
        top = self.zs + self.a if self.a > 0 else self.H
        zc, extent = 0.5 * top, max(math.hypot(max(self.R, self.a), 0.5 * top), self.reach + 0.5 * top)
        if self.R0 and self.R0 < 1.1 * extent:
            raise ValueError(f"air_radius must enclose magnet and bead: >= {1.1 * extent!r} m, got {self.R0!r} m")
        R0 = self.R0 or 1.25 * extent
        return zc, R0, zc + 3 * R0


# ----------------------------------------------------------------------------- mesh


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


# ----------------------------------------------------------------------------- model


def _spd_solve(K, b) -> np.ndarray:
    """x with K x = b, K SPD: SuperLU in symmetric mode (minimum degree on K + Kᵀ, diagonal pivots).

    On these 2D systems this has half COLAMD's fill and beats PARDISO, whose set-up alone
    (pypardiso searches for MKL on every new solver) costs more than the whole solve.
    """
    try:
        lu = sla.splu(sp.csc_matrix(K), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                      options={"SymmetricMode": True})
        x = lu.solve(b)
    except RuntimeError as exc:  # an exactly singular matrix
        raise ComputationError(f"the magnetostatic system is singular: {exc}") from None
    if not np.all(np.isfinite(x)):
        raise ComputationError("the magnetostatic solve returned non-finite values")
    return x


class _Region:
    """One region's P2 basis data at its quadrature points: B of every basis function, r dx."""

    def __init__(self, mesh, elements, kelvin: tuple | None = None):
        from skfem import CellBasis, ElementTriP2

        self.basis = b = CellBasis(mesh, ElementTriP2(), elements=elements, intorder=5)
        x = np.asarray(b.global_coordinates())
        r = x[0]
        phi = np.array([np.asarray(b.basis[i][0]) for i in range(b.Nbfun)])
        grad = np.array([b.basis[i][0].grad for i in range(b.Nbfun)])
        self.Bi = np.stack([-grad[:, 1], phi / r + grad[:, 0]])  # (2, nbfun, nel, nq)
        self.dx = b.dx * r
        if kelvin is not None:  # the exterior's energy weight (ρ'/R0)² about the image centre
            zK, R0 = kelvin
            self.dx = self.dx * (r**2 + (x[1] - zK) ** 2) / R0**2
        self.dofs = b.element_dofs
        self.N = b.N

    def field(self, A: np.ndarray) -> np.ndarray:
        """(B_r, B_z) at the quadrature points, shape (2, nel, nq)."""
        return np.einsum("ie,cieq->ceq", A[self.dofs], self.Bi)

    def matrix(self, nu, dnu=None, Bhat=None) -> sp.csr_matrix:
        """∫ (ν B(u)·B(v) + (dH/dB - ν)(B̂·B(u))(B̂·B(v))) r dx: the (tangent) reluctivity form."""
        W = nu * self.dx
        K = np.einsum("cieq,cjeq,eq->ije", self.Bi, self.Bi, W)
        if dnu is not None:
            P = np.einsum("ceq,cieq->ieq", Bhat, self.Bi)
            K += np.einsum("ieq,jeq,eq->ije", P, P, (dnu - nu) * self.dx)
        rows = np.broadcast_to(self.dofs[:, None, :], K.shape)
        cols = np.broadcast_to(self.dofs[None, :, :], K.shape)
        return sp.coo_matrix((K.ravel(), (rows.ravel(), cols.ravel())), shape=(self.N, self.N)).tocsr()

    def vector(self, c) -> np.ndarray:
        """∫ c · B(v) r dx for c = (c_r, c_z) at the quadrature points."""
        return np.bincount(self.dofs.ravel(), np.einsum("ceq,cieq,eq->ie", c, self.Bi, self.dx).ravel(),
                           minlength=self.N)


def _curved_mesh(st: _Setup, p: np.ndarray, regions: dict):
    """MeshTri2 with mid-edge nodes on the sphere's and the two Kelvin circles; element sets."""
    from skfem import MeshTri1, MeshTri2

    names = list(regions)
    cuts = np.cumsum([0] + [regions[n].shape[1] for n in names])
    elems = {n: np.arange(cuts[i], cuts[i + 1]) for i, n in enumerate(names)}
    m1 = MeshTri1(p, np.ascontiguousarray(np.hstack([regions[n] for n in names])))
    owner = np.zeros(m1.nelements + 1, dtype=int)  # region number + 1; 0: outside (index -1)
    for i, n in enumerate(names):
        owner[elems[n]] = i + 1
    o0, o1 = owner[m1.f2t[0]], owner[m1.f2t[1]]
    zc, R0, zK = st.kelvin()
    circles = [(zc, R0, {names.index("air") + 1, 0}), (zK, R0, {names.index("kelvin") + 1, 0})]
    if st.a > 0:
        circles.append((st.zs, st.a, {names.index("sphere") + 1, names.index("air") + 1}))
    m = MeshTri2.from_mesh(m1)
    doflocs, c = m.doflocs.copy(), np.zeros((2, 1))
    for z0, rad, pair in circles:
        v = m1.p[:, m1.facets]  # (2, 2, nfacets)
        on = np.all(np.abs(np.hypot(v[0], v[1] - z0) - rad) < 1e-9 * rad, axis=0)
        on &= (np.minimum(o0, o1) == min(pair)) & (np.maximum(o0, o1) == max(pair))
        c[1] = z0
        q = doflocs[:, m1.nvertices + np.flatnonzero(on)] - c
        doflocs[:, m1.nvertices + np.flatnonzero(on)] = q * (rad / np.hypot(q[0], q[1])) + c
    return replace(m, doflocs=doflocs), elems


class _Model:
    """The assembled problem of one :class:`_Setup` on one mesh; ``solve`` then energy, force, probes."""

    def __init__(self, st: _Setup, mesh, elems: dict, kel: tuple):
        from skfem import CellBasis, ElementTriP2

        self.st, self.mesh, self.elems, self.kel = st, mesh, elems, kel
        zc, R0, zK = kel
        self.reg = {n: _Region(mesh, e, (zK, R0) if n == "kelvin" else None) for n, e in elems.items()}
        self.full = CellBasis(mesh, ElementTriP2())
        x = self.full.doflocs
        self.P = self._reduction(x, zc, R0, zK)
        nu = {"air": 1 / MU0, "kelvin": 1 / MU0, "magnet": 1 / (MU0 * st.mu_rec)}
        if isinstance(st.sphere, float):
            nu["sphere"] = 1 / (MU0 * st.sphere)
        self.nu = {n: v for n, v in nu.items() if n in self.reg}
        self.K_lin = sum(self.reg[n].matrix(v) for n, v in self.nu.items())
        # sources ∫ c_z B_z(v): the magnet's ν_m B_r; the applied field's ν0 B0 minus the sphere's ν B0
        self.f = np.zeros(self.full.N)
        src = {"magnet": nu["magnet"] * st.Br, "sphere": st.B0 * (1 / MU0 - self.nu.get("sphere", 0.0))}
        for n, c in src.items():
            if n in self.reg and c:
                self.f += self.reg[n].vector(np.stack([np.zeros_like(self.reg[n].dx), np.full_like(self.reg[n].dx, c)]))
        self.A = None

    def _reduction(self, x, zc, R0, zK) -> sp.csr_matrix:
        """A = P a: A = 0 on the axis, the Kelvin arc's DOFs equal to the air arc's."""
        from scipy.spatial import cKDTree

        tol = 1e-9 * R0
        axis = x[0] < tol
        arc = lambda z0: np.flatnonzero(~axis & (np.abs(np.hypot(x[0], x[1] - z0) - R0) < tol))
        master, slave = arc(zc), arc(zK)
        d, j = cKDTree((x[:, master] - [[0], [zc]]).T).query((x[:, slave] - [[0], [zK]]).T)
        if len(master) != len(slave) or d.size == 0 or d.max() > tol:
            raise ComputationError("the Kelvin image's boundary nodes do not match the air circle's")
        free = np.flatnonzero(~axis & ~np.isin(np.arange(x.shape[1]), slave))
        col = np.full(x.shape[1], -1)
        col[free] = np.arange(len(free))
        rows = np.concatenate([free, slave])
        cols = np.concatenate([col[free], col[master[j]]])
        self.arc = master
        return sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(x.shape[1], len(free)))

    @property
    def ndof(self) -> int:
        return self.P.shape[1]

    def _sphere_state(self, A):
        """Sphere B (total), ν, dH/dB, B̂ at its quadrature points."""
        sph = self.reg["sphere"]
        B = sph.field(A)
        B[1] += self.st.B0
        b = np.hypot(B[0], B[1])
        nu, dH = self.st.sphere.nu(b)
        return B, nu, dH, B / np.where(b > 0, b, 1.0)

    def energy(self, A) -> float:
        """Π(A) = ∫ W(B) dV - ∫ source · A [J] (2π included): minus the co-energy at the solution."""
        e = sum(0.5 * np.sum(v * self.reg[n].field(A) ** 2 * self.reg[n].dx) for n, v in self.nu.items())
        if "sphere" in self.reg and "sphere" not in self.nu:
            B = self._sphere_state(A)[0]
            e += np.sum(self.st.sphere.energy(np.hypot(B[0], B[1])) * self.reg["sphere"].dx)
        return 2 * math.pi * (e - self.f @ A)

    def solve(self, A0=None, tol: float = 1e-10, maxit: int = 60) -> np.ndarray:
        """The field; Newton with energy line search when the sphere follows a B–H curve."""
        P, f = self.P, self.f
        if "sphere" not in self.reg or "sphere" in self.nu:
            self.A = P @ _spd_solve(P.T @ self.K_lin @ P, P.T @ f)
            return self.A
        sph, A = self.reg["sphere"], (np.zeros(self.full.N) if A0 is None else A0.copy())
        for _ in range(maxit):
            B, nu, dH, Bhat = self._sphere_state(A)
            R = P.T @ (self.K_lin @ A + sph.vector(nu * B) - f)
            d = _spd_solve(P.T @ (self.K_lin + sph.matrix(nu, dH, Bhat)) @ P, -R)
            t, e0, slope, da = 1.0, self.energy(A), 2 * math.pi * (R @ d), P @ d
            while self.energy(A + t * da) > e0 + 1e-4 * t * slope + 1e-15 * abs(e0) and t > 1e-6:
                t *= 0.5  # the energy is convex: halving finds descent
            A = A + t * da
            if not np.all(np.isfinite(A)):
                break
            if t == 1.0 and np.linalg.norm(da) <= tol * max(np.linalg.norm(A), 1e-300):  # a full, tiny step
                self.A = A
                return A
        raise ComputationError(f"Newton for the sphere's B-H curve did not converge in {maxit} iterations "
                               f"(last step length {t:g})")

    def force(self, A) -> float:
        """Pull on the sphere [N] from the volume Maxwell stress on the one-element layer around it."""
        from skfem import CellBasis, ElementTriP1

        air = self.reg["air"]
        w = np.zeros(self.mesh.nvertices)
        w[np.unique(self.mesh.t[:, self.elems["sphere"]])] = 1.0
        gw = CellBasis(self.mesh, ElementTriP1(), elements=self.elems["air"], intorder=5).interpolate(w).grad
        Br, Bz = air.field(A)
        Fz = -np.sum((Bz * Br * gw[0] + 0.5 * (Bz**2 - Br**2) * gw[1]) * air.dx) * 2 * math.pi / MU0
        return -Fz

    def _locate(self, pts):
        """Element (found on the straight-sided mesh) and reference coordinates (isoparametric) of points."""
        from skfem import MeshTri1

        m1 = MeshTri1(self.mesh.p, self.mesh.t)
        try:
            cells = m1.element_finder()(*pts)
        except ValueError:
            raise ValueError("points outside the modelled domain (r >= 0 within the air disc)") from None
        try:
            return cells, self.full.mapping.invF(pts[:, :, None], tind=cells)
        except Exception:  # skfem's Newton, strict at 1e-12: the straight-sided map is then O(h^2) close
            return cells, m1._mapping().invF(pts[:, :, None], tind=cells)

    def probe(self, A, pts=None, cells=None) -> np.ndarray:
        """B (n, 2) = (B_r, B_z) at points (n, 2) = (r, z) of the physical domain, or at the centroids of ``cells``."""
        b = self.full
        if cells is None:
            pts = np.atleast_2d(np.asarray(pts, dtype=float)).T
            cells, X = self._locate(pts)
        else:
            X = np.full((2, len(cells), 1), 1 / 3)
            pts = b.mapping.F(X[:, :1, :1][:, :, 0], tind=cells)[:, :, 0]
        out = np.zeros((2, pts.shape[1]))
        for k in range(b.Nbfun):
            phi = b.elem.gbasis(b.mapping, X, k, tind=cells)[0]
            a = A[b.element_dofs[k, cells]]
            dr, dz = phi.grad[0][:, 0], phi.grad[1][:, 0]
            ar = np.where(pts[0] > 0, np.asarray(phi)[:, 0] / np.where(pts[0] > 0, pts[0], 1.0), dr)  # A/r -> dA/dr
            out += a * np.stack([-dz, ar + dr])
        return out.T

    def _morph(self) -> np.ndarray:
        """Virtual displacement at the P2 nodes: 1 on the sphere, 0 on the magnet and far, harmonic in the air."""
        from skfem import asm
        from skfem.models.poisson import laplace

        L = asm(laplace, self.reg["air"].basis).tocsr()
        t = self.full.element_dofs
        s, fixed = np.zeros(self.full.N), np.zeros(self.full.N, dtype=bool)
        for n, e in self.elems.items():
            if n != "air":
                fixed[t[:, e].ravel()] = True
        # a shell of a/2 about the sphere: moving air near the magnet would add the change of its
        # self-energy's discretisation error, which swamps F δ when the bead is far
        c = self.mesh.p[:, self.mesh.t[:, self.elems["air"]]].mean(axis=1)
        far = np.hypot(c[0], c[1] - self.st.zs) > 1.5 * self.st.a
        fixed[t[:, self.elems["air"][far]].ravel()] = True
        s[t[:, self.elems["sphere"]].ravel()] = 1.0
        fixed[self.arc] = True
        free = np.flatnonzero(~fixed)
        s[free] = _spd_solve(L[free][:, free], -(L[free] @ s))
        return s

    def virtual_work(self, delta: float) -> float:
        """Pull [N] as dΠ/dg: the energy at gaps g ± delta, the sphere moved rigidly, the air morphed."""
        s, e = self._morph(), []
        for sign in (1, -1):
            x = self.mesh.doflocs.copy()
            x[1] += sign * delta * s
            st = replace(self.st, g=self.st.g + sign * delta)
            m = _Model(st, replace(self.mesh, doflocs=x), self.elems, self.kel)
            e.append(m.energy(m.solve(A0=self.A)))
        return (e[0] - e[1]) / (2 * delta)


# ----------------------------------------------------------------------------- API


def _num(name: str, v, unit: str, low: float = 0.0, strict: bool = True, high: float = math.inf) -> float:
    """``v`` as a float, or a ValueError naming ``name`` in its unit."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number [{unit}], got {v!r}") from None
    if not math.isfinite(x) or (x <= low if strict else x < low) or x > high:
        raise ValueError(f"{name} must be finite, {'>' if strict else '>='} {low:g}"
                         + (f" and <= {high:g}" if high < math.inf else "") + f" [{unit}], got {x!r}")
    return x


def _sphere_model(bead_mu_r, bead_bh):
    if bead_mu_r is not None:
        return _num("bead_mu_r", bead_mu_r, "1", 1.0)  # μ_r = 1 is no magnetic bead: F = 0
    curve = BH_CURVES.get(bead_bh) if isinstance(bead_bh, str) else bead_bh
    if not isinstance(curve, FrohlichCurve):
        raise ValueError(f"bead_bh must be one of {sorted(BH_CURVES)} or a FrohlichCurve, got {bead_bh!r}")
    _num("bead_bh.Js_T", curve.Js_T, "T"), _num("bead_bh.mu_i", curve.mu_i, "1", 1.0)
    return curve


def _check_proportions(st: _Setup, gaps=(), gap_name: str = "gap") -> None:
    """Refuse shapes the meshes are not graded for (each ratio in [1e-2, 1e2]) and sub-tolerance gaps."""
    ratios = ([("height", "diameter", st.H, 2 * st.R)] if st.R > 0 else []) + \
        ([("bead_diameter", "diameter", 2 * st.a, 2 * st.R)] if st.a > 0 and st.R > 0 else [])
    for n1, n2, v1, v2 in ratios:
        if not 1e-2 <= v1 / v2 <= 1e2:
            raise ValueError(f"{n1} / {n2} = {v1 / v2:.3g} is outside [0.01, 100]")
    L = max(st.R, st.H, st.a)
    if st.reach > 1e3 * L:
        raise ValueError(f"points must lie within {1e3 * L:.3g} m (1e3 body sizes) of the origin")
    for x in gaps:  # gmsh's geometry tolerance is 1e-7 of the largest size; contact is gap = 0
        if not 1e-6 * L <= x <= 1e2 * L:
            raise ValueError(f"{gap_name} {x!r} m is outside [{1e-6 * L:.3g}, {1e2 * L:.3g}] m (1e-6 to 100 "
                             "times the largest body size; gap = 0 means touching)")


def _solve_at(st: _Setup, cross_check: bool = False, keep: bool = False) -> dict:
    """Mesh, solve and measure one configuration (floats, and the seconds each step took)."""
    t = [time.perf_counter()]
    mesh = _curved_mesh(st, *_gmsh_mesh(st))
    t.append(time.perf_counter())
    model = _Model(st, *mesh, st.kelvin())
    t.append(time.perf_counter())
    A = model.solve()
    t.append(time.perf_counter())
    out = {"F": float(model.force(A)), "B": float(model.probe(A, [[0.0, st.H]])[0, 1]), "ndof": model.ndof}
    if cross_check:
        out["vw"] = float(model.virtual_work(2e-3 * min(st.g, st.a)))
    t.append(time.perf_counter())
    out.update(zip(("mesh", "assemble", "solve", "force"), np.diff(t)))
    if keep:
        out["field"] = _snapshot(model, A)
    return out


def _snapshot(model: _Model, A) -> FieldResult:
    """B and the flux function r A_φ at the vertices of the physical (non-Kelvin) elements."""
    cells = np.concatenate([e for n, e in model.elems.items() if n != "kelvin"])
    t = model.mesh.t[:, cells]
    used, tri = np.unique(t, return_inverse=True)
    x, tri = model.mesh.p[:, used].T, tri.reshape(t.shape).T
    return FieldResult(points_m=x, B_T=model.probe(A, x), ndof=model.ndof, triangles=tri,
                       B_cells_T=model.probe(A, cells=cells), psi_Wb=x[:, 0] * A[used])


def _extrapolate(gaps, values) -> tuple[float, float]:
    """Value at g = 0 of the quadratic through (gaps, values), and its change from the linear
    extrapolation through the two smallest gaps (the extrapolation's uncertainty)."""
    g, v = np.asarray(gaps), np.asarray(values)
    quad = np.polyval(np.polyfit(g, v, min(2, len(g) - 1)), 0.0)
    i = np.argsort(g)[:2]
    lin = v[i[0]] - g[i[0]] * (v[i[1]] - v[i[0]]) / (g[i[1]] - g[i[0]])
    return float(quad), float(abs(quad - lin))


def bead_force(diameter, height, *, Br_T=BR_T, recoil_mu=RECOIL_MU, bead_diameter=_BEAD_D, bead_mu_r=None,
               bead_bh="steel-440C", gap=0.0, level=1.0, contact_gaps=(20e-6, 10e-6, 5e-6),
               air_radius=None, cross_check=False, keep_field=False) -> ForceResult:
    """Static pull [N] of an axially magnetised cylinder on a steel sphere on its axis.

    Parameters
    ----------
    diameter, height : float
        The magnet's [m].
    Br_T, recoil_mu : float
        Remanence [T] and recoil relative permeability of the magnet.
    bead_diameter : float
        [m]; the paper's 5/8 inch by default.
    bead_mu_r : float, optional
        A linear sphere of this relative permeability (> 1); otherwise ``bead_bh``.
    bead_bh : str or FrohlichCurve
        The saturating curve (a name of :data:`BH_CURVES`).
    gap : float
        Face-to-sphere gap [m]; 0 = touching, the limit of ``contact_gaps`` (quadratic in g).
    level : float
        Mesh-size factor (1 default; 0.5 halves every size). The error estimate adds a solve at 2 ``level``.
    air_radius : float, optional
        Radius [m] of the air disc about the system's centre (default 1.25 x its half extent);
        the Kelvin exterior makes F independent of it up to discretisation.
    cross_check : bool
        Also the virtual-work force (``F_virtual_work_N``, extrapolated like F_N).
    keep_field : bool
        Return the finest solve's field (``field``) for export.

    Returns
    -------
    ForceResult

    Examples
    --------
    >>> r = bead_force(10e-3, 4e-3, bead_mu_r=100.0, gap=50e-6)  # doctest: +SKIP (about 1 s)
    >>> round(r.F_N, 2), r.F_error_estimate_rel < 1e-4  # doctest: +SKIP
    (11.2, True)
    """
    sphere = _sphere_model(bead_mu_r, bead_bh)
    st = _Setup(R=0.5 * _num("diameter", diameter, "m"), H=_num("height", height, "m"), Br=_num("Br_T", Br_T, "T", high=10.0),
                mu_rec=_num("recoil_mu", recoil_mu, "1", 1.0, strict=False),
                a=0.5 * _num("bead_diameter", bead_diameter, "m"), sphere=sphere, level=_num("level", level, "1"),
                R0=0.0 if air_radius is None else _num("air_radius", air_radius, "m"))
    g = _num("gap", gap, "m", strict=False)
    gaps = (g,) if g > 0 else tuple(_num("contact_gaps", x, "m") for x in contact_gaps)
    if g == 0 and (len(gaps) < 3 or len(set(gaps)) != len(gaps)):
        raise ValueError(f"contact_gaps needs >= 3 distinct gaps [m], got {contact_gaps!r}")
    _check_proportions(st, gaps, "gap" if g > 0 else "contact_gaps")
    t0 = time.perf_counter()
    fine = [_solve_at(replace(st, g=x), cross_check, keep_field and x == min(gaps)) for x in gaps]
    coarse = [_solve_at(replace(st, g=x, level=2 * st.level)) for x in gaps]
    pick = (lambda k, runs: runs[0][k]) if g > 0 else (lambda k, runs: _extrapolate(gaps, [r[k] for r in runs])[0])
    F, Fc, B = pick("F", fine), pick("F", coarse), pick("B", fine)
    extra = 0.0 if g > 0 else _extrapolate(gaps, [r["F"] for r in fine])[1]
    if not (math.isfinite(F) and abs(F) > 0):
        raise ComputationError(f"the computed force is {F!r} N")
    timings = {k: float(sum(r[k] for r in fine + coarse)) for k in ("mesh", "assemble", "solve", "force")}
    timings["total"] = time.perf_counter() - t0
    kind = f"linear mu_r = {sphere:g}" if isinstance(sphere, float) else \
        f"Frohlich B-H (Js = {sphere.Js_T:g} T, mu_i = {sphere.mu_i:g})"
    method = ("axisymmetric A_phi FEM (isoparametric P2, Kelvin exterior), volume Maxwell stress; sphere "
              + kind + ("" if g > 0 else f"; g -> 0 from gaps {', '.join(f'{x * 1e6:g}' for x in gaps)} um"))
    return ForceResult(F_N=F, F_error_estimate_rel=(abs(F - Fc) / 3 + extra) / abs(F), gap_um=float(f"{g * 1e6:.12g}"),
                       B_face_center_T=B, method=method, ndof=max(r["ndof"] for r in fine), timings_s=timings,
                       F_virtual_work_N=pick("vw", fine) if cross_check else None,
                       gaps_solved_um=tuple(x * 1e6 for x in gaps), F_at_gaps_N=tuple(r["F"] for r in fine),
                       field=next((r["field"] for r in fine if "field" in r), None))


def _points(points) -> np.ndarray:
    x = np.atleast_2d(np.asarray(points, dtype=float))
    if x.ndim != 2 or x.shape[1] != 2 or not np.all(np.isfinite(x)) or np.any(x[:, 0] < 0):
        raise ValueError("points must be finite (r, z) pairs [m] with r >= 0, shape (n, 2)")
    return x


def magnet_field(diameter, height, points, *, Br_T=BR_T, recoil_mu=RECOIL_MU, level=1.0) -> FieldResult:
    """B [T] of the bare magnet (no bead) at ``points`` (n, 2) = (r, z) [m], z = 0 at its base.

    The mesh is refined around the (first 40) points: pointwise B of P2 elements is only O(h²).
    """
    x = _points(points)
    st = _Setup(R=0.5 * _num("diameter", diameter, "m"), H=_num("height", height, "m"), Br=_num("Br_T", Br_T, "T", high=10.0),
                mu_rec=_num("recoil_mu", recoil_mu, "1", 1.0, strict=False), level=_num("level", level, "1"),
                reach=float(np.hypot(x[:, 0], x[:, 1]).max()), probes=tuple(map(tuple, x[:40])))
    _check_proportions(st)
    model = _Model(st, *_curved_mesh(st, *_gmsh_mesh(st)), st.kelvin())
    return FieldResult(points_m=x, B_T=model.probe(model.solve(), x), ndof=model.ndof)


def sphere_in_uniform_field(bead_diameter, mu_r, B0_T, points, *, level=1.0) -> FieldResult:
    """Total B [T] about a linear sphere in the uniform axial field B0, at ``points`` (r, z) from its centre [m]."""
    x, a = _points(points), 0.5 * _num("bead_diameter", bead_diameter, "m")
    st = _Setup(a=a, sphere=_num("mu_r", mu_r, "1", 1.0), B0=_num("B0_T", B0_T, "T"), level=_num("level", level, "1"),
                reach=float(np.hypot(x[:, 0], x[:, 1]).max()) + a, probes=tuple((r, z + a) for r, z in x[:40]))
    _check_proportions(st)
    model = _Model(st, *_curved_mesh(st, *_gmsh_mesh(st)), st.kelvin())
    B = model.probe(model.solve(), x + [0.0, a])
    B[:, 1] += st.B0
    return FieldResult(points_m=x, B_T=B, ndof=model.ndof)
