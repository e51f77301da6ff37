"""The chain on flexible magnets: bead (6 DOF) + reduced magnet in one Bloch cell (route 1, omega(k)).

Reduction (free-interface, MacNeal/Rubin form): the magnet's interface motion
q = (u_x, u_y, u_z, theta_y) of the ``face`` coupling is

    q = sum_j g_j eta_j + R f,   R = C0 - sum_j g_j g_j^T / omega_j^2,

with m retained clamped-base modes (modal coordinates eta_j, unit modal mass,
stiffness omega_j^2), gains g_j = G phi_j and the residual static flexibility
R of the omitted ones. R is in series with the bead–magnet contact spring K̃:
K_s = (K̃^-1 + R)^-1 acts between the bead's contact point and sum_j g_j eta_j.
Only bead–bead springs carry the Bloch phase. With no modes and C0 = 0 (a
rigid magnet) the cell is the rigid-substrate one exactly.

The magnet is axisymmetric: each retained mode is assigned to the plane of its
kind (bending in x and axial: sagittal; bending in z and torsion: horizontal)
and its gains in the other plane, and the splitting of degenerate pairs (both
mesh asymmetry, ~1e-5), are dropped, so that the two planes stay decoupled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .contact import ChainSetup
from .lattice import DOF_NAMES, BlochCell, bead_chain_cell, contact_point_map

__all__ = ["ReducedMagnet", "reduce_magnet", "coupled_cell", "magnet_participation", "reduced_substrate"]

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
        return int(self.omega.size)

    def flexibility(self, f_Hz: float) -> np.ndarray:
        """Interface dynamic flexibility of the reduced magnet, diagonal (4,): R + sum g g / (w_j^2 - w^2)."""
        w2 = (2 * math.pi * f_Hz) ** 2
        return self.residual + np.einsum("m,ma->a", 1.0 / (self.omega**2 - w2), self.gains**2)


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


def coupled_cell(setup: ChainSetup, magnet: ReducedMagnet | None) -> BlochCell:
    """Bloch cell of a bead on a reduced magnet (``magnet=None``: the rigid-substrate cell)."""
    base = bead_chain_cell(setup)
    if magnet is None:
        return base
    kt = np.array([setup.Kt_S, setup.Kt_N, setup.Kt_S, setup.Kt_T])
    with np.errstate(divide="ignore"):
        ks = np.where(kt > 0, 1.0 / (1.0 / np.where(kt > 0, kt, 1.0) + magnet.residual), 0.0)
    m = magnet.n_modes
    T = contact_point_map(setup.radius)
    n = 6 + m
    K0 = np.zeros((n, n))
    K1 = np.zeros((n, n))
    # bead part without its rigid substrate spring, then the spring K_s to the modal interface motion
    rigid_sub = bead_chain_cell(setup.with_substrate(Kt_S=0.0, Kt_N=0.0, Kt_T=0.0))
    K0[:6, :6] = rigid_sub.K0 + T.T @ np.diag(ks) @ T
    K1[:6, :6] = rigid_sub.K1
    Gm = magnet.gains.T  # (4, m)
    K0[:6, 6:] = -T.T @ np.diag(ks) @ Gm
    K0[6:, :6] = K0[:6, 6:].T
    K0[6:, 6:] = np.diag(magnet.omega**2) + Gm.T @ np.diag(ks) @ Gm
    mass = np.concatenate([base.mass, np.ones(m)])
    labels = base.dof_labels + tuple(f"magnet{j}:{p}_mode" for j, p in enumerate(magnet.planes))
    pattern = np.zeros((n, n), bool)
    pattern[:6, :6] = base.pattern
    plane_of_bead = ["sagittal" if d in ("u_x", "u_y", "phi_z") else "horizontal" for d in DOF_NAMES]
    for j, p in enumerate(magnet.planes):
        pattern[6 + j, 6 + j] = True
        for i, q in enumerate(plane_of_bead):
            if q == p:
                pattern[i, 6 + j] = pattern[6 + j, i] = True
    return BlochCell(K0, K1, mass, base.lattice_constant, labels, pattern, base.omega_ref)


def magnet_participation(bands, n_bead_dofs: int = 6) -> np.ndarray:
    """Share of each band's kinetic energy in the magnet's modal DOFs, shape (nk, nb)."""
    return bands.polarisation[:, n_bead_dofs:, :].sum(axis=1)


def reduced_substrate(setup: ChainSetup, magnet: ReducedMagnet):
    """f -> (Kt_Sx, Kt_N, Kt_Sz, Kt_T) of the contact in series with the reduced magnet (for route 2)."""
    from .substrate import dynamic_substrate

    return dynamic_substrate(setup, magnet.flexibility)
