"""The chain on flexible magnets: bead (6 DOF) + reduced magnet in one Bloch cell (route 1, omega(k)).

The magnet comes reduced by :func:`femgran.fem.reduction.reduce_magnet` (the
free-interface form: retained clamped-base modes with unit modal mass and their
interface gains, plus the residual static flexibility R of the omitted ones).
R is in series with the bead–magnet contact spring K̃:
K_s = (K̃^-1 + R)^-1 acts between the bead's contact point and sum_j g_j eta_j.
Only bead–bead springs carry the Bloch phase. With no modes and C0 = 0 (a
rigid magnet) the cell is the rigid-substrate one exactly. The cell is a plain
:class:`~femgran.lattice.BlochCell`: bands, complex bands and finite chains take
it like any other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..fem.reduction import CraigBampton, ReducedMagnet
from ..lattice import BlochCell, ChainSetup, bead_chain_cell, contact_point_map

__all__ = ["coupled_cell", "coupled_cell_parts", "CoupledCellParts", "magnet_participation", "craig_bampton_cell"]


def _bead_without_substrate(setup: ChainSetup) -> BlochCell:
    """The bead's cell with no substrate spring: the magnet side is added by the caller."""
    return bead_chain_cell(setup.with_substrate(Kt_S=0.0, Kt_N=0.0, Kt_T=0.0))


def _padded(A: np.ndarray, n: int) -> np.ndarray:
    out = np.zeros((n, n))
    out[:A.shape[0], :A.shape[1]] = A
    return out


def coupled_cell(setup: ChainSetup, magnet: ReducedMagnet | None, loss_factor: float = 0.0) -> BlochCell:
    """Bloch cell of a bead on a reduced magnet (``magnet=None``: the rigid-substrate cell).

    DOFs: the bead's six, then one modal coordinate per retained magnet mode, in
    the plane the reduction assigned to it (``BlochCell.dof_planes``).
    ``loss_factor`` is the magnet's modal (hysteretic) loss factor: the modal
    stiffnesses omega_j^2 are the cell's ``structural`` part, damped by it in a
    finite chain (the bands are those of the undamped cell).
    """
    if magnet is None:
        _checked_loss(loss_factor)
        return bead_chain_cell(setup)
    return coupled_cell_parts(setup, magnet, loss_factor).cell(setup.Kt_S, setup.Kt_N, setup.Kt_T)


@dataclass(frozen=True, eq=False)
class CoupledCellParts:
    """What :func:`coupled_cell` builds from the bead, the bead–bead contact and the magnet, before the
    bead–magnet contact: :meth:`cell` adds that contact (a fit of the contact's shear builds the rest once)."""

    free: BlochCell  # the bead with no substrate spring
    base: BlochCell  # the bead on a rigid substrate (its DOF names, planes, pattern)
    magnet: ReducedMagnet
    loss_factor: float

    def cell(self, Kt_S: float, Kt_N: float, Kt_T: float) -> BlochCell:
        """The coupled cell with the bead–magnet contact stiffnesses K̃_S, K̃_N [N/m] and K̃_T [N·m/rad]."""
        free, base, magnet = self.free, self.base, self.magnet
        kt = np.array([Kt_S, Kt_N, Kt_S, Kt_T])
        with np.errstate(divide="ignore"):
            ks = np.where(kt > 0, 1.0 / (1.0 / np.where(kt > 0, kt, 1.0) + magnet.residual), 0.0)
        m = magnet.n_modes
        T = base.ground_map
        n = 6 + m
        K0 = np.zeros((n, n))
        # bead part without its rigid substrate spring, then the spring K_s to the modal interface motion
        K0[:6, :6] = free.K0 + T.T @ np.diag(ks) @ T
        Gm = magnet.gains.T  # (4, m)
        K0[:6, 6:] = -T.T @ np.diag(ks) @ Gm
        K0[6:, :6] = K0[:6, 6:].T
        K0[6:, 6:] = np.diag(magnet.omega**2) + Gm.T @ np.diag(ks) @ Gm
        mass = np.concatenate([base.mass, np.ones(m)])
        labels = base.dof_labels + tuple(f"magnet{j}:{p}_mode" for j, p in enumerate(magnet.planes))
        planes = base.dof_planes + tuple(magnet.planes)
        pattern = np.zeros((n, n), bool)
        pattern[:6, :6] = base.pattern
        for j, p in enumerate(magnet.planes):
            pattern[6 + j, 6 + j] = True
            for i, q in enumerate(base.dof_planes):
                if q == p:
                    pattern[i, 6 + j] = pattern[6 + j, i] = True
        S = np.zeros((n, n))
        S[6:, 6:] = np.diag(magnet.omega**2)
        return BlochCell(K0, _padded(free.K1, n), mass, base.lattice_constant, labels, pattern, base.omega_ref,
                         planes, _padded(free.K_next, n), _padded(free.K_prev, n), structural=S,
                         structural_loss=self.loss_factor)


def coupled_cell_parts(setup: ChainSetup, magnet: ReducedMagnet, loss_factor: float = 0.0) -> CoupledCellParts:
    """The parts of :func:`coupled_cell` that do not depend on ``setup``'s bead–magnet contact
    (``coupled_cell(setup, ...)`` is ``coupled_cell_parts(setup, ...).cell(setup.Kt_S, setup.Kt_N, setup.Kt_T)``)."""
    return CoupledCellParts(_bead_without_substrate(setup), bead_chain_cell(setup), magnet, _checked_loss(loss_factor))


def _checked_loss(loss_factor) -> float:
    if not (math.isfinite(loss_factor) and loss_factor >= 0):
        raise ValueError(f"magnet loss factor must be >= 0, got {loss_factor!r}")
    return float(loss_factor)


def magnet_participation(bands, n_bead_dofs: int = 6) -> np.ndarray:
    """Share of each band's kinetic energy in the magnet's modal DOFs, shape (nk, nb)."""
    return bands.polarisation[:, n_bead_dofs:, :].sum(axis=1)


def craig_bampton_cell(setup: ChainSetup, cb: CraigBampton) -> BlochCell:
    """Bloch cell of a bead on a Craig–Bampton magnet: bead (6) + magnet (4 + m) DOFs.

    The contact spring K̃ = diag(Kt_S, Kt_N, Kt_S, Kt_T) joins the bead's contact point
    to the interface averages q. The magnet block is taken to unit mass by the
    Cholesky factor of M_r (new coordinates p = L^T (q, eta)), as the Bloch solver
    wants a diagonal mass matrix. The mesh's tiny asymmetry couples the planes, so
    the cell is one block.
    """
    free = _bead_without_substrate(setup)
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
    K0[:6, :6] = free.K0 + T.T @ kt @ T
    K0[:6, 6:] = -T.T @ kt @ E
    K0[6:, :6] = K0[:6, 6:].T
    K0[6:, 6:] = Kp + E.T @ kt @ E
    K0 = 0.5 * (K0 + K0.T)
    mass = np.concatenate([free.mass, np.ones(nm)])
    labels = free.dof_labels + tuple(f"magnet:p{j}" for j in range(nm))
    planes = free.dof_planes + ("",) * nm
    return BlochCell(K0, _padded(free.K1, n), mass, free.lattice_constant, labels, np.ones((n, n), bool),
                     setup.omega0, planes, _padded(free.K_next, n), _padded(free.K_prev, n))
