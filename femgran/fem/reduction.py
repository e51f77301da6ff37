"""Craig–Bampton reduction of a magnet to its ``face``-coupling interface.

The interface DOFs are the four weighted averages q = G u (not nodes), so they
are held as linear constraints with Lagrange multipliers:

* constraint modes Psi (n x 4): static responses to unit averages,
  [[K, G^T], [G, 0]] [Psi; Lambda] = [0; I];
* fixed-interface modes: K phi = omega^2 M phi on {u : G u = 0}, by shift-invert
  Lanczos on the saddle-point operator (PARDISO's symmetric indefinite factorisation).

Reduced matrices on (q, eta): K_r = T^T K T, M_r = T^T M T with T = [Psi, Phi].
The static condensation is exact (K_r restricted to q is C0^-1); the modes
converge to the full model as more are kept.

Free-interface form (MacNeal/Rubin, :func:`reduce_magnet`): the interface motion
q = (u_x, u_y, u_z, theta_y) of the ``face`` coupling is

    q = sum_j g_j eta_j + R f,   R = C0 - sum_j g_j g_j^T / omega_j^2,

with m retained clamped-base modes (modal coordinates eta_j, unit modal mass,
stiffness omega_j^2), gains g_j = G phi_j and the residual static flexibility R
of the omitted ones, which goes in series with whatever touches the interface.
The magnet is axisymmetric: each retained mode is assigned to the plane of its
kind (bending in x and axial: sagittal; bending in z and torsion: horizontal)
and its gains in the other plane, and the splitting of degenerate pairs (both
mesh asymmetry, ~1e-5), are dropped, so that the two planes stay decoupled.
Both forms tend to the same bands (:mod:`femgran.coupling.cells` builds the cells).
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

__all__ = ["CraigBampton", "craig_bampton", "ReducedMagnet", "reduce_magnet", "compliance_operator"]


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
        """m, the number of fixed-interface modes kept."""
        return int(self.omega.size)


def craig_bampton(model: ElasticModel, n_modes: int, backend: str = "auto") -> CraigBampton:
    """Craig–Bampton reduction with the face-coupling averages as the interface."""
    K, M = model.reduced()
    G = model.on_unknowns(face_coupling(model)).tocsr()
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


# interface DOF -> plane
_IFACE_PLANE = ("sagittal", "sagittal", "horizontal", "horizontal")  # u_x, u_y, u_z, theta_y


@dataclass(frozen=True, eq=False)
class ReducedMagnet:
    """A magnet reduced to its interface (SI).

    Attributes
    ----------
    omega : ndarray, shape (m,)
        Retained natural angular frequencies [rad/s].
    gains : ndarray, shape (m, 4)
        Interface gains g_j of the mass-normalised modes.
    planes : tuple of str
        Plane of each retained mode.
    residual : ndarray, shape (4,)
        Diagonal residual static flexibility R (m/N, rad/(N m)).
    static : ndarray, shape (4,)
        Diagonal static compliance C0.
    """

    omega: np.ndarray
    gains: np.ndarray
    planes: tuple
    residual: np.ndarray
    static: np.ndarray

    @property
    def n_modes(self) -> int:
        """Number of retained elastic modes."""
        return int(self.omega.size)

    def flexibility(self, f_Hz: float) -> np.ndarray:
        """Interface dynamic flexibility of the reduced magnet, diagonal (4,): R + sum g g / (w_j^2 - w^2)."""
        w2 = (2 * math.pi * f_Hz) ** 2
        return self.residual + np.einsum("m,ma->a", 1.0 / (self.omega**2 - w2), self.gains**2)

    def flexibility_matrix(self, f_Hz: float) -> np.ndarray:
        """The full 4 x 4 interface flexibility diag(R) + sum_j g_j g_j^T / (w_j^2 - w^2).

        Exactly what the reduced magnet's DOFs give the interface once condensed at f
        (the coupled cell's magnet seen through its contact).
        """
        w2 = (2 * math.pi * f_Hz) ** 2
        return np.diag(self.residual) + np.einsum("m,ma,mb->ab", 1.0 / (self.omega**2 - w2), self.gains, self.gains)


def reduce_magnet(compliance, modes, n_modes: int | None = None, f_cutoff_Hz: float | None = None) -> ReducedMagnet:
    """Build the reduced magnet from an interface compliance and classified modes.

    Parameters
    ----------
    compliance : femgran.fem.compliance.InterfaceCompliance
        Its static C0 (face coupling); its modal data are not used.
    modes : femgran.fem.modes.Modes
        Classified modes (degenerate pairs rotated), e.g. ``solve_modes(model, n)``.
    n_modes : int, optional
        Keep the first n elastic modes ...
    f_cutoff_Hz : float, optional
        ... or those below this frequency (default: all given).
    """
    keep = [i for i, k in enumerate(modes.kinds) if k != "rigid"]
    if f_cutoff_Hz is not None:
        keep = [i for i in keep if modes.frequencies[i] <= f_cutoff_Hz]
    if n_modes is not None:
        keep = keep[:n_modes]
    G = compliance_operator(compliance)
    gains = (G @ modes.shapes[:, keep]).T if keep else np.zeros((0, 4))
    omega = 2 * math.pi * modes.frequencies[keep]
    planes = []
    for j, i in enumerate(keep):
        kind, pol = modes.kinds[i], modes.polarisation[i]
        if kind == "flexural" and pol in ("x", "z"):
            plane = "sagittal" if pol == "x" else "horizontal"
        elif kind == "axial":
            plane = "sagittal"
        elif kind == "torsional":
            plane = "horizontal"
        else:
            plane = _IFACE_PLANE[int(np.argmax(np.abs(gains[j]) / np.sqrt(np.abs(np.diag(compliance.static)))))]
        planes.append(plane)
        for a in range(4):
            if _IFACE_PLANE[a] != plane:
                gains[j, a] = 0.0
    # degenerate pairs: one frequency for both (the mesh splits them by ~1e-5)
    omega = omega.copy()
    for j in range(len(keep) - 1):
        if planes[j] != planes[j + 1] and abs(omega[j + 1] / omega[j] - 1) < 1e-3 \
                and modes.kinds[keep[j]] == modes.kinds[keep[j + 1]] == "flexural":
            omega[j] = omega[j + 1] = math.sqrt(0.5 * (omega[j] ** 2 + omega[j + 1] ** 2))
    C0 = np.diag(compliance.matrix).copy()
    resid = C0 - (np.einsum("ma,m->a", gains**2, 1.0 / omega**2) if keep else 0.0)
    return ReducedMagnet(omega, np.asarray(gains), tuple(planes), resid, C0)


def compliance_operator(compliance):
    """The face-coupling operator G stored with an InterfaceCompliance (attached by femgran.fem)."""
    G = getattr(compliance, "operator", None)
    if G is None:
        raise ValueError("the compliance carries no coupling operator: build it with interface_compliance()")
    return G
