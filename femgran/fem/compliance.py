"""Compliance of the magnet at the bead's contact point: static, and dynamic by mode acceleration.

Interface DOFs (the lattice frame): q = (u_x, u_y, u_z, theta_y), the contact
point's three translations and the twist about the magnet's axis.

``face`` coupling (default, RBE3-like distributing coupling): q = G u with
G the top-face averages -- u_c averaged over the face, and theta_y the
area-weighted least-squares rotation about y, theta = int u.(z, 0, -x) dA / int r^2 dA.
A unit interface load is spread with the same weights (uniform traction 1/A;
tangential traction (z, 0, -x) / int r^2 dA for a unit torque), so the load
vectors are G^T and the compliance C = G K^-1 G^T is symmetric by
construction. The same G is the interface of the reduced (Craig–Bampton)
magnet of the coupled lattice model.

``patch``: the same construction over a circle of radius a_p around (0, H, 0)
(translations only), minus the half-space compliance of that patch load, which
the Hertz–Mindlin contact already contains: the mean surface displacement of a
uniform pressure / shear traction on a circle of a half-space (Boussinesq and
Cerruti averaged over the disc, Johnson, *Contact Mechanics*, ch. 3):

    w_mean / P = 8 (1 - nu) / (3 pi^2 G a),   u_mean / Q = 4 (2 - nu) / (3 pi^2 G a).

Dynamic compliance (mode acceleration with a second-order static correction):
with mass-normalised modes phi_j, g_j = G phi_j, X = K^-1 G^T,

    C(omega) = C0 + omega^2 C1 + sum_j g_j g_j^T omega^4 / (omega_j^4 (omega_j^2 - omega^2)),
    C0 = G K^-1 G^T,  C1 = X^T M X  (= sum over all modes of g g^T / omega_j^4),

exact when all modes are kept. Truncated, its error is about
omega^4 sum_{j>m} g g^T / omega_j^6: a factor (omega / omega_{m+1})^2 below the
classical (first-order) mode-acceleration error, which matters for stubby
magnets whose top face couples to many high modes. C0 and C1 come from the
same four solves. Checked against direct harmonic solves in the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .elasticity import ElasticModel, _scalar_node_of_mesh_node
from .solvers import factorize

__all__ = [
    "INTERFACE_DOFS",
    "InterfaceCompliance",
    "face_coupling",
    "patch_coupling",
    "halfspace_patch_compliance",
    "static_compliance",
    "interface_compliance",
    "harmonic_compliance",
]

INTERFACE_DOFS = ("u_x", "u_y", "u_z", "theta_y")
_MM = 1e3  # m -> mm: the face integrals run in millimetres (see _coupling)


def face_coupling(model: ElasticModel, group: str = "top") -> sp.csr_matrix:
    """The 4 x ndof averaging operator G of the face coupling on a (flat, y = const) face group."""
    return _coupling(model, group, None)


def patch_coupling(model: ElasticModel, radius: float, centre=None, group: str = "top") -> sp.csr_matrix:
    """The averaging operator over a circle of ``radius`` [m] around ``centre`` (default the face centre).

    Translations only: the twist row is zero. Mesh the magnet with
    ``MagnetSpec(patch_radius=radius)`` so that element edges follow the circle: the
    uniform load is then integrated exactly.
    """
    return _coupling(model, group, (radius, centre))


def _coupling(model, group, patch):
    """Averaging operator over a flat face y = const (all of it, or a circular patch).

    The face's triangles (triangle6 on a curved mesh) are integrated as a 2D
    scikit-fem mesh in the x-z plane: the face is planar, so this is exact for
    its (possibly curved-edged) geometry and avoids the inverse isoparametric map
    of a 3D facet basis, whose Newton iteration fails on small curved elements.
    Integration runs in millimetres; the weights are rescaled to SI. A patch whose
    circle is imprinted in the mesh (surface group ``patch`` of that radius) is
    integrated exactly over its triangles; otherwise the disc's indicator is sampled
    at the quadrature points (straddling triangles: an approximate load).
    """
    from skfem import Basis

    m2, b2, dof3, conn, xz = _face_basis(model, group)
    cx, cz, mask, conforming = _patch_disc(model, patch, conn, xz)
    if conforming is not None:
        # only the patch's triangles: an exact integral of the uniform load over the disc
        b2 = Basis(m2, b2.elem, intorder=4, elements=np.flatnonzero(conforming))
    wa, wx, wz, J = _face_moments(b2, cx, cz, None if conforming is not None else mask)
    return _averaging_operator(model.K.shape[0], dof3, wa, wx, wz, J, twist=patch is None)


def _face_basis(model, group):
    """A 2D basis on the face group's triangles in the x-z plane [mm], and its 2D -> 3D scalar DOF map.

    Returns (mesh, basis, dof3, conn, xz): dof3[i] is the volume basis's scalar DOF of
    2D DOF i, conn the face triangles used (mesh nodes), xz their nodes' coordinates [mm].
    """
    from skfem import Basis, ElementTriP1, ElementTriP2, MeshTri1, MeshTri2

    tri = model.mesh.facets.get(group)
    if tri is None:
        raise ValueError(f"the mesh has no surface group {group!r}")
    pts = model.mesh.points
    if np.ptp(pts[tri.ravel(), 1]) > 1e-9 * np.ptp(pts[:, 1]):
        raise ValueError(f"surface group {group!r} is not a flat face y = const")
    node_of = _scalar_node_of_mesh_node(model)
    order2 = tri.shape[1] == 6 and model.element_order == 2
    conn = tri if order2 else tri[:, :3]
    used, inv = np.unique(conn, return_inverse=True)
    xz = np.ascontiguousarray(pts[used][:, [0, 2]].T * _MM)
    t = np.ascontiguousarray(inv.reshape(conn.shape).T)
    m2 = MeshTri2(xz, t) if order2 else MeshTri1(xz, t)
    b2 = Basis(m2, ElementTriP2() if order2 else ElementTriP1(), intorder=4)
    # 2D scalar DOF -> 3D scalar DOF, through the mesh node each 2D DOF sits on
    dof3 = np.full(b2.N, -1, dtype=np.int64)
    dof3[b2.element_dofs.ravel()] = node_of[conn.T.ravel()]
    if np.any(dof3 < 0):
        raise ValueError("face nodes without a DOF of the volume basis")
    return m2, b2, dof3, conn, xz


def _patch_disc(model, patch, conn, xz):
    """Centre (cx, cz) and radius [mm] of the patch, and which face triangles make up its disc.

    Returns (cx, cz, radius, conforming): radius None for the whole face; conforming
    the mask of the triangles inside the imprinted ``patch`` group when the mesh has one
    of this radius (else None: the disc is sampled).
    """
    cx, cz = (0.0, 0.0) if patch is None or patch[1] is None else (patch[1][0] * _MM, patch[1][2] * _MM)
    if patch is None:
        return cx, cz, None, None
    mask = patch[0] * _MM
    rmax = np.hypot(xz[0] - cx, xz[1] - cz).max()
    if not (math.isfinite(mask) and 0 < mask < rmax):
        raise ValueError(f"patch radius must be in (0, {rmax:.4g} mm) (inside the top face), "
                         f"got {patch[0]!r} m")
    conforming = None
    if "patch" in model.mesh.facets and patch[1] is None:
        pts = model.mesh.points
        ptri = model.mesh.facets["patch"]
        r_edge = np.hypot(pts[ptri.ravel(), 0], pts[ptri.ravel(), 2]).max() * _MM
        if abs(r_edge / mask - 1) < 1e-6:
            inside = {tuple(sorted(t)) for t in ptri[:, :3].tolist()}
            conforming = np.array([tuple(sorted(t)) in inside for t in conn[:, :3].tolist()])
    return cx, cz, mask, conforming


def _face_moments(b2, cx, cz, radius):
    """Load vectors of the area and of the first moments about (cx, cz), and the second moment J.

    ``radius`` None: over every element of ``b2``; else weighted by the disc's indicator.
    """
    from skfem import Functional, LinearForm

    def weight(x, z):
        if radius is None:
            return 1.0 + 0.0 * x
        return (np.hypot(x - cx, z - cz) <= radius).astype(float)

    @LinearForm
    def area(v, w):
        return weight(w.x[0], w.x[1]) * v

    @LinearForm
    def first_x(v, w):
        return weight(w.x[0], w.x[1]) * (w.x[0] - cx) * v

    @LinearForm
    def first_z(v, w):
        return weight(w.x[0], w.x[1]) * (w.x[1] - cz) * v

    @Functional
    def second(w):
        return weight(w.x[0], w.x[1]) * ((w.x[0] - cx) ** 2 + (w.x[1] - cz) ** 2)

    wa, wx, wz = area.assemble(b2), first_x.assemble(b2), first_z.assemble(b2)
    return wa, wx, wz, float(second.assemble(b2))


def _averaging_operator(n, dof3, wa, wx, wz, J, twist):
    """The 4 x n operator G: area-weighted mean translations, and with ``twist`` the rotation row."""
    A = wa.sum()
    nz = np.flatnonzero(wa != 0)
    sd = dof3[nz]
    rows, cols, vals = [], [], []
    for c in range(3):
        rows.append(np.full(nz.size, c))
        cols.append(3 * sd + c)
        vals.append(wa[nz] / A)
    if twist:
        # theta_y = int u.(z, 0, -x) dA / J  (first / second moment: 1/length, rescaled to SI)
        rows += [np.full(nz.size, 3), np.full(nz.size, 3)]
        cols += [3 * sd + 0, 3 * sd + 2]
        vals += [_MM * wz[nz] / J, -_MM * wx[nz] / J]
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(4, n))


def halfspace_patch_compliance(radius: float, G: float, nu: float) -> np.ndarray:
    """Mean-displacement compliance [m/N] of a uniformly loaded circle on an elastic half-space.

    Returns diag(lateral, normal, lateral, 0) in the interface order (u_x, u_y, u_z, theta_y):
    normal 8 (1 - nu) / (3 pi^2 G a), tangential 4 (2 - nu) / (3 pi^2 G a).
    """
    a = radius
    normal = 8 * (1 - nu) / (3 * math.pi**2 * G * a)
    tangential = 4 * (2 - nu) / (3 * math.pi**2 * G * a)
    return np.diag([tangential, normal, tangential, 0.0])


def static_compliance(model: ElasticModel, Gc: sp.spmatrix, backend: str = "auto",
                      second_order: bool = False):
    """C0 = G K^-1 G^T on the free DOFs (one factorisation, four solves); with
    ``second_order`` also C1 = X^T M X, X = K^-1 G^T."""
    K, M = model.reduced()
    Gf = model.on_unknowns(Gc)
    F = factorize(K, backend)
    try:
        X = F.solve(np.asarray(Gf.T.todense()))
    finally:
        F.free()
    C = np.asarray(Gf @ X)
    C = 0.5 * (C + C.T)
    if not second_order:
        return C
    C1 = X.T @ (M @ X)
    return C, 0.5 * (C1 + C1.T)


@dataclass(frozen=True, eq=False)
class InterfaceCompliance:
    """Static compliance and modal data of a magnet at its interface point.

    Attributes
    ----------
    definition : str
        ``face`` or ``patch``.
    static : ndarray, shape (4, 4)
        Static compliance C0 in (u_x, u_y, u_z, theta_y): m/N, rad/(N m) for the twist.
    static2 : ndarray, shape (4, 4)
        Second-order static term C1 = X^T M X [s^2 m/N ...].
    omega : ndarray, shape (m,)
        Retained natural angular frequencies [rad/s].
    gains : ndarray, shape (m, 4)
        g_j = G phi_j of the mass-normalised modes.
    patch_radius : float or None
    halfspace : ndarray, shape (4, 4)
        Subtracted half-space compliance (zero for ``face``).
    operator : scipy.sparse matrix or None
        The coupling operator G (4 x ndof), for the reduction of the magnet.
    """

    definition: str
    static: np.ndarray
    static2: np.ndarray
    omega: np.ndarray
    gains: np.ndarray
    patch_radius: float | None
    halfspace: np.ndarray
    operator: object = None

    @property
    def valid_below_Hz(self) -> float:
        """Half the highest retained mode [Hz]: the stated range of the mode-acceleration C(omega)."""
        return 0.5 * self.omega.max() / (2 * math.pi) if self.omega.size else 0.0

    def dynamic(self, f_Hz, loss_factor: float = 0.0) -> np.ndarray:
        """C(omega) [shape (nf, 4, 4)] at frequencies f_Hz, by mode acceleration.

        ``loss_factor`` > 0: the retained modes are damped (hysteretic modal stiffness
        omega_j^2 (1 + i eta)) and C is complex; the residual of the omitted modes stays real.
        """
        if not (math.isfinite(loss_factor) and loss_factor >= 0):
            raise ValueError(f"modal loss factor must be >= 0, got {loss_factor!r}")
        w = 2 * math.pi * np.atleast_1d(np.asarray(f_Hz, dtype=float))
        w2 = w[:, None] ** 2
        wj2 = self.omega[None, :] ** 2
        if loss_factor > 0:  # 1/(w_j^2 (1 + i eta) - w^2) - 1/w_j^2 - w^2/w_j^4: the damped modal sum's dynamic part
            coef = 1.0 / (wj2 * (1 + 1j * loss_factor) - w2) - 1.0 / wj2 - w2 / wj2**2
        else:
            coef = w2**2 / (wj2**2 * (wj2 - w2))  # (nf, m)
        corr = np.einsum("fm,ma,mb->fab", coef, self.gains, self.gains)
        return self.static[None] + w2[:, :, None] * self.static2[None] + corr - self.halfspace[None]

    def diagonal(self, C: np.ndarray) -> dict:
        """lateral (mean of x and z), axial and twist entries of a 4x4 compliance."""
        return {"lateral_m_per_N": 0.5 * (C[0, 0] + C[2, 2]), "axial_m_per_N": C[1, 1],
                "twist_rad_per_Nm": C[3, 3]}

    def offdiagonal_rel(self) -> float:
        """Largest off-diagonal entry relative to the diagonal (0 for an exactly axisymmetric mesh)."""
        C = self.static - self.halfspace
        d = np.sqrt(np.abs(np.diag(C)))
        with np.errstate(divide="ignore", invalid="ignore"):
            R = np.abs(C) / np.outer(d, d)
        R = np.where(np.outer(d, d) > 0, R, 0.0)
        np.fill_diagonal(R, 0.0)
        return float(R.max())

    @property
    def matrix(self) -> np.ndarray:
        """Static structural compliance (half-space part removed for ``patch``)."""
        return self.static - self.halfspace


def interface_compliance(model: ElasticModel, modes=None, *, definition: str = "face",
                         patch_radius: float | None = None, backend: str = "auto",
                         group: str = "top") -> InterfaceCompliance:
    """Static compliance and the modal data for C(omega) of a magnet.

    Parameters
    ----------
    model : ElasticModel
    modes : Modes, optional
        Retained modes for the dynamic compliance (none: static only). Their exact
        eigenpairs are summed (``Modes.unrotated`` when degenerate pairs were rotated:
        a rotated pair carries its tiny frequency splitting as error).
    definition : {"face", "patch"}
    patch_radius : float
        a_p [m] for ``patch``.
    group : str
        The surface group of the interface (a flat face y = const; the magnets' ``top``).
    """
    if definition == "face":
        Gc = face_coupling(model, group)
        half = np.zeros((4, 4))
    elif definition == "patch":
        if patch_radius is None:
            raise ValueError("the patch definition needs a patch radius")
        Gc = patch_coupling(model, patch_radius, group=group)
        mat = model.materials.get("magnet") or next(iter(model.materials.values()))
        half = halfspace_patch_compliance(patch_radius, mat.shear_modulus, mat.nu)
    else:
        raise ValueError(f"definition must be 'face' or 'patch', got {definition!r}")
    C, C1 = static_compliance(model, Gc, backend, second_order=True)
    if modes is not None:
        modes = modes.unrotated if modes.unrotated is not None else modes
        keep = np.array([k != "rigid" for k in modes.kinds])
        omega = 2 * math.pi * modes.frequencies[keep]
        gains = (Gc @ modes.shapes[:, keep]).T
    else:
        omega, gains = np.zeros(0), np.zeros((0, 4))
    return InterfaceCompliance(definition, C, C1, omega, np.asarray(gains), patch_radius, half, Gc)


def harmonic_compliance(model: ElasticModel, f_Hz, Gc: sp.spmatrix | None = None,
                        backend: str = "auto") -> np.ndarray:
    """Direct harmonic solves (K - omega^2 M) u = G^T: C(omega) = G u, shape (nf, 4, 4) (no damping)."""
    Gc = face_coupling(model) if Gc is None else Gc
    K, M = model.reduced()
    Gf = model.on_unknowns(Gc)
    B = np.asarray(Gf.T.todense())
    out = []
    for f in np.atleast_1d(f_Hz):
        w2 = (2 * math.pi * f) ** 2
        F = factorize((K - w2 * M).tocsr(), backend, indefinite=w2 > 0)
        try:
            out.append(np.asarray(Gf @ F.solve(B)))
        finally:
            F.free()
    return np.array(out)
