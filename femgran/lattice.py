"""Contact-spring lattices: Bloch cells, batched band solver, gaps, ZGV points.

Conventions
-----------
* Frame of the paper: x along the chain, y vertical (normal to the table), z
  transverse. A body has 6 DOF ``u_x, u_y, u_z, phi_x, phi_y, phi_z`` (m, rad).
* Bloch waves ``u_n = v exp(i (k n a - omega t))``; the cell's stiffness is
  ``K(k) = K0 + K1 exp(i k a) + K1^T exp(-i k a)`` (Hermitian), where K1 couples
  the DOFs of cell 0 (rows) to those of cell 1 (columns).
* A contact between body A (point r_A from its centre) and body B (point r_B)
  with unit normal n has relative displacement
  ``delta = (u_B + phi_B x r_B) - (u_A + phi_A x r_A)`` and energy
  ``1/2 K_N (delta.n)^2 + 1/2 K_S |delta - (delta.n) n|^2 + 1/2 K_T ((phi_B - phi_A).n)^2``.
  A contact with ``body_b=None`` ties body A to the fixed ground.

The solver works on the mass-weighted, nondimensional matrix
``A(k) = M^-1/2 K(k) M^-1/2 / omega_ref^2`` block by block: blocks are the
connected components of the contact geometry's coupling pattern (for a bead
chain: the sagittal and horizontal planes). When a block admits a diagonal
phase gauge that makes A(k) real for all k (true for mirror-symmetric chains),
it is solved as real symmetric by a batched Jacobi method, else by numpy's
complex ``eigh``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy import optimize
from scipy.sparse.csgraph import connected_components

from ._eigen import jacobi_eigh
from .contact import ChainSetup

__all__ = [
    "DOF_NAMES",
    "Body",
    "ContactSpring",
    "BlochCell",
    "Bands",
    "ZGVPoint",
    "Dispersion",
    "contact_stiffness_matrix",
    "assemble_cell",
    "bead_chain_cell",
    "solve_bands",
    "solve_frequencies",
    "band_gaps",
    "find_zgv",
    "analyse_dispersion",
    "lower_gap_edge_Hz",
    "fit_substrate_shear",
    "ComplexBands",
    "complex_bands",
    "substrate_stiffness_matrix",
]

DOF_NAMES = ("u_x", "u_y", "u_z", "phi_x", "phi_y", "phi_z")
# bead DOFs, and modal DOFs of a reduced magnet assigned to a plane (femgran.coupled)
_SAGITTAL = frozenset({"u_x", "u_y", "phi_z", "sagittal_mode"})
_HORIZONTAL = frozenset({"u_z", "phi_x", "phi_y", "horizontal_mode"})
_TWO_PI = 2.0 * math.pi


def _skew(r: np.ndarray) -> np.ndarray:
    """[r]x, the matrix of the cross product r x ."""
    x, y, z = r
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


@dataclass(frozen=True)
class Body:
    """A rigid body with 6 DOF.

    Attributes
    ----------
    name : str
        Label used in the DOF labels (``"bead0:u_x"``).
    mass : float
        Mass [kg].
    inertia : tuple of float
        Principal moments of inertia about x, y, z [kg m^2].
    """

    name: str
    mass: float
    inertia: tuple[float, float, float]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass) and self.mass > 0):
            raise ValueError(f"body {self.name!r}: mass must be > 0, got {self.mass!r}")
        if len(self.inertia) != 3 or not all(math.isfinite(i) and i > 0 for i in self.inertia):
            raise ValueError(f"body {self.name!r}: inertia must be 3 positive numbers, got {self.inertia!r}")


@dataclass(frozen=True)
class ContactSpring:
    """A linear contact between two bodies (or a body and the fixed ground).

    Attributes
    ----------
    body_a : int
        Index of body A in the cell.
    body_b : int or None
        Index of body B, or None for the fixed ground.
    r_a, r_b : tuple of float
        Contact point relative to the centres of A and B [m] (r_b unused for ground).
    normal : tuple of float
        Contact normal (normalised on use).
    K_N, K_S : float
        Normal and shear stiffness [N/m], >= 0.
    K_T : float
        Torsional stiffness about the normal [N·m/rad], >= 0.
    cell_offset : int
        Cell of body B relative to body A's (0 within the cell, 1 in the next cell).
    """

    body_a: int
    body_b: int | None
    r_a: tuple[float, float, float]
    r_b: tuple[float, float, float]
    normal: tuple[float, float, float]
    K_N: float
    K_S: float
    K_T: float
    cell_offset: int = 0

    def __post_init__(self) -> None:
        for name in ("K_N", "K_S", "K_T"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"contact {name} must be finite and >= 0, got {v!r}")
        if self.cell_offset not in (0, 1):
            raise ValueError(f"cell_offset must be 0 or 1 (nearest neighbours), got {self.cell_offset!r}")
        if self.body_b is None and self.cell_offset != 0:
            raise ValueError("a ground contact has no cell offset")
        if not np.linalg.norm(self.normal) > 0:
            raise ValueError("contact normal must be non-zero")


def contact_stiffness_matrix(r_a, r_b, normal, K_N, K_S, K_T) -> np.ndarray:
    """12×12 stiffness of one contact on the DOFs (body A's 6, body B's 6).

    Parameters
    ----------
    r_a, r_b : array_like, shape (3,)
        Contact point from the centres of A and B [m].
    normal : array_like, shape (3,)
        Contact normal.
    K_N, K_S, K_T : float
        Normal, shear [N/m] and torsional [N·m/rad] stiffness.

    Returns
    -------
    ndarray, shape (12, 12)
        Symmetric positive semi-definite; rows/cols ``[u_A, phi_A, u_B, phi_B]``.
    """
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    nn = np.outer(n, n)
    D = np.zeros((6, 6))
    D[:3, :3] = K_N * nn + K_S * (np.eye(3) - nn)
    D[3:, 3:] = K_T * nn
    eye = np.eye(3)
    # [delta; theta] = G [u_A, phi_A, u_B, phi_B];  phi x r = -[r]x phi
    G = np.zeros((6, 12))
    G[:3, 0:3] = -eye
    G[:3, 3:6] = _skew(np.asarray(r_a, dtype=float))
    G[:3, 6:9] = eye
    G[:3, 9:12] = -_skew(np.asarray(r_b, dtype=float))
    G[3:, 3:6] = -eye
    G[3:, 9:12] = eye
    return G.T @ D @ G


@dataclass(frozen=True, eq=False)
class BlochCell:
    """The periodic cell of a 1D lattice: K(k) = K0 + K1 e^{ika} + K1^T e^{-ika}, diagonal M.

    Attributes
    ----------
    K0, K1 : ndarray, shape (n, n)
        Real intra-cell (symmetric) and cell-0-to-cell-1 stiffness blocks (SI).
    mass : ndarray, shape (n,)
        Diagonal mass matrix (kg for translations, kg m^2 for rotations).
    lattice_constant : float
        a [m].
    dof_labels : tuple of str
        One label per DOF, ``"body:dof"``.
    pattern : ndarray of bool, shape (n, n)
        Structural coupling (from the contact geometry, independent of stiffness
        values); its connected components are the decoupled blocks.
    omega_ref : float
        Frequency scale [rad/s] used to nondimensionalise the eigenproblem.
    """

    K0: np.ndarray
    K1: np.ndarray
    mass: np.ndarray
    lattice_constant: float
    dof_labels: tuple[str, ...]
    pattern: np.ndarray
    omega_ref: float

    @property
    def ndof(self) -> int:
        return self.mass.size

    def stiffness(self, k) -> np.ndarray:
        """K(k) for an array of wavenumbers k [rad/m]: shape (nk, n, n), complex."""
        ph = np.exp(1j * np.asarray(k, dtype=float) * self.lattice_constant)[:, None, None]
        return self.K0 + self.K1 * ph + self.K1.T * ph.conj()

    def blocks(self) -> list[tuple[str, np.ndarray]]:
        """Decoupled DOF blocks as (name, dof indices).

        Connected components of ``pattern``; components made only of in-plane DOFs
        (u_x, u_y, phi_z) are merged into the ``sagittal`` block and those of
        out-of-plane DOFs (u_z, phi_x, phi_y) into ``horizontal``: the two planes of
        a chain with a mirror plane z = 0. Other components are ``block<i>``.
        """
        ncomp, label = connected_components(self.pattern, directed=False)
        groups: dict[str, list[int]] = {}
        for c in range(ncomp):
            idx = np.flatnonzero(label == c)
            kinds = {self.dof_labels[i].split(":")[-1] for i in idx}
            if kinds <= _SAGITTAL:
                name = "sagittal"
            elif kinds <= _HORIZONTAL:
                name = "horizontal"
            else:
                name = f"block{c}"
            groups.setdefault(name, []).extend(idx.tolist())
        order = {"sagittal": 0, "horizontal": 1}
        names = sorted(groups, key=lambda n: (order.get(n, 2), n))
        return [(n, np.array(sorted(groups[n]))) for n in names]


def assemble_cell(
    bodies: list[Body],
    springs: list[ContactSpring],
    lattice_constant: float,
    omega_ref: float | None = None,
) -> BlochCell:
    """Assemble the Bloch cell of a 1D lattice of rigid bodies joined by contact springs.

    Parameters
    ----------
    bodies : list of Body
        The bodies of one cell.
    springs : list of ContactSpring
        Contacts inside the cell (``cell_offset=0``), to the next cell
        (``cell_offset=1``), or to the ground (``body_b=None``).
    lattice_constant : float
        Cell length a [m].
    omega_ref : float, optional
        Frequency scale [rad/s]; defaults to sqrt of the largest diagonal of M^-1 K0.

    Returns
    -------
    BlochCell
    """
    if not (math.isfinite(lattice_constant) and lattice_constant > 0):
        raise ValueError(f"lattice constant must be > 0, got {lattice_constant!r}")
    nb = len(bodies)
    if nb == 0:
        raise ValueError("a cell needs at least one body")
    n = 6 * nb
    K0 = np.zeros((n, n))
    K1 = np.zeros((n, n))
    P0 = np.zeros((n, n))
    P1 = np.zeros((n, n))
    for s in springs:
        if not 0 <= s.body_a < nb or (s.body_b is not None and not 0 <= s.body_b < nb):
            raise ValueError(f"contact refers to a body outside the cell: {s}")
        Kc = contact_stiffness_matrix(s.r_a, s.r_b, s.normal, s.K_N, s.K_S, s.K_T)
        Pc = contact_stiffness_matrix(s.r_a, s.r_b, s.normal, 1.0, 1.0, 1.0)
        ia = slice(6 * s.body_a, 6 * s.body_a + 6)
        if s.body_b is None:
            K0[ia, ia] += Kc[:6, :6]
            P0[ia, ia] += np.abs(Pc[:6, :6])
            continue
        ib = slice(6 * s.body_b, 6 * s.body_b + 6)
        K0[ia, ia] += Kc[:6, :6]
        K0[ib, ib] += Kc[6:, 6:]
        P0[ia, ia] += np.abs(Pc[:6, :6])
        P0[ib, ib] += np.abs(Pc[6:, 6:])
        if s.cell_offset == 0:
            K0[ia, ib] += Kc[:6, 6:]
            K0[ib, ia] += Kc[6:, :6]
            P0[ia, ib] += np.abs(Pc[:6, 6:])
            P0[ib, ia] += np.abs(Pc[6:, :6])
        else:
            K1[ia, ib] += Kc[:6, 6:]
            P1[ia, ib] += np.abs(Pc[:6, 6:])
    mass = np.concatenate([[b.mass] * 3 + list(b.inertia) for b in bodies])
    labels = tuple(f"{b.name}:{d}" for b in bodies for d in DOF_NAMES)
    pattern = (P0 + P1 + P1.T) > 0
    if omega_ref is None:
        d = np.diag(K0) / mass
        omega_ref = math.sqrt(d.max()) if d.max() > 0 else 1.0
    return BlochCell(K0, K1, mass, float(lattice_constant), labels, pattern, float(omega_ref))


def bead_chain_cell(setup: ChainSetup) -> BlochCell:
    """Bloch cell of the paper's chain: one bead, bead–bead contacts at ±R x, substrate at −R y.

    The result is assembled from :class:`ContactSpring` objects, not typed from the
    paper's matrices; the tests compare it with the paper's D^s and D^H.
    """
    R = setup.radius
    bead = Body("bead", setup.mass, (setup.inertia,) * 3)
    springs = [
        ContactSpring(0, 0, (R, 0.0, 0.0), (-R, 0.0, 0.0), (1.0, 0.0, 0.0),
                      setup.K_N, setup.K_S, setup.K_T, cell_offset=1),
        ContactSpring(0, None, (0.0, -R, 0.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                      setup.Kt_N, setup.Kt_S, setup.Kt_T),
    ]
    return assemble_cell([bead], springs, setup.lattice_constant, omega_ref=setup.omega0)


# ----------------------------------------------------------------------------- solver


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


def _solve_block(b: _Block, k: np.ndarray, vectors: bool = True):
    """Eigenvalues lam (nk, n) of one block (units omega_ref^2), vectors and d lam / d(ka)."""
    A, dA = _block_matrices(b, k, derivative=vectors)
    if b.parity is not None:
        lam, W = jacobi_eigh(A, vectors=vectors)
    elif vectors:
        lam, W = np.linalg.eigh(A)
    else:
        lam, W = np.linalg.eigvalsh(A), None
    scale = max(np.abs(b.A0).max() + 2 * np.abs(b.A1).max(), 1e-300)
    tol = 1e3 * np.finfo(float).eps * scale
    if np.any(lam < -tol):
        bad = lam.min()
        raise ValueError(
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
        If k is not finite, or the cell is unstable (omega^2 < 0).

    Examples
    --------
    >>> from femgran.contact import paper_setup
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


# ----------------------------------------------------------------------------- analysis


@dataclass(frozen=True)
class ZGVPoint:
    """A zero-group-velocity point: interior extremum of a band.

    Attributes
    ----------
    plane : str
    band : int
        0-based index of the band within its plane, sorted by frequency.
    k : float
        Wavenumber [rad/m].
    k_pi_over_a : float
    f_Hz : float
    """

    plane: str
    band: int
    k: float
    k_pi_over_a: float
    f_Hz: float


def _block_by_name(cell: BlochCell, plane: str) -> _Block:
    for b in _prepare_blocks(cell):
        if b.name == plane:
            return b
    raise ValueError(f"unknown plane {plane!r}; this cell has {[n for n, _ in cell.blocks()]}")


def find_zgv(cell: BlochCell, plane: str, nk: int = 201) -> list[ZGVPoint]:
    """Zero-group-velocity points of one plane, by root finding on d omega / d k.

    Sign changes of the Hellmann–Feynman group velocity of each band (sorted
    within the plane) on a grid of ``nk`` points over (0, pi/a) are refined with
    Brent's method. A sign change where the velocity jumps instead of passing
    through zero (a band crossing, where the sorted bands swap) is rejected.
    """
    b = _block_by_name(cell, plane)
    a = cell.lattice_constant
    ka = np.linspace(0.0, math.pi, nk)[1:-1]
    lam, _, dlam = _solve_block(b, ka)
    out = []

    def vel(x, band):
        l, _, d = _solve_block(b, np.array([x]))
        return d[0, band]

    for band in range(lam.shape[1]):
        v = dlam[:, band]
        vmax = np.abs(v).max()
        if vmax == 0:
            continue
        sgn = np.sign(v)
        for i in np.flatnonzero(sgn[:-1] * sgn[1:] < 0):
            root = optimize.brentq(vel, ka[i], ka[i + 1], args=(band,), xtol=1e-13, rtol=1e-13)
            if abs(vel(root, band)) > 1e-6 * vmax:
                continue  # velocity jumps: a crossing of sorted bands, not an extremum
            l, _, _ = _solve_block(b, np.array([root]), vectors=False)
            f = cell.omega_ref * math.sqrt(l[0, band]) / _TWO_PI
            out.append(ZGVPoint(plane, band, root / a, root / math.pi, f))
    return out


def _merge_intervals(iv: list[tuple[float, float]]) -> list[tuple[float, float]]:
    iv = sorted(iv)
    out = [list(iv[0])]
    for lo, hi in iv[1:]:
        if lo <= out[-1][1]:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [tuple(x) for x in out]


def _band_ranges(f: np.ndarray, zgv: list[ZGVPoint]) -> list[tuple[float, float]]:
    """(min, max) of each band from its grid frequencies f (nk, nb) and its refined ZGV extrema."""
    ranges = []
    for band in range(f.shape[1]):
        vals = list(f[:, band]) + [z.f_Hz for z in zgv if z.band == band]
        ranges.append((min(vals), max(vals)))
    return ranges


def _gaps_from_ranges(ranges: list[tuple[float, float]]) -> list[tuple[float, float]]:
    merged = _merge_intervals(ranges)
    gaps = []
    # a band starting at the square root of round-off in omega^2 (~1e-8 of the top) is no gap
    if merged[0][0] > 1e-6 * merged[-1][1]:
        gaps.append((0.0, merged[0][0]))
    for (_, hi), (lo, _) in zip(merged[:-1], merged[1:]):
        gaps.append((hi, lo))
    return gaps


def band_gaps(cell: BlochCell, plane: str | None = None, nk: int = 201) -> list[tuple[float, float]]:
    """Frequency intervals [Hz] with no propagating wave in a plane (or in all, ``plane=None``).

    Band extremes come from k = 0, k = pi/a, the grid and the refined ZGV points
    (interior extrema), so gap edges at a ZGV are located to root-finding accuracy.
    A gap starting at 0 Hz is included.
    """
    planes = [plane] if plane is not None else [n for n, _ in cell.blocks()]
    ranges = []
    for p in planes:
        zgv = find_zgv(cell, p, nk)  # also rejects an unknown plane
        f = solve_frequencies(cell, np.linspace(0.0, math.pi / cell.lattice_constant, nk))[p]
        ranges += _band_ranges(f, zgv)
    return _gaps_from_ranges(ranges)


@dataclass(frozen=True, eq=False)
class Dispersion:
    """Bands on k in [0, pi/a] with their gaps and ZGV points.

    Attributes
    ----------
    bands : Bands
    gaps : dict of str to list of (float, float)
        Band gaps [Hz] per plane.
    gaps_overall : list of (float, float)
        Frequencies [Hz] where no plane propagates.
    zgv : dict of str to list of ZGVPoint
    """

    bands: Bands
    gaps: dict
    gaps_overall: list
    zgv: dict


def analyse_dispersion(cell: BlochCell, nk: int = 201, planes: list[str] | None = None) -> Dispersion:
    """Bands on ``nk`` points over [0, pi/a], with gaps and ZGV points per plane.

    Parameters
    ----------
    cell : BlochCell
    nk : int
        Number of k-points (>= 3).
    planes : list of str, optional
        Solve only these planes (all by default); the others are never solved.
    """
    if nk < 3:
        raise ValueError(f"nk must be >= 3, got {nk}")
    k = np.linspace(0.0, math.pi / cell.lattice_constant, nk)
    bands = solve_bands(cell, k, planes=planes)
    names = list(bands.plane_names)
    zgv, gaps, ranges = {}, {}, []
    for p in names:
        zgv[p] = find_zgv(cell, p, nk)
        r = _band_ranges(bands.in_plane(p).frequencies, zgv[p])  # the grid already solved
        gaps[p] = _gaps_from_ranges(r)
        ranges += r
    return Dispersion(bands=bands, gaps=gaps, gaps_overall=_gaps_from_ranges(ranges), zgv=zgv)


def lower_gap_edge_Hz(setup: ChainSetup, nk: int = 129) -> float:
    """Upper edge [Hz] of the sagittal gap that starts at 0 Hz (the lowest sagittal frequency).

    The minimum of the lowest sagittal band over k in [0, pi/a]: the grid minimum,
    refined by bounded minimisation when it lies inside the zone. 0 when K̃_S = 0.
    """
    b = _block_by_name(bead_chain_cell(setup), "sagittal")
    ka = np.linspace(0.0, math.pi, nk)
    lam, _, _ = _solve_block(b, ka, vectors=False)
    i = int(lam[:, 0].argmin())
    lmin = lam[i, 0]
    if 0 < i < nk - 1:
        res = optimize.minimize_scalar(
            lambda x: _solve_block(b, np.array([x]), vectors=False)[0][0, 0],
            bounds=(ka[i - 1], ka[i + 1]), method="bounded", options={"xatol": 1e-12},
        )
        lmin = min(lmin, res.fun)
    return setup.omega0 * math.sqrt(max(lmin, 0.0)) / _TWO_PI


def fit_substrate_shear(gap_edge_Hz: float, setup: ChainSetup | None = None) -> float:
    """The bead–substrate shear stiffness K̃_S [N/m] whose lower sagittal gap edge is ``gap_edge_Hz``.

    Root finding (Brent, on log K̃_S) of ``lower_gap_edge_Hz(setup with K̃_S) - gap_edge_Hz``.

    Parameters
    ----------
    gap_edge_Hz : float
        Measured upper edge of the gap that starts at 0 Hz [Hz], > 0.
    setup : ChainSetup, optional
        All other stiffnesses (default: the paper's chain); its K̃_S is ignored.

    Raises
    ------
    ValueError
        If no K̃_S in [1e-8, 1e8] K_S gives that edge (the edge saturates as K̃_S grows).

    Examples
    --------
    >>> round(fit_substrate_shear(1870.0) / 1e6, 2)
    2.36
    """
    from .contact import paper_setup

    target = float(gap_edge_Hz)
    if not (math.isfinite(target) and target > 0):
        raise ValueError(f"gap edge must be a positive frequency in Hz, got {gap_edge_Hz!r}")
    setup = setup if setup is not None else paper_setup()

    def g(log_eta2):
        return lower_gap_edge_Hz(setup.with_eta2(math.exp(log_eta2))) - target

    lo, hi = math.log(1e-8), math.log(1e8)
    g_hi = g(hi)
    if g_hi < 0:
        raise ValueError(
            f"gap edge {target:.6g} Hz cannot be reached: the lower sagittal gap edge "
            f"saturates at {g_hi + target:.6g} Hz as the substrate shear stiffness grows"
        )
    if g(lo) > 0:
        raise ValueError(f"gap edge {target:.6g} Hz is below what any K̃_S >= 1e-8 K_S gives")
    x = optimize.brentq(g, lo, hi, xtol=1e-14, rtol=1e-13)
    return math.exp(x) * setup.K_S


# ----------------------------------------------------------------------------- complex bands k(omega)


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


def substrate_stiffness_matrix(setup: ChainSetup, *stiffness) -> np.ndarray:
    """6x6 stiffness of the bead–substrate contact at -R y (any sign: dynamic K_eff may be negative).

    ``stiffness``: none (the setup's), ``(Kt_S, Kt_N, Kt_T)``, or ``(Kt_Sx, Kt_N, Kt_Sz, Kt_T)``
    with different shear stiffnesses along x and z.
    """
    if not stiffness:
        stiffness = (setup.Kt_S, setup.Kt_N, setup.Kt_T)
    if len(stiffness) == 3:
        kx, kn, kt = stiffness
        kz = kx
    elif len(stiffness) == 4:
        kx, kn, kz, kt = stiffness
    else:
        raise ValueError("substrate stiffness: give (Kt_S, Kt_N, Kt_T) or (Kt_Sx, Kt_N, Kt_Sz, Kt_T)")
    T = contact_point_map(setup.radius)
    return T.T @ np.diag([kx, kn, kz, kt]) @ T


def contact_point_map(R: float) -> np.ndarray:
    """T (4 x 6): bead DOFs -> motion of its contact point at -R y, (u_x + R phi_z, u_y, u_z - R phi_x, phi_y).

    The substrate contact of DESIGN §2 is T^T diag(Kt_S, Kt_N, Kt_S, Kt_T) T (tested against
    the general contact assembly).
    """
    T = np.zeros((4, 6))
    T[0, 0], T[0, 5] = 1.0, R
    T[1, 1] = 1.0
    T[2, 2], T[2, 3] = 1.0, -R
    T[3, 4] = 1.0
    return T


#: Bead DOF indices (u_x, u_y, u_z, phi_x, phi_y, phi_z) of each plane.
PLANE_DOFS = {"sagittal": (0, 1, 5), "horizontal": (2, 3, 4)}


def plane_dofs(planes=None) -> np.ndarray:
    """Sorted bead DOF indices of ``planes`` (all six for None)."""
    if planes is None:
        return np.arange(6)
    bad = [p for p in planes if p not in PLANE_DOFS]
    if bad or not planes:
        raise ValueError(f"planes must be a non-empty list of 'sagittal'/'horizontal', got {planes!r}")
    return np.array(sorted({i for p in planes for i in PLANE_DOFS[p]}))


def complex_bands(setup: ChainSetup, f_Hz, substrate=None, planes=None) -> ComplexBands:
    """All complex wavenumbers of the bead chain at each real frequency (route 2, k(omega)).

    Parameters
    ----------
    setup : ChainSetup
        Bead chain; its substrate stiffnesses are used unless ``substrate`` is given.
    f_Hz : array_like
        Frequencies [Hz] (> 0).
    substrate : callable, optional
        ``substrate(f_Hz) -> (Kt_S, Kt_N, Kt_T)``: frequency-dependent substrate
        stiffnesses (e.g. a contact in series with the magnet's dynamic compliance).
    planes : list of str, optional
        Solve only these planes (the planes decouple): 3 roots per plane instead of 6.
    """
    f = np.atleast_1d(np.asarray(f_Hz, dtype=float))
    if f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise ValueError("frequencies must be a non-empty list of positive numbers [Hz]")
    dofs = plane_dofs(planes)
    sel = np.ix_(dofs, dofs)
    cell = bead_chain_cell(setup.with_substrate(Kt_S=0.0, Kt_N=0.0, Kt_T=0.0))
    K0b, K1, mass = cell.K0[sel], cell.K1[sel], cell.mass[dofs]
    n = K1.shape[0]
    a = cell.lattice_constant
    # nondimensionalise: DOF scaling by sqrt(M) and omega0
    s = 1.0 / np.sqrt(mass)
    scale = s[:, None] * s[None, :] / setup.omega0**2
    K1s = K1 * scale
    out = []
    for fi in f:
        sub = (substrate_stiffness_matrix(setup) if substrate is None else
               substrate_stiffness_matrix(setup, *substrate(fi)))[sel]
        D = (K0b + sub) * scale - (2 * math.pi * fi / setup.omega0) ** 2 * np.eye(n)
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
