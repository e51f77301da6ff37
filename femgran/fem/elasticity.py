"""Linear elasticity with scikit-fem: vector P1/P2 tetrahedra, stiffness, consistent mass.

P2 on a second-order (curved) mesh is isoparametric: the elements follow the
true cylinder, which removes the ~0.5 % low bias of straight-sided P2 on a
faceted cylinder (DESIGN §8).

Quadrature orders (exact where the integrand is a polynomial):

=========  ===============  ===========  ==================================
element    mesh             stiffness    mass
=========  ===============  ===========  ==================================
P1         straight         1 (exact)    2 (exact)
P2         straight         2 (exact)    4 (exact)
P2         curved (P2 map)  4            7 (exact: phi phi det J is degree 7)
=========  ===============  ===========  ==================================

On a curved element the stiffness integrand is rational (it holds J^-1), so
no rule is exact; order 4 is what the convergence study shows to be enough
(the quadrature error is below the discretisation error at every mesh size).

Near-incompressible materials (P2-P0)
-------------------------------------
As nu -> 1/2 the volumetric energy lam int div u div v dominates and pure
displacement P2 locks: too few of its fields are (nearly) divergence-free, and
bending comes out too stiff (first flexural frequency of a clamped D10 x H20
cylinder at default settings: +3.6e-3 at nu = 0.49, +6.7e-3 at 0.499, and
without bound as nu -> 1/2 on a fixed mesh). For P2 and materials with
nu > :data:`NU_LOCK` the volumetric term is replaced by its projection on
element-wise constants (B-bar / selective projection, P2-P0)::

    lam int Pi0(div u) Pi0(div v)  =  u^T (lam B^T W^-1 B) v,

B_ej = int_e div phi_j (one row per element), W = diag(element volumes), both
with the stiffness quadrature, so Pi0 is the exact L2 projection of that rule.
This is the mixed u-p formulation with a discontinuous P0 pressure
p = lam Pi0(div u) condensed out element by element; P2-P0 is inf-sup stable in
3D (the edge nodes control the face fluxes int_F u.n), so its error stays
bounded as nu -> 1/2. The 2 mu eps:eps term is kept whole: positive definite
modulo rigid motions (Korn), so K stays symmetric positive semi-definite with
exactly six zero modes for a free body. Cost: a rank-one update of each element
matrix with lam / |e|, no new non-zeros, same mass matrix.

Accuracy (tests/test_locking.py, benchmarks/bench_locking.py): P2-P0 converges
from below (its P0 pressure is O(h)), displacement P2 from above; at default
settings P2-P0 is -1.2e-3 / -1.1e-3 off at nu = 0.49 / 0.499 (the P0 pressure
error at h = D/5), with observed order ~1.5-1.8 in h, like displacement P2 at
nu = 0.24 on the same edge-graded meshes (the clamped edge's singularity).

Why not Taylor-Hood P2-P1: condensing its continuous pressure gives
lam B^T W^-1 B with W the global P1 pressure mass, whose inverse is dense
(keeping the pressure makes an indefinite eigenproblem that the shift-invert
Cholesky path of :mod:`femgran.fem.modes` cannot take). A prototype with a
lumped (diagonal) W -- equal to consistent W to 1e-4 in f on a coarse mesh --
was measured on that cylinder at nu = 0.499 and default settings: +1.7e-3 off
(its continuous pressure cannot follow the singular pressure at the clamped
edge), with 7.1x the non-zeros of K and 2.1x the solve time; P2-P0 is -1.1e-3
at no extra cost.

Below the threshold the displacement formulation is kept, bit for bit the
earlier assembly; there P2 does not lock and is the more accurate of the two
(at nu = 0.24, default settings: +2.9e-4 against -1.3e-3 for P2-P0). P1 never
uses the projection (P1-P0 locks; P1 warns).
"""

from __future__ import annotations

import logging
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..materials import Material, lame_parameters
from .geometry import TetMesh, to_skfem
from .pattern import ElementPattern

__all__ = ["ElasticModel", "to_skfem", "assemble_elasticity", "check_supports", "parse_fix", "count_dofs", "QUADRATURE_ORDER",
           "NU_LOCK", "FORMULATIONS", "COMPONENTS"]

#: Displacement components a support can fix, by name (DOF 3 s + c).
COMPONENTS = {"x": 0, "y": 1, "z": 2}

logger = logging.getLogger(__name__)

#: (element order, mesh order) -> (stiffness, mass) quadrature orders.
QUADRATURE_ORDER = {(1, 1): (1, 2), (1, 2): (1, 2), (2, 1): (2, 4), (2, 2): (4, 7)}

#: Poisson's ratio above which P2 uses the locking-free P2-P0 volumetric term (``formulation="auto"``).
#: Measured: first flexural frequency of the clamped D10 x H20 cylinder at default settings against the
#: extrapolated converged value, |error| displacement / P2-P0: nu 0.24 2.9e-4 / 1.3e-3, 0.35 7.5e-4 /
#: 1.45e-3, 0.40 1.17e-3 / 1.43e-3, 0.45 1.9e-3 / 1.35e-3, 0.49 3.6e-3 / 1.2e-3: they cross at nu ~ 0.416.
NU_LOCK = 0.42

#: Accepted ``formulation`` arguments of :func:`assemble_elasticity`.
FORMULATIONS = ("auto", "displacement", "P2-P0")


@dataclass(frozen=True, eq=False)
class ElasticModel:
    """Assembled stiffness and mass of an elastic body (SI), with its scikit-fem basis.

    Vector DOFs are interleaved: DOF ``3 s + c`` is component c (x, y, z) at
    scalar node s of ``basis`` (scikit-fem's scalar P1/P2 numbering).

    Attributes
    ----------
    mesh : TetMesh
    basis : skfem.CellBasis
        Scalar P1/P2 basis on the (curved, for P2 on a second-order mesh) mesh.
    K, M : scipy.sparse.csr_matrix
        Full stiffness [N/m] and consistent mass [kg] (no constraints applied).
    fixed : ndarray of int
        Constrained (Dirichlet, zero) DOFs.
    free : ndarray of int
        The other DOFs.
    element_order : int
    materials : dict of str to Material
        Material of each volume group.
    timings_s : dict
        Assembly wall time (``assemble``; ``projection``, the part spent on P2-P0, when used).
    formulation : str
        Volumetric term of K: ``"displacement"`` (standard, lam int div u div v),
        ``"P2-P0"`` (every volume group projected, see the module docstring) or
        ``"displacement+P2-P0"`` (some groups each; see ``formulations``).
    formulations : dict of str to str
        ``"displacement"`` or ``"P2-P0"`` per volume group.
    supports : dict of str to str
        The supported surface groups and the components each fixes (``"xyz"`` = clamped).
    attachment : femgran.fem.attachments.Attachment or None
        A body tied to a face (the bead, :mod:`femgran.fem.attachments`). Without one the
        unknowns of the eigenproblem are the free DOFs; with a rigid tie they are
        q (u = T q: the untied free DOFs, then the body's six), and ``reduced()`` adds the
        body's mass. ``K`` and ``M`` stay the elastic body's own, on all DOFs.
    """

    mesh: TetMesh
    basis: object
    K: sp.csr_matrix
    M: sp.csr_matrix
    fixed: np.ndarray
    free: np.ndarray
    element_order: int
    materials: dict
    timings_s: dict
    formulation: str = "displacement"
    formulations: dict = field(default_factory=dict)
    supports: dict = field(default_factory=dict)
    attachment: object = None

    @property
    def ndof(self) -> int:
        """Number of unknowns: the unconstrained DOFs (with a rigid tie: the untied ones + 6)."""
        T = None if self.attachment is None else self.attachment.T
        return int(self.free.size) if T is None else int(T.shape[1])

    @property
    def node_coordinates(self) -> np.ndarray:
        """Coordinates (nscalar, 3) of the scalar nodes (vertices, then P2 edge nodes)."""
        return self.basis.doflocs.T

    def reduced(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """K and M on the unknowns: restricted to the free DOFs (T^T K T, T^T M T + body with a tie)."""
        f = self.free
        att = self.attachment
        if att is None:
            return self.K[f][:, f].tocsr(), self.M[f][:, f].tocsr()
        if att.T is None:
            return self.K[f][:, f].tocsr(), (self.M[f][:, f] + att.M_add).tocsr()
        T = att.T
        K = (T.T @ (self.K @ T)).tocsr()
        M = (T.T @ (self.M @ T) + att.M_add).tocsr()
        # exact symmetry (the triple products round differently on the two triangles)
        return (0.5 * (K + K.T)).tocsr(), (0.5 * (M + M.T)).tocsr()

    def expand(self, x: np.ndarray) -> np.ndarray:
        """Unknowns (nq,) or (nq, m) -> full vectors with zeros on fixed DOFs (T x with a rigid tie)."""
        T = None if self.attachment is None else self.attachment.T
        if T is not None:
            return np.asarray(T @ x)
        full = np.zeros((self.K.shape[0],) + x.shape[1:], dtype=x.dtype)
        full[self.free] = x
        return full

    def restrict(self, full: np.ndarray) -> np.ndarray:
        """Full vectors -> the unknowns (the inverse of :meth:`expand` on its range)."""
        P = None if self.attachment is None else self.attachment.P
        return full[self.free] if P is None else np.asarray(P @ full)

    def on_unknowns(self, G: sp.spmatrix) -> sp.csr_matrix:
        """An operator on full DOF vectors (rows x ndof_full) as one on the unknowns: G[:, free] or G T."""
        T = None if self.attachment is None else self.attachment.T
        return G[:, self.free] if T is None else (G @ T).tocsr()

    def facets(self, group: str) -> np.ndarray:
        """scikit-fem facet indices of a named surface group."""
        return group_facets(self.basis.mesh, self.mesh, group)

    def facet_dofs(self, group: str, components: str = "xyz") -> np.ndarray:
        """The vector DOFs of ``components`` (a subset of ``"xyz"``) on the named surface group."""
        s = np.unique(self.basis.get_dofs(self.facets(group)).flatten())
        comps = np.array(sorted(COMPONENTS[c] for c in set(components)))
        return (3 * s[:, None] + comps[None, :]).ravel()

    def nodal_displacement(self, u: np.ndarray) -> np.ndarray:
        """Displacement (npoints, 3, ...) at the mesh nodes, from a full DOF vector (or columns)."""
        return _nodal_values(self, u)


def _facets_index(skm, tri: np.ndarray) -> np.ndarray:
    """scikit-fem facet indices of triangles given by their corner vertex numbers."""
    key_mesh = np.sort(skm.facets, axis=0).T
    key = np.sort(tri, axis=1)
    nv = skm.p.shape[1]
    code_mesh = (key_mesh[:, 0].astype(np.int64) * nv + key_mesh[:, 1]) * nv + key_mesh[:, 2]
    code = (key[:, 0].astype(np.int64) * nv + key[:, 1]) * nv + key[:, 2]
    order = np.argsort(code_mesh)
    pos = np.minimum(np.searchsorted(code_mesh[order], code), code_mesh.size - 1)
    if np.any(code_mesh[order][pos] != code):
        raise ValueError("a group's triangles are not faces of the tetrahedral mesh")
    return order[pos]


def _vertex_renumbering(mesh: TetMesh) -> np.ndarray:
    """Mesh node -> scikit-fem vertex index (-1 for mid-edge nodes)."""
    uniq = np.unique(mesh.tets[:, :4])
    ren = np.full(mesh.points.shape[0], -1, dtype=np.int64)
    ren[uniq] = np.arange(uniq.size)
    return ren


def group_facets(skm, mesh: TetMesh, group: str) -> np.ndarray:
    """scikit-fem facet indices of a named surface group."""
    if group not in mesh.facets:
        raise ValueError(f"the mesh has no surface group {group!r}; it has {sorted(mesh.facets)}")
    ren = _vertex_renumbering(mesh)
    return _facets_index(skm, ren[mesh.facets[group][:, :3]])


def _scalar_node_of_mesh_node(model: ElasticModel) -> np.ndarray:
    """Scalar DOF of each mesh node (-1 where none: mid-edge nodes under P1)."""
    mesh, basis = model.mesh, model.basis
    ren = _vertex_renumbering(mesh)
    node = np.where(ren >= 0, ren, -1)
    if model.element_order == 2 and mesh.order == 2:
        t2e = basis.mesh.t2e  # local edges 01, 12, 02, 03, 13, 23 = local mid nodes 4..9
        node[mesh.tets[:, 4:].T.ravel()] = basis.edge_dofs[0, t2e.ravel()]
    return node


def _nodal_values(model: ElasticModel, u: np.ndarray) -> np.ndarray:
    node = _scalar_node_of_mesh_node(model)
    U = u.reshape((-1, 3) + u.shape[1:])
    out = np.zeros((node.size, 3) + u.shape[1:], dtype=u.dtype)
    ok = node >= 0
    out[ok] = U[node[ok]]
    if np.any(~ok):  # P1 on a curved mesh: mid-edge nodes take the mean of their edge's ends
        pairs = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))
        for j, (a, b) in enumerate(pairs):
            out[model.mesh.tets[:, 4 + j]] = 0.5 * (out[model.mesh.tets[:, a]] + out[model.mesh.tets[:, b]])
    return out


def count_dofs(mesh: TetMesh, element_order: int = 2) -> int:
    """The number of DOF :func:`assemble_elasticity` will have on ``mesh``, counted before assembly.

    3 per vertex for P1; 3 per vertex and per edge for P2 (a tetra10 mesh: 3 per node). The size
    guard (:func:`femgran.limits.check_budget`) is asked with it before anything is allocated.
    """
    t = mesh.tets
    if element_order == 1:
        return 3 * int(np.unique(t[:, :4]).size)
    if t.shape[1] == 10:
        return 3 * int(np.unique(t).size)
    pairs = np.sort(t[:, [0, 1, 1, 2, 0, 2, 0, 3, 1, 3, 2, 3]].reshape(-1, 2), axis=1)
    edges = np.unique(pairs[:, 0].astype(np.int64) * (int(t.max()) + 1) + pairs[:, 1]).size
    return 3 * (int(np.unique(t).size) + int(edges))


def parse_fix(text: str) -> tuple[str, str]:
    """``"GROUP:COMPONENTS"`` (e.g. ``"side_x:yz"``) -> ``("side_x", "yz")``; ValueError if malformed.

    The group is everything before the last colon (group names may hold colons); the
    components a non-empty subset of ``xyz``, each at most once.
    """
    group, sep, comps = str(text).rpartition(":")
    if not sep or not group:
        raise ValueError(f"a support must be GROUP:COMPONENTS (e.g. side_x:yz), got {text!r}")
    _check_components(group, comps)
    return group, comps


def _check_components(group: str, comps) -> None:
    if not isinstance(comps, str) or not comps or set(comps) - set(COMPONENTS) or len(set(comps)) != len(comps):
        raise ValueError(f"the components fixed on {group!r} must be a non-empty subset of 'xyz' "
                         f"(each letter once), got {comps!r}")


def check_supports(mesh: TetMesh, clamp=(), fix=None) -> dict:
    """The supports as one ``{group: components}`` dict, checked against the mesh's surface groups.

    ``clamp`` groups fix ``"xyz"``; ``fix`` maps a group to the components it fixes (a
    group in both fixes the union). Raises ValueError naming an unknown group (with the
    groups the mesh has) or bad components, before any assembly work.
    """
    out: dict[str, set] = {}
    items = [(g, "xyz") for g in (clamp or ())] + list((fix or {}).items())
    for group, comps in items:
        _check_components(group, comps)
        if group not in mesh.facets:
            raise ValueError(f"the mesh has no surface group {group!r}; it has {sorted(mesh.facets)}")
        out.setdefault(group, set()).update(comps)
    return {g: "".join(sorted(c)) for g, c in out.items()}


def assemble_elasticity(
    mesh: TetMesh,
    materials: Material | dict,
    *,
    element_order: int = 2,
    clamp: tuple[str, ...] = ("base",),
    fix: dict | None = None,
    formulation: str = "auto",
) -> ElasticModel:
    """Assemble stiffness and consistent mass of a linear-elastic body.

    scikit-fem supplies the (isoparametric) mapping, quadrature and scalar basis
    gradients; the element matrices are formed for all elements at once with
    ``einsum`` (a tested equivalent of scikit-fem's vector elasticity forms,
    several times faster, see tests/test_fem.py).

    Parameters
    ----------
    mesh : TetMesh
        Any tetrahedral mesh with named groups.
    materials : Material or dict of str to Material
        One material for the whole body, or one per volume group.
    element_order : {1, 2}
        P1 or P2 (default; P1 locks in bending and near nu = 0.5 and warns).
    clamp : tuple of str
        Surface groups held at zero displacement; ``()`` for a free body (and for a mesh
        without a ``base`` group).
    fix : dict of str to str, optional
        Per-component supports: surface group -> the components held at zero, a non-empty
        subset of ``"xyz"`` (global axes). A simple support of the side face x = 0 of a plate
        is ``{"side_x0": "yz"}`` (u_z and the tangential u_y zero, u_x free). Combined with
        ``clamp`` (a group in both fixes the union).
    formulation : {"auto", "displacement", "P2-P0"}
        Volumetric term: ``"auto"`` projects it (P2-P0) in the volume groups whose
        nu > :data:`NU_LOCK` and keeps the displacement form elsewhere; the other
        two force one form everywhere. P1 accepts ``"auto"`` and ``"displacement"``.

    Returns
    -------
    ElasticModel

    Raises
    ------
    ValueError
        For an unknown group or component, a group without material, a bad order or
        formulation -- all before any assembly.

    Examples
    --------
    >>> from femgran.fem import read_mesh, assemble_elasticity        # doctest: +SKIP
    >>> from femgran.materials import Material
    >>> steel = Material(E=200e9, nu=0.3, rho=8000.0)
    >>> model = assemble_elasticity(read_mesh("plate.msh"), steel, clamp=(),
    ...                             fix={"x0": "yz", "x1": "yz", "y0": "xz", "y1": "xz"})
    """
    from skfem import Basis, ElementTetP1, ElementTetP2

    supports = check_supports(mesh, clamp, fix)
    if element_order not in (1, 2):
        raise ValueError(f"element order must be 1 or 2, got {element_order!r}")
    if isinstance(materials, Material):
        materials = {name: materials for name in mesh.volumes} or {"volume": materials}
    missing = set(mesh.volumes) - set(materials)
    if missing:
        raise ValueError(f"no material for volume group(s) {sorted(missing)}")
    groups = mesh.volumes or {"volume": np.arange(mesh.tets.shape[0])}
    forms = _group_formulations(formulation, element_order, {g: materials[g] for g in groups})
    if element_order == 1:
        worst = max(m.nu for m in materials.values())
        if worst > 0.45:
            warnings.warn(f"P1 tetrahedra lock for nu = {worst}: use element order 2", stacklevel=2)
    t0 = time.perf_counter()
    skm = to_skfem(mesh, element_order)
    elem = ElementTetP2() if element_order == 2 else ElementTetP1()
    curved = mesh.order == 2 and element_order == 2
    qk, qm = QUADRATURE_ORDER[(element_order, 2 if curved else 1)]
    lam_e, mu_e, rho_e, proj_e = _element_fields(mesh.tets.shape[0], groups, materials, forms)
    bk = Basis(skm, elem, intorder=qk)
    Ke, t_proj = _element_stiffness(bk, lam_e, mu_e, proj_e)
    bm = Basis(skm, elem, intorder=qm) if qm != qk else bk
    nb = len(bk.basis)
    Phi = np.stack([np.asarray(bm.basis[i][0]) for i in range(nb)])  # (nb, nel, nqp)
    Ms = np.einsum("eq,ieq,jeq->eij", bm.dx, Phi, Phi, optimize=True) * rho_e[:, None, None]
    pattern = ElementPattern(bk.element_dofs, bk.N)
    K = pattern.block_matrix(Ke)
    M = sp.kron(pattern.matrix(Ms), sp.identity(3), format="csr")  # DOF 3 s + c: kron ordering
    n = K.shape[0]
    label = "+".join(f for f in ("displacement", "P2-P0") if f in forms.values())
    model = ElasticModel(mesh=mesh, basis=bk, K=K, M=M, fixed=np.zeros(0, int), free=np.arange(n),
                         element_order=element_order, materials=dict(materials), timings_s={},
                         formulation=label, formulations=forms)
    fixed = (np.unique(np.concatenate([model.facet_dofs(g, c) for g, c in supports.items()])) if supports
             else np.zeros(0, dtype=int))
    free = np.setdiff1d(np.arange(n), fixed)
    dt = time.perf_counter() - t0
    logger.info("assembled %d DOFs (P%d, %s, %s) in %.2f s", n, element_order, "curved" if curved else "straight",
                label, dt)
    timings = {"assemble": dt, "projection": t_proj} if proj_e.any() else {"assemble": dt}
    return ElasticModel(mesh=mesh, basis=bk, K=K, M=M, fixed=fixed, free=free, element_order=element_order,
                        materials=dict(materials), timings_s=timings, formulation=label, formulations=forms,
                        supports=supports)


def _group_formulations(formulation: str, element_order: int, materials: dict) -> dict:
    """Volumetric formulation per volume group (see :func:`assemble_elasticity`)."""
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation must be one of {FORMULATIONS}, got {formulation!r}")
    if element_order == 1:
        if formulation == "P2-P0":
            raise ValueError("the P2-P0 formulation needs element order 2")
        return {g: "displacement" for g in materials}
    if formulation == "auto":
        return {g: "P2-P0" if m.nu > NU_LOCK else "displacement" for g, m in materials.items()}
    return {g: formulation for g in materials}


def _element_fields(nel: int, groups: dict, materials: dict, forms: dict):
    """Per-element lam, mu, rho and whether the volumetric term is projected."""
    lam_e, mu_e, rho_e = np.zeros(nel), np.zeros(nel), np.zeros(nel)
    proj_e = np.zeros(nel, dtype=bool)
    for name, idx in groups.items():
        lam, mu = lame_parameters(materials[name].E, materials[name].nu)
        lam_e[idx], mu_e[idx], rho_e[idx] = lam, mu, materials[name].rho
        proj_e[idx] = forms[name] == "P2-P0"
    return lam_e, mu_e, rho_e, proj_e


def _element_stiffness(bk, lam_e, mu_e, proj_e) -> tuple[np.ndarray, float]:
    """Element stiffness blocks (nel, nb, nb, 3, 3) and the seconds spent on the P2-P0 projection.

    Elements with ``proj_e`` get lam b b^T / |e| (b_ia = int_e d_a phi_i, i.e. the
    row of B for element e) in place of the volumetric lam D; the others are
    computed exactly as without projection (bit for bit).
    """
    nb = len(bk.basis)
    G = np.stack([bk.basis[i][0].grad for i in range(nb)])  # (nb, 3, nel, nqp)
    D = np.einsum("eq,iaeq,jbeq->eijab", bk.dx, G, G, optimize=True)  # int d_a phi_i d_b phi_j
    tr = np.einsum("eijcc->eij", D)
    lam_d = np.where(proj_e, 0.0, lam_e) if proj_e.any() else lam_e
    # 3x3 blocks of the element stiffness: lam D_ab + mu (D_ba + delta_ab tr D)
    Ke = lam_d[:, None, None, None, None] * D + mu_e[:, None, None, None, None] * D.transpose(0, 1, 2, 4, 3)
    Ke[..., [0, 1, 2], [0, 1, 2]] += (mu_e[:, None, None] * tr)[..., None]
    if not proj_e.any():
        return Ke, 0.0
    t0 = time.perf_counter()
    p = np.flatnonzero(proj_e)
    dx = bk.dx[p]
    b = np.einsum("eq,iaeq->eia", dx, G[:, :, p, :])  # int_e div(phi_i e_a) = int_e d_a phi_i
    w = (lam_e[p] / dx.sum(axis=1))[:, None, None, None, None]  # lam / |e|, |e| by the same rule
    Ke[p] += w * np.einsum("eia,ejb->eijab", b, b)
    return Ke, time.perf_counter() - t0
