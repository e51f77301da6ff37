"""The bead-magnet force F and the bead-bead force F0 of a bead chain on a magnet array (3D, nonlinear).

Formulation
    Total magnetic scalar potential ψ (H = -∇ψ) on air, magnets and beads, linear tetrahedra.
    Magnets: B = μ0 μ_rec H + B_r p_k e_y (p_k = ±1 the polarity of magnet k), i.e. the source
    ∫ B_r·∇v over the magnets; beads: a linear μ_r or the Fröhlich–Kennelly curve
    B = μ0 H + J_s H/(H + H_a) (the axisymmetric model's :class:`FrohlichCurve`), whose co-energy
    ∫ B dH is explicit, so ψ minimises the convex Π(ψ) = ∫ W*(|∇ψ|) dV - ∫ B_r·∇ψ dV; Newton with
    the differential permeability μ I + (dB/dH - μ) ĤĤ and an energy line search. A total potential
    has no cancellation in the steel (a reduced potential's H_s - ∇φ does: H inside μ_r ~ 850 is
    1e-3 of H_s). P1 is exact for the linear potential drop across a thin gap, so the contacts need
    one element across, not two.
Symmetry
    Only z >= 0 is meshed (the vertical plane through the chain axis, ∂ψ/∂n = 0) and x >= 0: a finite
    chain is mirror symmetric about its middle (∂ψ/∂n = 0 there, except for an even chain of
    alternating magnets, whose middle plane carries ψ = 0); the periodic cell is 0 <= x <= a/2 with
    ∂ψ/∂n = 0 at the bead's centre plane and, at the contact plane, ∂ψ/∂n = 0 (equal polarity: no
    flux crosses the contact) or ψ = 0 (alternating: the flux of one magnet returns through the
    next). Open boundary: ψ = 0 on an air box ``box`` times the system's extent (shown converged).
Forces
    Volume (eggshell) Maxwell stress, as in the axisymmetric model: the force on bead j is
    -∫_air T ∇w_j dV, T = μ0 (H H - ½ H² I), w_j the P1 hat sum equal to 1 on the bead's nodes:
    on the discrete field it is the derivative of the energy under a rigid virtual motion of the
    bead. F_j = -F_y (the pull onto its magnet), F0_i = Σ_{j<=i} F_x,j (beads 1..i pulled towards
    i+1: > 0 attracts). By bead i's x-equilibrium F0_i is the compressive force at contact i. In the
    middle of a long chain every bead has F_x = 0 (mirror symmetry of the periodic field), so F0 is
    the same at every middle contact and is set by the chain's ends (the end beads' inward pull):
    it is no property of the periodic cell, which reports F only. Its N -> inf limit is read from
    long finite chains.
Contacts
    ``gap > 0``: whole spheres at that gap from the magnet face and from their neighbours. ``gap = 0``
    (touching): each contact is a flat of the Hertz contact radius at the computed force (steel on
    steel for F0, steel on NdFeB for F; solved once on the coarse mesh with the paper's forces, then
    with the radii of the forces found), the flats ``contact_sep`` apart: the limit of a closing
    separation, reported with its sensitivity.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ... import paper
from ...errors import ComputationError
from ...materials import NDFEB, STEEL_440C
from ..pattern import ElementPattern
from ..solvers import pardiso_solver
from .api import _num, _sphere_model
from .array_mesh import _ArrayGeometry, _gmsh_array_mesh
from .model import BR_T, MU0, RECOIL_MU, FrohlichCurve, _BEAD_D
from .solver import _spd_solve

__all__ = ["ArrayForceResult", "ArrayField", "array_force", "hertz_radius", "POLARITIES"]

POLARITIES = ("alternating", "equal")
#: The separation of touching flats [m] and the air box's half-size [system extents] by default.
CONTACT_SEP = 5e-6
BOX = 3.0
#: The error estimate's second mesh: every size x COARSE (level 2 is not yet asymptotic for F).
COARSE = 1.5


@dataclass(frozen=True)
class ArrayForceResult:
    """F and F0 of a bead chain on a magnet array.

    Attributes
    ----------
    F_N : float
        The middle bead's pull onto its magnet [N] (> 0 pulls it down); the two mesh levels'
        Richardson extrapolation, as every force here.
    F0_N : float
        The x-force on the beads left of the middle contact [N] (> 0: they are pulled towards the
        rest, the beads attract; < 0 repel). For an odd chain the middle contact is the one right of
        the middle bead. None for one bead and for the periodic cell (the module's notes: in a chain
        F0 is the contact force the chain's ends set, no property of a periodic cell).
    F_N_per_bead : tuple of float
        F of every bead, in chain order (length N; 1 for the periodic cell).
    F0_N_per_contact : tuple of float
        F0 at every contact i (beads 1..i against i+1..N), length N - 1 (0 for the periodic cell).
    F_error_estimate_rel, F0_error_estimate_rel : float
        Relative error estimates of F_N and F0_N: the size of the Richardson correction (order 2),
        plus, touching, the change from halving the contact separation when measured
        (``sep_check``). F0's is relative to |F0_N| (None where F0_N is).
    polarity : str
        ``"alternating"`` or ``"equal"``.
    beads : int or str
        N, or ``"periodic"``.
    diameter_mm, height_mm, gap_um : float
        Magnet diameter and height [mm]; gap [um] (0 = touching, on Hertz flats).
    flat_radius_um : tuple of float
        The bead-magnet and bead-bead flat radii used [um] (0 with a gap).
    ndof : int
        Unknowns of the finest solve.
    timings_s : dict
        Seconds per step (mesh, solve, force) summed over the solves, and ``total``.
    F_fine_N, F0_fine_N, F_coarse_N, F0_coarse_N : float
        The middle values on the fine mesh (``level``) and the coarse one (sizes x 1.5); F_N is
        their Richardson extrapolation (order 2): F_fine + (F_fine - F_coarse) / 1.25.
    newton_iterations : int
        Of the finest solve.
    method : str
    F0_sep_check_N : float or None
        F0 at half the contact separation, when ``sep_check``.
    field : ArrayField or None
        The finest solve's field, when ``keep_field``.
    """

    F_N: float
    F0_N: float | None
    F_N_per_bead: tuple
    F0_N_per_contact: tuple
    F_error_estimate_rel: float
    F0_error_estimate_rel: float | None
    polarity: str
    beads: object
    diameter_mm: float
    height_mm: float
    gap_um: float
    flat_radius_um: tuple
    ndof: int
    timings_s: dict
    F_fine_N: float
    F0_fine_N: float | None
    F_coarse_N: float
    F0_coarse_N: float | None
    newton_iterations: int
    method: str
    F0_sep_check_N: float | None = None
    field: ArrayField | None = None


def hertz_radius(force: float, R1: float, R2: float, E1: float, nu1: float, E2: float, nu2: float) -> float:
    """Hertz contact radius [m] of two elastic spheres (R2 = inf: a flat) pressed by ``force`` [N].

    a = (3 F R* / (4 E*))^(1/3), 1/R* = 1/R1 + 1/R2, 1/E* = (1 - ν1²)/E1 + (1 - ν2²)/E2.

    Examples
    --------
    >>> round(hertz_radius(4.0, 7.9375e-3, 7.9375e-3, 200e9, 0.3, 200e9, 0.3) * 1e6, 1)
    47.7
    """
    Rs = 1.0 / (1.0 / R1 + (0.0 if math.isinf(R2) else 1.0 / R2))
    Es = 1.0 / ((1 - nu1**2) / E1 + (1 - nu2**2) / E2)
    return (3.0 * max(force, 0.0) * Rs / (4.0 * Es)) ** (1.0 / 3.0)


def _flats(F: float, F0: float, Rb: float) -> tuple[float, float]:
    """(bead-magnet, bead-bead) Hertz radii [m] at the forces F, F0 (a repulsive F0 leaves a point)."""
    s, m = STEEL_440C, NDFEB
    return (hertz_radius(F, Rb, math.inf, s.E, s.nu, m.E, m.nu), hertz_radius(F0, Rb, Rb, s.E, s.nu, s.E, s.nu))


@dataclass(frozen=True)
class ArrayField:
    """The finest solve's field: ``points_m`` (n, 3) [m], ``tets`` (m, 4) indexing them, ``region``
    (m,) a name per tetrahedron from ``regions`` ("air", "magnet:k", "bead:k"), ``B_T`` (m, 3) the
    flux density in each (P1: constant per tetrahedron). The meshed part only (x >= 0, z >= 0)."""

    points_m: np.ndarray
    tets: np.ndarray
    region: np.ndarray
    regions: tuple
    B_T: np.ndarray


@dataclass
class _Solve:
    """One mesh, one field: the numbers of interest and the seconds spent."""

    F: np.ndarray  # per bead, chain order
    F0: np.ndarray  # per contact
    ndof: int
    iterations: int
    t: dict = field(default_factory=dict)
    field: ArrayField | None = None


def _tet_gradients(p: np.ndarray, t: np.ndarray):
    """P1 gradients (m, 4, 3) and volumes (m,) of tetrahedra."""
    X = p[t]  # (m, 4, 3)
    J = (X[:, 1:] - X[:, :1]).transpose(0, 2, 1)  # columns = edges
    det = np.linalg.det(J)
    if np.any(det <= 0):
        flip = det < 0
        if np.any(det == 0):
            raise ComputationError("the mesh has degenerate tetrahedra")
        t[flip] = t[flip][:, [1, 0, 2, 3]]
        return _tet_gradients(p, t)
    Jinv = np.linalg.inv(J)  # rows: gradients of the barycentric coordinates 1..3
    G = np.empty((len(t), 4, 3))
    G[:, 1:] = Jinv
    G[:, 0] = -Jinv.sum(axis=1)
    return G, det / 6.0


_PARDISO = []  # one PyPardisoSolver per process, its analysis reused (fem.solvers.pardiso_solver)
#: Below this many unknowns SuperLU (the axisymmetric model's :func:`_spd_solve`) beats PARDISO's overhead.
_SMALL = 8000


_HAVE_PARDISO = []  # [bool]: pypardiso imports here (found once per process)


def _uses_pardiso(n: int) -> bool:
    """Whether :class:`_Factor` solves ``n`` unknowns with PARDISO (then it reads the upper triangle only): the
    pattern and the factorisation ask this one question, so they always agree."""
    if n < _SMALL:
        return False
    if not _HAVE_PARDISO:
        try:
            import pypardiso  # noqa: F401 (installed, and its MKL loads?)
        except (ImportError, OSError):  # pragma: no cover - non-x86 machines, a broken MKL
            _HAVE_PARDISO.append(False)
        else:
            _HAVE_PARDISO.append(True)
    return _HAVE_PARDISO[0]


class _Factor:
    """Solves with one sparsity pattern: MKL PARDISO's Cholesky (the tangents are SPD: the energy is convex)
    with its ordering and symbolic analysis done once (Newton's tangents share the pattern), given the upper
    triangle; SuperLU, given the whole matrix, for small systems or without pypardiso."""

    def __init__(self, n: int):
        self.pardiso = None
        if _uses_pardiso(n):
            if not _PARDISO:
                _PARDISO.append(pardiso_solver(mtype=2))
            self.pardiso = _PARDISO[0]
            self.pardiso.free_memory(everything=True)
        self.analysed = False

    def solve(self, K, b) -> np.ndarray:
        if self.pardiso is None:
            return _spd_solve(K, b)
        K = sp.csr_matrix(K)
        if not K.has_sorted_indices:
            K.sort_indices()
        from pypardiso.pardiso_wrapper import PyPardisoError

        s = self.pardiso
        try:
            s.set_phase(22 if self.analysed else 12)
            s._call_pardiso(K, b)
            self.analysed = True
            s.set_phase(33)
            x = s._call_pardiso(K, b)
        except PyPardisoError as exc:  # e.g. -4: a tangent that is not positive definite
            raise ComputationError(f"the magnetostatic solve failed in PARDISO ({exc})") from None
        if not np.all(np.isfinite(x)):
            raise ComputationError("the magnetostatic solve returned non-finite values")
        return x

    def free(self):
        if self.pardiso is not None:
            self.pardiso.free_memory(everything=True)


class _ArrayModel:
    """The assembled P1 problem of one geometry and mesh."""

    def __init__(self, g: _ArrayGeometry, polarity: str, Br: float, mu_rec: float, bead, mesh_cache=None):
        t0 = time.perf_counter()
        self.g, self.bead = g, bead
        p, tets, lab, regions = _gmsh_array_mesh(g) if mesh_cache is None else _cached_mesh(g, mesh_cache)
        self.t_mesh = time.perf_counter() - t0
        self.p, self.regions = p, regions
        self.G, self.V = _tet_gradients(p, tets)
        self.tets, self.lab = tets, lab
        n, m = len(p), len(tets)
        self.n = n
        xs = g.xs()
        sign = np.ones(len(xs)) if polarity == "equal" else (-1.0) ** np.arange(len(xs))
        if polarity == "alternating" and not g.periodic and len(xs) % 2 == 1:
            sign *= sign[len(xs) // 2]  # the middle magnet points up (reversing all changes nothing)
        self.sign = sign
        mu = np.full(m, MU0)
        src = np.zeros((m, 3))
        self.is_bead = np.zeros(m, dtype=bool)
        self.bead_of = np.full(m, -1)
        for i, name in enumerate(regions):
            kind, _, k = name.partition(":")
            sel = lab == i
            if kind == "magnet":
                mu[sel] = MU0 * mu_rec
                src[sel, 1] = Br * sign[int(k)]
            elif kind == "bead":
                self.is_bead |= sel
                self.bead_of[sel] = int(k)
                if not isinstance(bead, FrohlichCurve):
                    mu[sel] = MU0 * bead
        self.mu_lin = mu
        self.nonlinear = isinstance(bead, FrohlichCurve)
        f = np.einsum("ec,eac,e->ea", src, self.G, self.V)
        self.f = np.bincount(tets.ravel(), f.ravel(), minlength=n)
        # Dirichlet nodes: the outer box and the ψ = 0 symmetry planes
        xmax, (ylo, yhi), zmax = g.extent()
        tol = 1e-9 * g.Rb
        x, y, z = p.T
        fixed = (np.abs(y - ylo) < tol) | (np.abs(y - yhi) < tol) | (np.abs(z - zmax) < tol)
        fixed |= np.bincount(tets.ravel(), minlength=n) == 0  # a node of no tetrahedron (gmsh leaves some)
        if g.periodic:
            if polarity == "alternating":
                fixed |= np.abs(x - xmax) < tol
        else:
            fixed |= np.abs(x - xmax) < tol
            if len(xs) % 2 == 0 and polarity == "alternating":
                fixed |= np.abs(x) < tol
        self.free = np.flatnonzero(~fixed)
        self._pattern()
        self.t_assemble = time.perf_counter() - t0 - self.t_mesh

    def _pattern(self) -> None:
        """The free-free pattern of the 4x4 element blocks (:class:`~femgran.fem.pattern.ElementPattern`), built
        once: every Newton tangent has it."""
        self._GG = np.einsum("eac,ebc->eab", self.G, self.G)  # ∇φa·∇φb per element, every form's kernel
        reduced = np.full(self.n, -1, dtype=np.int64)
        reduced[self.free] = np.arange(len(self.free))
        self._sparsity = ElementPattern(reduced[self.tets].T, len(self.free), upper=_uses_pardiso(len(self.free)))

    @property
    def ndof(self) -> int:
        return len(self.free)

    def H(self, psi):
        return -np.einsum("ea,eac->ec", psi[self.tets], self.G)

    def _material(self, h):
        """μ, dB/dH per element at |H| = h (beads on their curve), and the co-energy density."""
        mu, mud, w = self.mu_lin.copy(), self.mu_lin.copy(), 0.5 * self.mu_lin * h * h
        if self.nonlinear:
            b = self.is_bead
            Js, Ha, hb = self.bead.Js_T, self.bead.Ha, h[b]
            mu[b] = MU0 + Js / (hb + Ha)
            mud[b] = MU0 + Js * Ha / (hb + Ha) ** 2
            w[b] = 0.5 * MU0 * hb * hb + Js * (hb - Ha * np.log1p(hb / Ha))
        return mu, mud, w

    def energy(self, psi) -> float:
        h = np.linalg.norm(self.H(psi), axis=1)
        return float(np.sum(self._material(h)[2] * self.V) - self.f @ psi)

    def _matrix(self, coef, extra=None) -> sp.csr_matrix:
        """∫ ∇u·(coef I + extra ĤĤ)∇v on the free unknowns: the (tangent) permeability form (its upper triangle
        where :class:`_Factor` uses PARDISO)."""
        K = self._GG * (coef * self.V)[:, None, None]
        if extra is not None:
            d, c = extra
            P = np.einsum("eac,ec->ea", self.G, d)
            K += np.einsum("ea,eb,e->eab", P, P, c * self.V)
        return self._sparsity.matrix(K)

    def _residual(self, mu, Hv) -> np.ndarray:
        """The gradient of Π at ψ on the free unknowns: ∫ μ ∇ψ·∇v - f(v), element by element (H = -∇ψ)."""
        r = -np.einsum("eac,ec->ea", self.G, (mu * self.V)[:, None] * Hv)
        return (np.bincount(self.tets.ravel(), r.ravel(), minlength=self.n) - self.f)[self.free]

    def solve(self, tol: float = 1e-5, maxit: int = 60):
        fr = self.free
        psi = np.zeros(self.n)
        fac = _Factor(len(fr))
        try:
            return self._solve(fr, psi, fac, tol, maxit)
        finally:
            fac.free()

    def _solve(self, fr, psi, fac, tol, maxit):
        if not self.nonlinear:
            psi[fr] = fac.solve(self._matrix(self.mu_lin), self.f[fr])
            return psi, 1
        t = 1.0
        for it in range(1, maxit + 1):
            Hv = self.H(psi)
            h = np.linalg.norm(Hv, axis=1)
            mu, mud, _ = self._material(h)
            Hhat = Hv / np.where(h > 0, h, 1.0)[:, None]
            R = self._residual(mu, Hv)
            d = np.zeros(self.n)
            d[fr] = fac.solve(self._matrix(mu, (Hhat, mud - mu)), -R)
            t, e0, slope = 1.0, self.energy(psi), float(R @ d[fr])
            while self.energy(psi + t * d) > e0 + 1e-4 * t * slope + 1e-14 * abs(e0) and t > 1e-6:
                t *= 0.5
            psi = psi + t * d
            if t == 1.0 and np.linalg.norm(d) <= tol * max(np.linalg.norm(psi), 1e-300):
                return psi, it
        raise ComputationError(f"Newton for the beads' B-H curve did not converge in {maxit} iterations "
                               f"(last step length {t:g})")

    def bead_forces(self, psi):
        """(k, F_vec) for every modelled bead: the force [N] on its modelled part (x >= 0, z >= 0)."""
        Hv = self.H(psi)
        air = self.lab == 0
        out = {}
        for k in np.unique(self.bead_of[self.bead_of >= 0]):
            nodes = np.zeros(self.n, dtype=bool)
            nodes[np.unique(self.tets[self.bead_of == k])] = True
            on = nodes[self.tets]  # (m, 4)
            shell = air & on.any(axis=1)
            gw = np.einsum("ea,eac->ec", on[shell].astype(float), self.G[shell])
            Hs = Hv[shell]
            T = MU0 * (np.einsum("ei,ej->eij", Hs, Hs) - 0.5 * np.einsum("ei,ei->e", Hs, Hs)[:, None, None] * np.eye(3))
            out[int(k)] = -np.einsum("eij,ej,e->i", T, gw, self.V[shell])
        return out


def _solve_once(g: _ArrayGeometry, polarity, Br, mu_rec, bead, keep: bool = False, mesh_cache=None) -> _Solve:
    t0 = time.perf_counter()
    model = _ArrayModel(g, polarity, Br, mu_rec, bead, mesh_cache)
    t1 = time.perf_counter()
    psi, its = model.solve()
    t2 = time.perf_counter()
    forces = model.bead_forces(psi)
    xs = g.xs()
    if g.periodic:  # F0 is no property of the cell (the module's notes): no contact value
        F, F0 = np.array([-4.0 * forces[0][1]]), np.zeros(0)
    else:
        N = len(xs)
        Fy, Fx = np.zeros(N), np.zeros(N)
        for k, fv in forces.items():
            centre = abs(xs[k]) < 1e-9 * g.Rb
            Fy[k] = (4.0 if centre else 2.0) * fv[1]
            Fx[k] = 0.0 if centre else 2.0 * fv[0]
            Fy[N - 1 - k], Fx[N - 1 - k] = Fy[k], -Fx[k]  # the mirror image
        F, F0 = -Fy, np.cumsum(Fx)[:-1]
    t3 = time.perf_counter()
    snap = None
    if keep:
        Hv = model.H(psi)
        mu = model._material(np.linalg.norm(Hv, axis=1))[0]
        B = mu[:, None] * Hv
        for i, name in enumerate(model.regions):  # the magnets' remanence
            if name.startswith("magnet:"):
                B[model.lab == i, 1] += Br * model.sign[int(name.partition(":")[2])]
        snap = ArrayField(points_m=model.p, tets=model.tets, region=model.lab, regions=tuple(model.regions), B_T=B)
    return _Solve(F=F, F0=F0, ndof=model.ndof, iterations=its, field=snap,
                  t={"mesh": model.t_mesh, "assemble": t1 - t0 - model.t_mesh, "solve": t2 - t1, "force": t3 - t2})


#: The cache kind of the first solves' meshes, and the number bumped when the mesher changes what it makes.
ARRAY_MESH_KIND = "array-mesh"
ARRAY_MESH_FORMAT = 1


def _mesher_digest() -> str:
    """SHA-256 of the array mesher's source (``array_mesh.py``): its size field, constants and gmsh options."""
    import hashlib

    from . import array_mesh

    try:
        return hashlib.sha256(Path(array_mesh.__file__).read_bytes()).hexdigest()
    except OSError:  # no source file (a frozen install): the format number alone keys the meshes
        return "unreadable"


def _cached_mesh(g: _ArrayGeometry, cache) -> tuple:
    """:func:`_gmsh_array_mesh` of ``g`` through ``cache`` (a ResultCache): keyed by the geometry, the mesher's
    source (:func:`_mesher_digest`: any edit to it re-meshes) and gmsh's version (the same inputs mesh alike:
    gmsh runs on one thread). An entry is checked
    (shapes, indices and labels in range) before use; a bad or missing one is meshed again."""
    import gmsh

    from ..._cache import result_key

    key = result_key(ARRAY_MESH_KIND, {"format": ARRAY_MESH_FORMAT, "gmsh": gmsh.__version__, "mesher": _mesher_digest(),
                                        "geometry": {k: float(v) for k, v in asdict(g).items()}})

    def build(arrays, meta):
        p, tets, lab, regions = arrays["points"], arrays["tets"], arrays["label"], list(meta["regions"])
        if not (p.ndim == 2 and p.shape[1] == 3 and tets.ndim == 2 and tets.shape[1] == 4 and lab.shape == tets.shape[:1]
                and tets.dtype.kind == "i" and lab.dtype.kind == "i" and all(isinstance(r, str) for r in regions)):
            raise ValueError("not an array mesh")
        if tets.size and not (0 <= tets.min() and tets.max() < len(p) and 0 <= lab.min() and lab.max() < len(regions)):
            raise ValueError("indices out of range")
        return p, tets, lab, regions

    got = cache.read(ARRAY_MESH_KIND, key, build)
    if got is None:
        got = _gmsh_array_mesh(g)
        p, tets, lab, regions = got
        cache.store(ARRAY_MESH_KIND, key, {"points": p, "tets": tets.copy(), "label": lab}, {"regions": list(regions)})
    return got


def _middle(v: np.ndarray) -> float:
    return float(v[(len(v) - 1) // 2]) if len(v) % 2 else float(v[len(v) // 2])


def _middle_contact(v: np.ndarray) -> float:
    """The middle contact's F0: the one right of the middle bead (odd N), the central one (even N)."""
    return float(v[len(v) // 2]) if len(v) else 0.0


def array_force(diameter, height, *, beads=5, polarity="alternating", Br_T=BR_T, recoil_mu=RECOIL_MU,
                bead_diameter=_BEAD_D, bead_mu_r=None, bead_bh="steel-440C", gap=0.0, level=1.0,
                contact_sep=CONTACT_SEP, flat_radii=None, box=BOX, sep_check=False,
                keep_field=False, mesh_cache=None) -> ArrayForceResult:
    """F (bead onto magnet) and F0 (bead on bead) of N beads on N coaxial magnets at pitch d [N].

    Parameters
    ----------
    diameter, height : float
        The magnets' [m] (all alike); diameter < the pitch (neighbouring magnets must not overlap).
    beads : int or "periodic"
        N >= 1, or the periodic cell (N -> inf).
    polarity : {"alternating", "equal"}
        Neighbouring magnets antiparallel or parallel (axial magnetisation).
    Br_T, recoil_mu : float
        Remanence [T] and recoil relative permeability of the magnets.
    bead_diameter : float
        [m]; the paper's 5/8 inch by default.
    bead_mu_r : float, optional
        Linear beads of this relative permeability; otherwise ``bead_bh``.
    bead_bh : str or FrohlichCurve
        The saturating curve (a name of :data:`BH_CURVES`).
    gap : float
        Bead-magnet and bead-bead gap [m]; 0 = touching, on Hertz flats ``contact_sep`` apart.
    level : float
        Mesh-size factor (1 default; the error estimate adds a solve at ``COARSE`` x ``level``).
        At level 1 F is within ~1.5 % but F0 can be 3 % off while its estimate says ~1 % (the pair
        1/1.5 is not yet asymptotic for F0); at 0.7 both agree with the multipole route to ~1e-3.
    contact_sep : float
        Separation of touching flats [m].
    flat_radii : (float, float), optional
        Bead-magnet and bead-bead flat radii [m] to use instead of the Hertz radii at the computed forces.
    box : float
        Half-size of the air box in units of the system's extent (ψ = 0 on it).
    sep_check : bool
        Touching: also solve at half the separation (coarse mesh) and add the change to the error.
    keep_field : bool
        Return the finest solve's field (``field``, an :class:`ArrayField`) for export.
    mesh_cache : ResultCache, optional
        Where the first, flat-finding solve's mesh is kept (:func:`_cached_mesh`): it depends on the geometry
        only, so the other polarity of the same magnets reads it instead of meshing again.

    Returns
    -------
    ArrayForceResult

    Examples
    --------
    >>> r = array_force(10e-3, 42.94e-3, beads=5, polarity="equal")  # doctest: +SKIP (a minute)
    >>> r.F0_N < 0  # doctest: +SKIP (equal polarity: the beads repel)
    True
    """
    t0 = time.perf_counter()
    bead = _sphere_model(bead_mu_r, bead_bh)
    if isinstance(bead, FrohlichCurve):
        _check_bh(bead)
    if polarity not in POLARITIES:
        raise ValueError(f"polarity must be one of {POLARITIES}, got {polarity!r}")
    periodic = isinstance(beads, str) and beads == "periodic"
    if not periodic:
        if isinstance(beads, bool) or not isinstance(beads, (int, np.integer)) or beads < 1:
            raise ValueError(f"beads must be an integer >= 1 or 'periodic', got {beads!r}")
        if beads > 41:
            raise ValueError(f"beads must be <= 41 (the mesh grows with N; use 'periodic'), got {beads!r}")
    D, H = _num("diameter", diameter, "m"), _num("height", height, "m")
    Br, mu_rec = _num("Br_T", Br_T, "T", high=10.0), _num("recoil_mu", recoil_mu, "1", 1.0, strict=False)
    d, g = _num("bead_diameter", bead_diameter, "m"), _num("gap", gap, "m", strict=False)
    level, box = _num("level", level, "1", high=8.0), _num("box", box, "1", 1.5)
    sep = _num("contact_sep", contact_sep, "m")
    Rb = 0.5 * d
    if D >= d + g:
        raise ValueError(f"diameter {D!r} m must be < the pitch {d + g!r} m (neighbouring magnets would overlap)")
    for n1, v1 in (("height", H), ("diameter", D)):
        if not 1e-2 <= v1 / d <= 1e2:
            raise ValueError(f"{n1} / bead_diameter = {v1 / d:.3g} is outside [0.01, 100]")
    if g > 0.5 * Rb or (0 < g < 1e-6):
        raise ValueError(f"gap must be 0 (touching) or within [1e-6, {0.5 * Rb:.3g}] m, got {g!r} m")
    if g == 0 and not 1e-7 <= sep <= 1e-4:
        raise ValueError(f"contact_sep must be within [1e-7, 1e-4] m, got {sep!r} m")
    geo = _ArrayGeometry(n_beads=0 if periodic else int(beads), Rm=0.5 * D, H=H, Rb=Rb, gap=g, flat_m=0.0,
                         flat_b=0.0, sep=sep, box=box, level=level)
    args = (polarity, Br, mu_rec, bead)
    runs = []
    if g == 0:
        if flat_radii is None:
            fm, fb = _flats(paper.F_N, paper.F0_N, Rb)
            # its mesh (the paper's flats) is the same for both polarities: read from ``mesh_cache`` when given
            first = _solve_once(replace(geo, flat_m=fm, flat_b=fb, level=2 * level), *args, mesh_cache=mesh_cache)
            runs.append(first)
            fm, fb = _flats(_middle(first.F), _middle_contact(first.F0) if len(first.F0) else paper.F0_N, Rb)
            # to 3 digits (<= 0.05 % of the radius): the flats shape the mesh, and unrounded they carried the first
            # solve's round-off into it (one BLAS build's last bit moved F within its error estimate); a radius at a
            # rounding boundary can still flip, far more rarely
            fm, fb = (float(f"{r:.3g}") for r in (fm, fb))
        else:
            fm, fb = (_num("flat_radii", r, "m", strict=False, high=0.5 * Rb) for r in flat_radii)
        fm, fb = (r if r > 1e-3 * Rb else 0.0 for r in (fm, fb))
        geo = replace(geo, flat_m=fm, flat_b=fb)
    fine = _solve_once(geo, *args, keep=keep_field)
    coarse = _solve_once(replace(geo, level=COARSE * level), *args)
    runs += [fine, coarse]
    # Richardson, order 2 (observed on F: 1.9-2.5); the reported value is the extrapolation, its error
    # estimate the size of the correction (conservative: the correction overshoots by ~1/3 of itself)
    q = COARSE**2 - 1.0
    ext = lambda f, c: f + (f - c) / q
    Fh, F0h, Fc, F0c = _middle(fine.F), _middle_contact(fine.F0), _middle(coarse.F), _middle_contact(coarse.F0)
    F, F0 = ext(Fh, Fc), ext(F0h, F0c)
    F_all, F0_all = ext(fine.F, coarse.F), ext(fine.F0, coarse.F0)
    eF, eF0 = abs(Fh - Fc) / q, abs(F0h - F0c) / q
    F0_sep = None
    if sep_check and g == 0:
        half = _solve_once(replace(geo, sep=0.5 * sep, level=COARSE * level), *args)
        runs.append(half)
        eF += abs(_middle(half.F) - Fc)
        if len(half.F0):
            F0_sep = _middle_contact(half.F0) + F0 - F0c  # the separation's change, carried to the fine value
            eF0 += abs(_middle_contact(half.F0) - F0c)
    if not (math.isfinite(F) and math.isfinite(F0)):
        raise ComputationError(f"the computed forces are F = {F!r} N, F0 = {F0!r} N")
    timings = {k: float(sum(r.t[k] for r in runs)) for k in ("mesh", "assemble", "solve", "force")}
    timings["total"] = time.perf_counter() - t0
    kind = f"linear mu_r = {bead:g}" if not isinstance(bead, FrohlichCurve) else \
        f"Frohlich B-H (Js = {bead.Js_T:g} T, mu_i = {bead.mu_i:g})"
    contact = (f"gap {g * 1e6:g} um" if g > 0 else
               f"Hertz flats {fm * 1e6:.3g} / {fb * 1e6:.3g} um (bead-magnet / bead-bead), {sep * 1e6:g} um apart")
    method = (f"3D total scalar potential, P1 tetrahedra, symmetry planes x = 0 and z = 0, psi = 0 on a box of "
              f"{box:g} extents; beads {kind}; volume Maxwell stress; {contact}")
    return ArrayForceResult(
        F_N=F, F0_N=F0 if len(fine.F0) else None, F_N_per_bead=tuple(map(float, F_all)),
        F0_N_per_contact=tuple(map(float, F0_all)),
        F_error_estimate_rel=eF / abs(F),
        F0_error_estimate_rel=(eF0 / abs(F0) if F0 else math.inf) if len(fine.F0) else None,
        polarity=polarity, beads="periodic" if periodic else int(beads), diameter_mm=D * 1e3, height_mm=H * 1e3,
        gap_um=float(f"{g * 1e6:.12g}"), flat_radius_um=(geo.flat_m * 1e6, geo.flat_b * 1e6), ndof=fine.ndof,
        timings_s=timings, F_fine_N=Fh, F0_fine_N=F0h if len(fine.F0) else None, F_coarse_N=Fc, F0_coarse_N=F0c if len(fine.F0) else None, newton_iterations=fine.iterations, method=method,
        F0_sep_check_N=F0_sep, field=fine.field)


def _check_bh(curve: FrohlichCurve) -> None:
    """A Fröhlich curve is monotone iff J_s > 0 and μ_i > 1 (checked by :func:`_sphere_model`)."""
    if not curve.Js_T > 0:
        raise ValueError(f"bead_bh.Js_T must be > 0 (a monotone B-H curve), got {curve.Js_T!r}")
