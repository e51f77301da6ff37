"""Bloch cells of 1D lattices of rigid bodies joined by contact springs.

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

A :class:`BlochCell` also keeps what a finite chain and a frequency-dependent
substrate need (the diagonal share of the springs to the neighbouring cells, the
map of the bead's substrate contact), so the complex-band and finite-chain
solvers work on any cell — the rigid-substrate bead chain or a bead on a
reduced magnet (:mod:`femgran.coupling.cells`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.sparse.csgraph import connected_components

from .contact import ChainSetup

__all__ = [
    "DOF_NAMES", "PLANES", "PLANE_DOFS", "Body", "ContactSpring", "BlochCell", "SubstrateStiffness",
    "contact_stiffness_matrix", "assemble_cell", "bead_chain_cell", "contact_point_map",
    "substrate_stiffness_matrix", "plane_dofs", "plane_of_dof",
]

DOF_NAMES = ("u_x", "u_y", "u_z", "phi_x", "phi_y", "phi_z")
#: The two planes of a chain with a mirror plane z = 0.
PLANES = ("sagittal", "horizontal")
#: Bead DOF indices (u_x, u_y, u_z, phi_x, phi_y, phi_z) of each plane.
PLANE_DOFS = {"sagittal": (0, 1, 5), "horizontal": (2, 3, 4)}


def plane_of_dof(name: str) -> str:
    """The plane (``sagittal``/``horizontal``) of a rigid-body DOF name such as ``"u_x"``."""
    i = DOF_NAMES.index(name)
    return "sagittal" if i in PLANE_DOFS["sagittal"] else "horizontal"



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
class SubstrateStiffness:
    """Stiffness of a bead's substrate contact on its contact point's motion (SI).

    Attributes
    ----------
    matrix : ndarray, shape (4, 4)
        Symmetric stiffness on (u_x, u_y, u_z, theta_y) of the contact point at -R y
        (the rows of :func:`contact_point_map`): N/m for translations, N m/rad for the
        twist. Any sign is allowed: a contact in series with a magnet's dynamic
        compliance is negative above the magnet's resonances; complex (a damped magnet)
        for finite-chain spectra.
    """

    matrix: np.ndarray

    def __post_init__(self) -> None:
        m = np.asarray(self.matrix)
        m = m.astype(complex) if np.iscomplexobj(m) else m.astype(float)
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise ValueError(f"a substrate stiffness is a finite 4 x 4 matrix, got shape {m.shape}")
        object.__setattr__(self, "matrix", m)

    @classmethod
    def diagonal(cls, shear_x: float, normal: float, shear_z: float, twist: float) -> "SubstrateStiffness":
        """Independent springs along x, y, z and in twist."""
        return cls(np.diag(np.array([shear_x, normal, shear_z, twist])))

    @classmethod
    def isotropic(cls, shear: float, normal: float, twist: float) -> "SubstrateStiffness":
        """The same shear stiffness along x and z (an axisymmetric contact)."""
        return cls.diagonal(shear, normal, shear, twist)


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
        One label per DOF, ``"body:dof"`` (for display only).
    pattern : ndarray of bool, shape (n, n)
        Structural coupling (from the contact geometry, independent of stiffness
        values); its connected components are the decoupled blocks.
    omega_ref : float
        Frequency scale [rad/s] used to nondimensionalise the eigenproblem.
    dof_planes : tuple of str
        Plane of each DOF (``sagittal``, ``horizontal`` or ``""`` for none): blocks made
        of one plane's DOFs are named after it.
    K_next, K_prev : ndarray, shape (n, n), optional
        The part of K0 owed to the springs to the next and from the previous cell
        (their diagonal blocks): a finite chain's end cells lack them.
    ground_map : ndarray, shape (4, n), optional
        Cell DOFs -> motion (u_x, u_y, u_z, theta_y) of the bead's substrate contact,
        where a frequency-dependent substrate acts; ``ground`` is the stiffness of that
        contact already in K0.
    ground : SubstrateStiffness, optional
    structural : ndarray, shape (n, n), optional
        The part of K0 that is the bodies' own elasticity (a reduced magnet's modal
        stiffness), not contact springs; a finite chain damps it with
        ``structural_loss`` instead of the springs' loss factor.
    structural_loss : float
        Hysteretic loss factor of ``structural`` (>= 0).
    """

    K0: np.ndarray
    K1: np.ndarray
    mass: np.ndarray
    lattice_constant: float
    dof_labels: tuple[str, ...]
    pattern: np.ndarray
    omega_ref: float
    dof_planes: tuple[str, ...] = ()
    K_next: np.ndarray | None = field(default=None, repr=False)
    K_prev: np.ndarray | None = field(default=None, repr=False)
    ground_map: np.ndarray | None = field(default=None, repr=False)
    ground: SubstrateStiffness | None = None
    structural: np.ndarray | None = field(default=None, repr=False)
    structural_loss: float = 0.0

    @property
    def ndof(self) -> int:
        """Degrees of freedom of the cell (the size of its mass diagonal)."""
        return self.mass.size

    def stiffness(self, k) -> np.ndarray:
        """K(k) for an array of wavenumbers k [rad/m]: shape (nk, n, n), complex."""
        ph = np.exp(1j * np.asarray(k, dtype=float) * self.lattice_constant)[:, None, None]
        return self.K0 + self.K1 * ph + self.K1.T * ph.conj()

    def intra_stiffness(self, substrate: SubstrateStiffness | None = None) -> np.ndarray:
        """K0, with the bead's substrate contact replaced by ``substrate`` (None: as built).

        Raises
        ------
        ValueError
            If a substrate is given for a cell without a substrate contact.
        """
        if substrate is None:
            return self.K0
        if self.ground_map is None or self.ground is None:
            raise ValueError("this cell has no substrate contact to replace (it is not a bead chain cell)")
        T = self.ground_map
        return self.K0 + T.T @ (substrate.matrix - self.ground.matrix) @ T

    def blocks(self) -> list[tuple[str, np.ndarray]]:
        """Decoupled DOF blocks as (name, dof indices).

        Connected components of ``pattern``; components made only of sagittal DOFs
        are merged into the ``sagittal`` block and those of horizontal DOFs into
        ``horizontal`` (``dof_planes``). Other components are ``block<i>``.
        """
        # a study builds thousands of cells of a few patterns: the components are computed once per pattern
        p = np.ascontiguousarray(self.pattern, dtype=bool)
        return list(_pattern_blocks(p.shape[0], p.tobytes(), tuple(self.dof_planes or ("",) * self.ndof)))


@functools.lru_cache(maxsize=256)
def _pattern_blocks(n: int, pattern: bytes, planes: tuple) -> tuple:
    """:meth:`BlochCell.blocks` of an (n, n) boolean pattern given as bytes (read-only index arrays)."""
    ncomp, label = connected_components(np.frombuffer(pattern, dtype=bool).reshape(n, n), directed=False)
    groups: dict[str, list[int]] = {}
    for c in range(ncomp):
        idx = np.flatnonzero(label == c)
        kinds = {planes[i] for i in idx}
        name = kinds.pop() if len(kinds) == 1 and "" not in kinds else f"block{c}"
        groups.setdefault(name, []).extend(idx.tolist())
    order = {"sagittal": 0, "horizontal": 1}
    out = []
    for name in sorted(groups, key=lambda g: (order.get(g, 2), g)):
        idx = np.array(sorted(groups[name]))
        idx.setflags(write=False)
        out.append((name, idx))
    return tuple(out)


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
    K0, K1, K_next, K_prev = (np.zeros((n, n)) for _ in range(4))
    P0 = np.zeros((n, n))
    P1 = np.zeros((n, n))
    for s in springs:
        if not 0 <= s.body_a < nb or (s.body_b is not None and not 0 <= s.body_b < nb):
            raise ValueError(f"contact refers to a body outside the cell: {s}")
        Kc = contact_stiffness_matrix(s.r_a, s.r_b, s.normal, s.K_N, s.K_S, s.K_T)
        Pc = np.abs(contact_stiffness_matrix(s.r_a, s.r_b, s.normal, 1.0, 1.0, 1.0))
        ia = slice(6 * s.body_a, 6 * s.body_a + 6)
        K0[ia, ia] += Kc[:6, :6]
        P0[ia, ia] += Pc[:6, :6]
        if s.body_b is None:
            continue
        ib = slice(6 * s.body_b, 6 * s.body_b + 6)
        K0[ib, ib] += Kc[6:, 6:]
        P0[ib, ib] += Pc[6:, 6:]
        if s.cell_offset == 0:
            K0[ia, ib] += Kc[:6, 6:]
            K0[ib, ia] += Kc[6:, :6]
            P0[ia, ib] += Pc[:6, 6:]
            P0[ib, ia] += Pc[6:, :6]
        else:
            K1[ia, ib] += Kc[:6, 6:]
            P1[ia, ib] += Pc[:6, 6:]
            K_next[ia, ia] += Kc[:6, :6]
            K_prev[ib, ib] += Kc[6:, 6:]
    mass = np.concatenate([[b.mass] * 3 + list(b.inertia) for b in bodies])
    labels = tuple(f"{b.name}:{d}" for b in bodies for d in DOF_NAMES)
    planes = tuple(plane_of_dof(d) for _ in bodies for d in DOF_NAMES)
    pattern = (P0 + P1 + P1.T) > 0
    if omega_ref is None:
        d = np.diag(K0) / mass
        omega_ref = math.sqrt(d.max()) if d.max() > 0 else 1.0
    return BlochCell(K0, K1, mass, float(lattice_constant), labels, pattern, float(omega_ref), planes,
                     K_next, K_prev)


def bead_chain_cell(setup: ChainSetup, substrate: SubstrateStiffness | None = None) -> BlochCell:
    """Bloch cell of the paper's chain: one bead, bead–bead contacts at ±R x, substrate at −R y.

    The result is assembled from :class:`ContactSpring` objects, not typed from the
    paper's matrices; the tests compare it with the paper's D^s and D^H.
    ``substrate``: the substrate contact's stiffnesses (default: the setup's K̃_S,
    K̃_N, K̃_T); it is recorded in ``ground``/``ground_map`` so that a
    frequency-dependent substrate can replace it.
    """
    R = setup.radius
    bead = Body("bead", setup.mass, (setup.inertia,) * 3)
    springs = [
        ContactSpring(0, 0, (R, 0.0, 0.0), (-R, 0.0, 0.0), (1.0, 0.0, 0.0),
                      setup.K_N, setup.K_S, setup.K_T, cell_offset=1),
        ContactSpring(0, None, (0.0, -R, 0.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                      setup.Kt_N, setup.Kt_S, setup.Kt_T),
    ]
    cell = assemble_cell([bead], springs, setup.lattice_constant, omega_ref=setup.omega0)
    ground = SubstrateStiffness.isotropic(setup.Kt_S, setup.Kt_N, setup.Kt_T)
    cell = replace(cell, ground_map=contact_point_map(R), ground=ground)
    if substrate is not None:
        cell = replace(cell, K0=cell.intra_stiffness(substrate), ground=substrate)
    return cell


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


def substrate_stiffness_matrix(R: float, substrate: SubstrateStiffness) -> np.ndarray:
    """6x6 stiffness of the bead–substrate contact at -R y (any sign: dynamic K_eff may be negative)."""
    T = contact_point_map(R)
    return T.T @ substrate.matrix @ T


def plane_dofs(planes=None) -> np.ndarray:
    """Sorted bead DOF indices of ``planes`` (all six for None)."""
    if planes is None:
        return np.arange(6)
    bad = [p for p in planes if p not in PLANE_DOFS]
    if bad or not planes:
        raise ValueError(f"planes must be a non-empty list of 'sagittal'/'horizontal', got {planes!r}")
    return np.array(sorted({i for p in planes for i in PLANE_DOFS[p]}))
