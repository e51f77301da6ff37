"""Complex band structure k(omega): propagating and evanescent waves at real frequencies (route 2).

For any Bloch cell — the rigid-substrate bead chain, or a bead on a reduced
magnet — and, for a bead chain, any frequency-dependent substrate (a contact in
series with the magnet's dynamic compliance). DOFs that no inter-cell spring
touches (a reduced magnet's modal coordinates) are condensed out at each
frequency, so the quadratic eigenvalue problem has the size of the coupled DOFs
and a coupled cell gives exactly the roots of the chain on the magnet's dynamic
stiffness.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import ComputationError
from .cell import BlochCell, bead_chain_cell
from .contact import ChainSetup

__all__ = ["ComplexBands", "complex_bands", "as_cell", "cell_dofs", "check_frequencies"]


@dataclass(frozen=True, eq=False)
class ComplexBands:
    """Complex Bloch wavenumbers of a chain at real frequencies.

    Attributes
    ----------
    f_Hz : ndarray, shape (nf,)
    k : list of ndarray (complex)
        Per frequency, the finite roots k [rad/m], one per +/- pair: Re k folded into
        [0, pi/a], Im k >= 0 (the wave decaying along +x for exp(i(kx - omega t))).
        Propagating waves have Im k = 0 (to round-off); the attenuation per cell of an
        evanescent one is Im(k) a (nepers).
    lattice_constant : float

    Notes
    -----
    z = exp(i k a) solves det(K1^T + (K0 - omega^2 M) z + K1 z^2) = 0, a quadratic
    eigenvalue problem linearised as a 2n x 2n generalised problem. Roots come in
    pairs (z, 1/z); a singular K1 (no rolling stiffness between beads) adds roots at
    z = 0 and z = infinity, which are deflated (left out).
    """

    f_Hz: np.ndarray
    k: list
    lattice_constant: float

    def k_pi_over_a(self) -> list:
        """k in units of pi/a, per frequency."""
        return [kk * self.lattice_constant / math.pi for kk in self.k]

    def propagating(self, tol: float = 1e-7) -> list:
        """Real k (|Im k| a < tol) per frequency."""
        a = self.lattice_constant
        return [kk[np.abs(kk.imag) * a < tol].real for kk in self.k]


def as_cell(chain) -> BlochCell:
    """A :class:`BlochCell` as given, or the bead-chain cell of a :class:`ChainSetup`."""
    if isinstance(chain, BlochCell):
        return chain
    if isinstance(chain, ChainSetup):
        return bead_chain_cell(chain)
    raise TypeError(f"expected a BlochCell or a ChainSetup, got {type(chain).__name__}")


def cell_dofs(cell: BlochCell, planes=None) -> np.ndarray:
    """Sorted DOF indices of the cell's blocks named in ``planes`` (all DOFs for None)."""
    if planes is None:
        return np.arange(cell.ndof)
    blocks = dict(cell.blocks())
    unknown = [p for p in planes if p not in blocks]
    if unknown or not planes:
        raise ValueError(f"unknown plane(s) {unknown or planes!r}; this cell has {list(blocks)}")
    return np.sort(np.concatenate([blocks[p] for p in planes]))


def check_frequencies(f_Hz) -> np.ndarray:
    """Frequencies as a 1D float array; a ValueError unless all are finite and > 0 [Hz]."""
    f = np.atleast_1d(np.asarray(f_Hz, dtype=float))
    if f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise ValueError("frequencies must be a non-empty list of positive numbers [Hz]")
    return f


def complex_bands(chain, f_Hz, substrate=None, planes=None) -> ComplexBands:
    """All complex wavenumbers of a chain at each real frequency (route 2, k(omega)).

    Parameters
    ----------
    chain : BlochCell or ChainSetup
        Any Bloch cell (a ChainSetup stands for its rigid-substrate bead chain).
    f_Hz : array_like
        Frequencies [Hz] (> 0).
    substrate : callable, optional
        ``substrate(f_Hz) -> SubstrateStiffness``: the bead's substrate contact at f
        (e.g. a contact in series with a magnet's dynamic compliance), replacing the
        cell's own; only for cells with a substrate contact (bead chains).
    planes : list of str, optional
        Solve only these blocks (the planes decouple): 3 roots per plane of a bead chain.
    """
    cell = as_cell(chain)
    f = check_frequencies(f_Hz)
    dofs = cell_dofs(cell, planes)
    sel = np.ix_(dofs, dofs)
    K1 = cell.K1[sel]
    # DOFs no inter-cell spring touches are condensed out at each frequency
    coupled = np.flatnonzero(np.any(K1 != 0, axis=0) | np.any(K1 != 0, axis=1))
    inner = np.setdiff1d(np.arange(dofs.size), coupled)
    a = cell.lattice_constant
    s = 1.0 / np.sqrt(cell.mass[dofs])
    scale = s[:, None] * s[None, :] / cell.omega_ref**2  # nondimensional: sqrt(M) and omega_ref
    K1s = (K1 * scale)[np.ix_(coupled, coupled)]
    n = coupled.size
    K0_fixed = cell.K0[sel] if substrate is None else None
    out = []
    for fi in f:
        K0 = K0_fixed if substrate is None else cell.intra_stiffness(substrate(fi))[sel]
        D = K0 * scale - (2 * math.pi * fi / cell.omega_ref) ** 2 * np.eye(dofs.size)
        D = _condense(D, coupled, inner, fi)
        # [0 I; -K1^T -D] x = z [I 0; 0 K1] x,  x = [v; z v]
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-K1s.T, -D]])
        B = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), K1s]])
        z = sla.eig(A, B, right=False)
        finite = np.isfinite(z) & (np.abs(z) > 1e-10) & (np.abs(z) < 1e10)
        z = z[finite]
        k = -1j * np.log(z) / a
        # one of each (z, 1/z) pair: the decaying one (Im k > 0), or Re k >= 0 when propagating
        k = np.where(k.imag < 0, -k, k)
        re = np.mod(k.real, 2 * math.pi / a)
        re = np.where(re > math.pi / a, 2 * math.pi / a - re, re)
        k = re + 1j * np.abs(k.imag)
        out.append(_unique_pairs(k, a))
    return ComplexBands(f, out, a)


def _condense(D: np.ndarray, keep: np.ndarray, inner: np.ndarray, f_Hz: float) -> np.ndarray:
    """Dynamic stiffness on ``keep`` with ``inner`` eliminated: D_kk - D_ki D_ii^-1 D_ik."""
    if inner.size == 0:
        return D
    Dii = D[np.ix_(inner, inner)]
    try:
        X = np.linalg.solve(Dii, D[np.ix_(inner, keep)])
    except np.linalg.LinAlgError:
        raise ComputationError(f"{f_Hz:.6g} Hz is a resonance of the cell's inner DOFs: "
                               "the condensed dynamic stiffness is infinite") from None
    return D[np.ix_(keep, keep)] - D[np.ix_(keep, inner)] @ X


def _unique_pairs(k: np.ndarray, a: float) -> np.ndarray:
    """Drop the partner of each +/- pair (after folding both map to the same k)."""
    order = np.lexsort((k.imag, k.real))
    k = k[order]
    keep = []
    used = np.zeros(k.size, bool)
    for i in range(k.size):
        if used[i]:
            continue
        keep.append(k[i])
        d = np.abs(k - k[i]) * a
        d[used] = np.inf
        d[i] = np.inf
        j = int(np.argmin(d)) if k.size > 1 else i
        if j != i and d[j] < 1e-6:
            used[j] = True
        used[i] = True
    return np.array(keep)
