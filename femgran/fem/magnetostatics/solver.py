"""Assembly and solution of the A_phi problem (isoparametric P2, Kelvin exterior, Newton for a saturating sphere)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from ...errors import ComputationError
from .model import MU0, _Setup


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
