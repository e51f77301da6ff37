"""The batched band solver: omega(k) of a Bloch cell for many real k at once.

The solver works on the mass-weighted, nondimensional matrix
``A(k) = M^-1/2 K(k) M^-1/2 / omega_ref^2`` block by block: blocks are the
connected components of the contact geometry's coupling pattern (for a bead
chain: the sagittal and horizontal planes). When a block admits a diagonal
phase gauge that makes A(k) real for all k (true for mirror-symmetric chains),
it is solved as real symmetric -- by a batched Jacobi method up to
:data:`JACOBI_MAX_SIZE` DOFs (a bead's plane), by LAPACK's ``eigh`` above (a
bead with its magnet's modes) -- else by numpy's complex ``eigh``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from .._eigen import jacobi_eigh
from ..errors import UnstableCellError
from .cell import BlochCell

__all__ = ["Bands", "solve_bands", "solve_frequencies"]

_TWO_PI = 2.0 * math.pi

@dataclass(frozen=True)
class _Block:
    """One decoupled block, mass-weighted and nondimensional, with its real gauge if any."""

    name: str
    idx: np.ndarray
    A0: np.ndarray
    A1: np.ndarray
    parity: np.ndarray | None  # 0/1 per DOF: gauge diag(i**parity) makes A(k) real


def _prepare_blocks(cell: BlochCell) -> list[_Block]:
    w = 1.0 / np.sqrt(cell.mass)
    scale = 1.0 / cell.omega_ref**2
    A0 = (w[:, None] * cell.K0 * w[None, :]) * scale
    A1 = (w[:, None] * cell.K1 * w[None, :]) * scale
    out = []
    for name, idx in cell.blocks():
        a0 = A0[np.ix_(idx, idx)]
        a1 = A1[np.ix_(idx, idx)]
        out.append(_Block(name, idx, a0, a1, _real_gauge(a0, a1)))
    return out


def _real_gauge(a0: np.ndarray, a1: np.ndarray) -> np.ndarray | None:
    """Parities s (0/1) with diag(i^s)^H A(k) diag(i^s) real for all k, or None.

    A(k) = Sym(k) + i Anti(k) with Sym = a0 + (a1 + a1^T) cos ka and
    Anti = (a1 - a1^T) sin ka; symmetric couplings must join equal parities,
    antisymmetric ones opposite parities (a 2-colouring problem).
    """
    n = a0.shape[0]
    big = max(np.abs(a0).max(), np.abs(a1).max(), 1e-300)
    sym = (np.abs(a0) + np.abs(a1 + a1.T)) > 1e-14 * big
    anti = np.abs(a1 - a1.T) > 1e-14 * big
    if np.any(sym & anti):
        return None
    parity = -np.ones(n, dtype=int)
    for start in range(n):
        if parity[start] >= 0:
            continue
        parity[start] = 0
        stack = [start]
        while stack:
            i = stack.pop()
            for j in range(n):
                if i == j:
                    continue
                if sym[i, j] or anti[i, j]:
                    want = parity[i] if sym[i, j] else 1 - parity[i]
                    if parity[j] < 0:
                        parity[j] = want
                        stack.append(j)
                    elif parity[j] != want:
                        return None
    return parity


def _block_matrices(b: _Block, ka: np.ndarray, derivative: bool = True):
    """A(ka) and dA/d(ka) of one block, real in its gauge when it has one.

    A = A0 + S cos(ka) + i D sin(ka) with S = A1 + A1^T, D = A1 - A1^T, written as
    (A0 + S) - 2 S sin^2(ka/2) + i D sin(ka): A0 + S is the k = 0 matrix, whose
    acoustic entries cancel exactly, so small-k frequencies carry no cancellation.
    """
    ka = ka[:, None, None]
    S = b.A1 + b.A1.T
    D = b.A1 - b.A1.T
    h = np.sin(0.5 * ka) ** 2
    sn = np.sin(ka)
    c = np.cos(ka) if derivative else None
    if b.parity is not None:
        s = b.parity
        # cross-parity entries of the gauged matrix are -(s_l - s_j) D sin(ka)
        sign = -(s[None, :] - s[:, None]).astype(float)
        same = sign == 0
        S = np.where(same, S, 0.0)
        Dx = sign * D
        A = np.where(same, b.A0, 0.0) + S - 2.0 * S * h + Dx * sn
        return A, (-S * sn + Dx * c if derivative else None)
    A = (b.A0 + S) - 2.0 * S * h + 1j * D * sn
    return A, (-S * sn + 1j * D * c if derivative else None)


#: The largest real-gauged block solved by batched Jacobi (a bead's plane: 3 DOFs, where its relative accuracy
#: keeps the tiny rotational eigenvalues); larger ones, a bead with its magnet's modes, by LAPACK: Jacobi's
#: Python rotations grow as n^3 (a 10-DOF coupled block took 3 ms a call, 24 s of a study's joint test).
JACOBI_MAX_SIZE = 3


def _solve_block(b: _Block, k: np.ndarray, vectors: bool = True):
    """Eigenvalues lam (nk, n) of one block (units omega_ref^2), vectors and d lam / d(ka)."""
    A, dA = _block_matrices(b, k, derivative=vectors)
    if b.parity is not None and b.idx.size <= JACOBI_MAX_SIZE:
        lam, W = jacobi_eigh(A, vectors=vectors)
    elif vectors:
        lam, W = np.linalg.eigh(A)
    else:
        lam, W = np.linalg.eigvalsh(A), None
    scale = max(np.abs(b.A0).max() + 2 * np.abs(b.A1).max(), 1e-300)
    tol = 1e3 * np.finfo(float).eps * scale
    if np.any(lam < -tol):
        bad = lam.min()
        raise UnstableCellError(
            f"the cell is unstable in block {b.name!r}: omega^2 = {bad:.3e} omega_ref^2 < 0 "
            "(a negative stiffness?)"
        )
    lam = np.where(lam < 0, 0.0, lam)
    if not vectors:
        return lam, None, None
    dlam = (W.conj() * (dA @ W)).sum(axis=1).real
    # degenerate subspaces: diagonalise dA inside each (degenerate perturbation theory)
    gaps = np.diff(lam, axis=1)
    deg = gaps <= 1e-9 * np.maximum(np.abs(lam[:, 1:]), 1e-12 * scale)
    for ik in np.flatnonzero(deg.any(axis=1)):
        j = 0
        n = lam.shape[1]
        while j < n:
            e = j
            while e + 1 < n and deg[ik, e]:
                e += 1
            if e > j:
                Wg = W[ik, :, j:e + 1]
                P = Wg.conj().T @ dA[ik] @ Wg
                P = 0.5 * (P + P.conj().T)
                mu, U = np.linalg.eigh(P)
                W[ik, :, j:e + 1] = Wg @ U
                dlam[ik, j:e + 1] = mu.real
            j = e + 1
    return lam, W, dlam


def _connect(psi: np.ndarray) -> np.ndarray:
    """conn[i, j]: column at k_i of the band that is column j at k_0, by eigenvector overlap."""
    nk, _, n = psi.shape
    conn = np.empty((nk, n), dtype=int)
    conn[0] = np.arange(n)
    if nk == 1:
        return conn
    O = np.abs(np.einsum("kia,kib->kab", psi[:-1].conj(), psi[1:])) ** 2  # (nk-1, n, n)
    best = O.argmax(axis=2)
    for i in range(nk - 1):
        step = best[i]
        if len(set(step.tolist())) != n:
            _, step = optimize.linear_sum_assignment(-O[i])
        conn[i + 1] = step[conn[i]]
    return conn


@dataclass(frozen=True, eq=False)
class Bands:
    """Bloch bands of a cell on a set of real wavenumbers.

    Bands are grouped by decoupled block ("plane"): the columns of one plane are
    contiguous, in the order of ``plane_names``, and sorted by frequency within
    the plane at each k. ``plane[j]`` is the plane of band j.

    Attributes
    ----------
    k : ndarray, shape (nk,)
        Wavenumbers [rad/m].
    frequencies : ndarray, shape (nk, nb)
        Frequencies [Hz], ascending within each plane at each k.
    eigenvectors : ndarray, shape (nk, ndof, nb), complex
        Mass-normalised Bloch vectors v (v^H M v = 1) on the cell's DOFs.
    polarisation : ndarray, shape (nk, ndof, nb)
        Share of each DOF in the band's kinetic energy (sums to 1 over DOFs).
    plane : ndarray of int, shape (nb,)
        Index into ``plane_names`` of each band's plane.
    plane_names : tuple of str
    group_velocity : ndarray, shape (nk, nb)
        d omega / d k [m/s] by Hellmann–Feynman, degenerate subspaces diagonalised
        first; set to 0 where omega = 0.
    connection : ndarray of int, shape (nk, nb)
        ``frequencies[i, connection[i, j]]`` follows band j (labelled by its
        position at k[0]) continuously through crossings, by eigenvector overlap;
        it never leaves the band's plane.
    dof_labels : tuple of str
    lattice_constant : float
        a [m].

    Notes
    -----
    Time dependence exp(-i omega t), Bloch phase exp(i k n a). Bands are symmetric,
    omega(k) = omega(-k), so k in [0, pi/a] describes them all.
    """

    k: np.ndarray
    frequencies: np.ndarray
    eigenvectors: np.ndarray
    polarisation: np.ndarray
    plane: np.ndarray
    plane_names: tuple[str, ...]
    group_velocity: np.ndarray
    connection: np.ndarray
    dof_labels: tuple[str, ...]
    lattice_constant: float

    @property
    def k_pi_over_a(self) -> np.ndarray:
        """k in units of pi/a."""
        return self.k * self.lattice_constant / math.pi

    def plane_columns(self, name: str) -> np.ndarray:
        """Band (column) indices of one plane."""
        if name not in self.plane_names:
            raise ValueError(f"unknown plane {name!r}; this cell has {list(self.plane_names)}")
        return np.flatnonzero(self.plane == self.plane_names.index(name))

    def in_plane(self, name: str) -> "Bands":
        """The bands of one plane (e.g. ``"sagittal"``) alone."""
        cols = self.plane_columns(name)
        return Bands(
            k=self.k, frequencies=self.frequencies[:, cols],
            eigenvectors=self.eigenvectors[:, :, cols], polarisation=self.polarisation[:, :, cols],
            plane=self.plane[cols], plane_names=self.plane_names,
            group_velocity=self.group_velocity[:, cols],
            connection=self.connection[:, cols] - cols[0], dof_labels=self.dof_labels,
            lattice_constant=self.lattice_constant,
        )

    def sorted_frequencies(self) -> np.ndarray:
        """All frequencies [Hz] sorted at each k, regardless of plane."""
        return np.sort(self.frequencies, axis=1)

    def connected_frequencies(self) -> np.ndarray:
        """Frequencies [Hz] (nk, nb) with column j following band j continuously."""
        return np.take_along_axis(self.frequencies, self.connection, axis=1)

    def dominant_dof(self) -> np.ndarray:
        """Index of the DOF with the largest kinetic-energy share, shape (nk, nb)."""
        return self.polarisation.argmax(axis=1)


def _as_k(k) -> np.ndarray:
    k = np.atleast_1d(np.asarray(k, dtype=float))
    if k.ndim != 1 or k.size == 0:
        raise ValueError("k must be a non-empty 1D array of wavenumbers [rad/m]")
    if not np.all(np.isfinite(k)):
        raise ValueError("k must be finite")
    return k


def solve_bands(cell: BlochCell, k, *, connect: bool = True, planes=None) -> Bands:
    """Solve K(k) v = omega^2 M v for all k at once.

    Parameters
    ----------
    cell : BlochCell
    k : array_like, shape (nk,)
        Real wavenumbers [rad/m].
    connect : bool
        Track bands by eigenvector overlap (``Bands.connection``); k should then be
        ordered along a path. Without it ``connection`` is the sorted order.
    planes : list of str, optional
        Solve only these blocks (e.g. ``["sagittal"]``); the others are never solved.

    Returns
    -------
    Bands

    Raises
    ------
    ValueError
        If k is not finite.
    UnstableCellError
        If the cell is unstable (omega^2 < 0).

    Examples
    --------
    >>> from femgran.lattice import bead_chain_cell, paper_setup
    >>> cell = bead_chain_cell(paper_setup())
    >>> b = solve_bands(cell, [0.0])
    >>> round(float(b.in_plane("sagittal").frequencies[0, 0]))
    3882
    """
    k = _as_k(k)
    nk = k.size
    ka = k * cell.lattice_constant
    n = cell.ndof
    blocks = _prepare_blocks(cell)
    if planes is not None:
        names = [b.name for b in blocks]
        unknown = [p for p in planes if p not in names]
        if unknown or not planes:
            raise ValueError(f"unknown plane(s) {unknown or planes!r}; this cell has {names}")
        blocks = [b for b in blocks if b.name in planes]
    nbt = sum(b.idx.size for b in blocks)
    F = np.empty((nk, nbt))
    vg = np.empty((nk, nbt))
    psi = np.zeros((nk, n, nbt), dtype=complex)
    pol = np.zeros((nk, n, nbt))
    plane = np.empty(nbt, dtype=int)
    conn = np.empty((nk, nbt), dtype=int)
    off = 0
    for ib, b in enumerate(blocks):
        lam, W, dlam = _solve_block(b, ka)
        cols = slice(off, off + lam.shape[1])
        sq = np.sqrt(lam)
        F[:, cols] = (cell.omega_ref / _TWO_PI) * sq
        with np.errstate(divide="ignore", invalid="ignore"):
            vg[:, cols] = np.where(lam > 0, (0.5 * cell.omega_ref * cell.lattice_constant) * dlam / sq, 0.0)
        # back from the real gauge and the mass weighting, straight into the full arrays
        phase = (1j ** b.parity) if b.parity is not None else np.ones(b.idx.size)
        for r, i in enumerate(b.idx):
            pol[:, i, cols] = W[:, r, :].real ** 2 + W[:, r, :].imag ** 2
            psi[:, i, cols] = W[:, r, :] * (phase[r] / math.sqrt(cell.mass[i]))
        plane[cols] = ib
        conn[:, cols] = off + (_connect(W) if connect else np.arange(lam.shape[1])[None, :])
        off += lam.shape[1]
    return Bands(
        k=k, frequencies=F, eigenvectors=psi, polarisation=pol, plane=plane,
        plane_names=tuple(b.name for b in blocks), group_velocity=vg, connection=conn,
        dof_labels=cell.dof_labels, lattice_constant=cell.lattice_constant,
    )


def solve_frequencies(cell: BlochCell, k, planes=None) -> dict[str, np.ndarray]:
    """Frequencies only [Hz], per block: ``{name: (nk, n_block)}`` sorted per k (fast path).

    ``planes``: solve only these blocks.
    """
    k = _as_k(k)
    out = {}
    for b in _prepare_blocks(cell):
        if planes is not None and b.name not in planes:
            continue
        lam, _, _ = _solve_block(b, k * cell.lattice_constant, vectors=False)
        out[b.name] = cell.omega_ref * np.sqrt(lam) / _TWO_PI
    return out
