"""Craig–Bampton reduction of a magnet to its ``face``-coupling interface.

The interface DOFs are the four weighted averages q = G u (not nodes), so they
are held as linear constraints with Lagrange multipliers:

* constraint modes Psi (n x 4): static responses to unit averages,
  [[K, G^T], [G, 0]] [Psi; Lambda] = [0; I];
* fixed-interface modes: K phi = omega^2 M phi on {u : G u = 0}, by shift-invert
  Lanczos on the saddle-point operator (PARDISO's symmetric indefinite factorisation).

Reduced matrices on (q, eta): K_r = T^T K T, M_r = T^T M T with T = [Psi, Phi].
The static condensation is exact (K_r restricted to q is C0^-1); the modes
converge to the full model as more are kept. Compare :func:`femgran.coupled.reduce_magnet`
(the free-interface form with residual flexibility): both tend to the same bands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from .compliance import face_coupling
from .elasticity import ElasticModel
from .solvers import factorize

__all__ = ["CraigBampton", "craig_bampton"]


@dataclass(frozen=True, eq=False)
class CraigBampton:
    """A magnet reduced on (q, eta): the 4 interface averages and m fixed-interface modal coordinates.

    Attributes
    ----------
    K, M : ndarray, shape (4 + m, 4 + m)
        Reduced stiffness and mass (symmetric; K positive definite for a clamped magnet).
    omega : ndarray, shape (m,)
        Fixed-interface natural angular frequencies [rad/s].
    """

    K: np.ndarray
    M: np.ndarray
    omega: np.ndarray

    @property
    def n_modes(self) -> int:
        return int(self.omega.size)


def craig_bampton(model: ElasticModel, n_modes: int, backend: str = "auto") -> CraigBampton:
    """Craig–Bampton reduction with the face-coupling averages as the interface."""
    K, M = model.reduced()
    G = face_coupling(model)[:, model.free].tocsr()
    n = K.shape[0]
    Z = sp.csr_matrix((4, 4))
    # constraint modes
    S0 = sp.bmat([[K, G.T], [G, Z]], format="csr")
    F0 = factorize(S0, backend, indefinite=True)
    rhs = np.zeros((n + 4, 4))
    rhs[n:] = np.eye(4)
    try:
        Psi = F0.solve(rhs)[:n]
    finally:
        F0.free()
    Phi = np.zeros((n, 0))
    omega = np.zeros(0)
    if n_modes > 0:
        w_est = 2 * math.pi * 100.0
        sigma = -(w_est) ** 2
        S = sp.bmat([[K - sigma * M, G.T], [G, Z]], format="csr")
        F = factorize(S, backend, indefinite=True)

        def op(x):
            b = np.zeros(n + 4) if x.ndim == 1 else np.zeros((n + 4, x.shape[1]))
            b[:n] = x
            return F.solve(b)[:n]

        try:
            OP = sla.LinearOperator((n, n), matvec=op, dtype=float)
            # ARPACK works in the M inner product; the operator maps into {G u = 0}
            v0 = op(np.ones(n))
            lam, Phi = sla.eigsh(K, k=n_modes, M=M, sigma=sigma, OPinv=OP, which="LM", v0=v0)
        finally:
            F.free()
        order = np.argsort(lam)
        lam, Phi = lam[order], Phi[:, order]
        Phi = Phi / np.sqrt(np.einsum("ij,ij->j", Phi, M @ Phi))[None, :]
        omega = np.sqrt(np.clip(lam, 0, None))
    T = np.hstack([Psi, Phi])
    Kr = T.T @ (K @ T)
    Mr = T.T @ (M @ T)
    return CraigBampton(0.5 * (Kr + Kr.T), 0.5 * (Mr + Mr.T), omega)


def craig_bampton_cell(setup, cb: CraigBampton):
    """Bloch cell of a bead on a Craig–Bampton magnet: bead (6) + magnet (4 + m) DOFs.

    The contact spring K̃ = diag(Kt_S, Kt_N, Kt_S, Kt_T) joins the bead's contact point
    to the interface averages q. The magnet block is taken to unit mass by the
    Cholesky factor of M_r (new coordinates p = L^T (q, eta)), as the Bloch solver
    wants a diagonal mass matrix. The mesh's tiny asymmetry couples the planes, so
    the cell is one block.
    """
    from ..lattice import BlochCell, bead_chain_cell, contact_point_map

    base = bead_chain_cell(setup.with_substrate(Kt_S=0.0, Kt_N=0.0, Kt_T=0.0))
    nm = cb.K.shape[0]
    # Jacobi-scale first (the twist average's "mass" is ~1e-8 of the translations'), then
    # Cholesky: (q, eta) = D L^-T p with L L^T = D M D
    D = np.diag(1.0 / np.sqrt(np.diag(cb.M)))
    L = np.linalg.cholesky(D @ cb.M @ D)
    W = D @ np.linalg.inv(L).T  # (q, eta) = W p
    Kp = W.T @ cb.K @ W  # magnet stiffness in p
    E = W[:4, :]  # q = E p
    kt = np.diag([setup.Kt_S, setup.Kt_N, setup.Kt_S, setup.Kt_T])
    T = contact_point_map(setup.radius)
    n = 6 + nm
    K0 = np.zeros((n, n))
    K1 = np.zeros((n, n))
    K0[:6, :6] = base.K0 + T.T @ kt @ T
    K1[:6, :6] = base.K1
    K0[:6, 6:] = -T.T @ kt @ E
    K0[6:, :6] = K0[:6, 6:].T
    K0[6:, 6:] = Kp + E.T @ kt @ E
    K0 = 0.5 * (K0 + K0.T)
    mass = np.concatenate([base.mass, np.ones(nm)])
    labels = base.dof_labels + tuple(f"magnet:p{j}" for j in range(nm))
    return BlochCell(K0, K1, mass, base.lattice_constant, labels, np.ones((n, n), bool), setup.omega0)
