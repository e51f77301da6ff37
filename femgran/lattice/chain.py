"""Finite chains: N cells (beads on their substrates), driven at the first bead, response of the last.

The paper's "linear spectrum": a harmonic force on bead 1 along x, y or z and the
velocity amplitude of bead N along each axis, from 100 Hz to 15 kHz. Dynamic
stiffness K (1 + i eta) - omega^2 M (hysteretic loss factor eta) solved exactly:
for a frequency-independent stiffness of up to ``_MODAL_MAX_N`` unknowns by one
eigendecomposition that serves every frequency, otherwise by block elimination at
every frequency. Planes that decouple are solved apart. The chain is N copies of any Bloch cell (its first body is the
bead that is driven and observed): the rigid-substrate bead chain, or beads on
reduced magnets; for a bead chain the substrate may depend on frequency (a contact
in series with the magnet's dynamic compliance). The end cells lack the springs
to their missing neighbours (``BlochCell.K_next``/``K_prev``): free ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._parallel import one_blas_thread
from .cell import DOF_NAMES, BlochCell
from .complex import as_cell, cell_dofs, check_frequencies

__all__ = ["ChainSpectrum", "ChainResponse", "finite_chain_spectrum", "chain_response", "chain_stiffness", "AXES",
           "DRIVE_KINDS"]

AXES = ("x", "y", "z")
#: How bead 1 is driven (:func:`finite_chain_spectrum`).
DRIVE_KINDS = ("force", "displacement", "transducer-bead")


@dataclass(frozen=True, eq=False)
class ChainSpectrum:
    """Velocity amplitude of the last bead against frequency.

    Attributes
    ----------
    f_Hz : ndarray, shape (nf,)
    velocity : dict of str to ndarray
        |v| of bead N along x, y, z [m/s per N of drive force, or m/s per m of
        prescribed displacement for ``drive_kind="displacement"``].
    n_beads : int
    drive : str
    loss_factor : float
    drive_kind : str
        ``force`` (a harmonic force on bead 1), ``displacement`` (bead 1's motion along
        the drive axis prescribed, as by a transducer; its other DOFs free) or
        ``transducer-bead`` (a bead glued to the transducer, moving along the drive axis
        only, touches bead 1 through a bead-bead contact: the paper's set-up).
    """

    f_Hz: np.ndarray
    velocity: dict
    n_beads: int
    drive: str
    loss_factor: float
    drive_kind: str = "force"


def chain_stiffness(cell: BlochCell, n: int, dofs: np.ndarray | None = None) -> np.ndarray:
    """Stiffness of a free N-cell chain on the cells' ``dofs`` (default all), without the cells' K0.

    K1 couples cell i to i + 1; the first cell lacks the springs from a previous
    cell and the last those to a next one (their diagonal shares are subtracted).
    Add ``K0`` (or a frequency-dependent one) to every diagonal block.
    """
    if cell.K_next is None or cell.K_prev is None:
        raise ValueError("this cell does not record its inter-cell springs (K_next/K_prev): "
                         "build it with assemble_cell")
    dofs = np.arange(cell.ndof) if dofs is None else dofs
    sel = np.ix_(dofs, dofs)
    d = dofs.size
    K = np.zeros((d * n, d * n))
    K1 = cell.K1[sel]
    for i in range(n - 1):
        a, b = slice(d * i, d * i + d), slice(d * i + d, d * i + 2 * d)
        K[a, b] += K1
        K[b, a] += K1.T
    K[:d, :d] -= cell.K_prev[sel]
    K[d * (n - 1):, d * (n - 1):] -= cell.K_next[sel]
    return K


def finite_chain_spectrum(chain, n_beads: int, f_Hz, *, drive: str = "x",
                          loss_factor: float = 0.01, substrate=None, planes=None,
                          drive_kind: str = "force") -> ChainSpectrum:
    """Velocity of the last bead of an N-bead chain driven at the first.

    The drive is a unit harmonic force on bead 1 (``drive_kind="force"``), a unit
    prescribed displacement of bead 1 along the drive axis (``"displacement"``, the
    transducer glued to the first bead; bead 1's other DOFs stay free), or a unit
    displacement along the drive axis of a bead glued to the transducer that touches
    bead 1 through the cell's bead-bead springs (``"transducer-bead"``: the paper glued
    a bead to its transducers; that bead does not rotate and sits on no magnet, and
    bead 1 keeps the spring to it that a free end lacks).

    Parameters
    ----------
    chain : BlochCell or ChainSetup
        The cell repeated N times (a ChainSetup: its rigid-substrate bead chain).
        The bead is the cell's first body.
    n_beads : int
        N >= 1 (N = 1: one bead on its substrate).
    f_Hz : array_like
        Frequencies [Hz] (> 0).
    drive : {"x", "y", "z"}
        Direction of the force on bead 1.
    loss_factor : float
        Hysteretic loss factor eta >= 0 of every spring (a cell's ``structural``
        stiffness, e.g. a reduced magnet's modes, has its own ``structural_loss``).
    substrate : callable, optional
        ``substrate(f_Hz) -> SubstrateStiffness``: frequency-dependent substrate contact
        of every bead (bead-chain cells only).
    planes : list of str, optional
        Solve only these planes (they decouple); ``velocity`` then has only their axes
        (x, y for sagittal, z for horizontal). The drive must lie in them.
    drive_kind : {"force", "displacement", "transducer-bead"}
        How bead 1 is driven (above). Without ``substrate`` the spectrum is
        ``chain_response(...).spectrum(f_Hz)`` (:func:`chain_response`: build that once to read
        one chain at several sets of frequencies).
    """
    f = check_frequencies(f_Hz)
    if substrate is None:
        return chain_response(chain, n_beads, drive=drive, loss_factor=loss_factor, planes=planes,
                              drive_kind=drive_kind).spectrum(f)
    return _ChainSystem.build(chain, n_beads, drive, loss_factor, substrate, planes, drive_kind).solve(f)


def chain_response(chain, n_beads: int, *, drive: str = "x", loss_factor: float = 0.01, planes=None,
                   drive_kind: str = "force") -> "ChainResponse":
    """The N-bead chain's response on a frequency-independent substrate, to be read at any frequencies.

    Arguments as :func:`finite_chain_spectrum` (without ``substrate``). A chain of up to
    ``_MODAL_MAX_N`` unknowns is decomposed into its modes here, once; every
    :meth:`ChainResponse.spectrum` is then a sum over them. Planes that decouple are solved apart
    (the others do not move: exact zeros).
    """
    cell = as_cell(chain)
    system = _ChainSystem.build(cell, n_beads, drive, loss_factor, None, planes, drive_kind)
    drive_block = next((name for name, idx in cell.blocks() if DOF_NAMES.index(f"u_{drive}") in idx), None)
    sub = cell_dofs(cell, [drive_block]) if drive_block is not None else system.dofs
    zero_axes = ()
    if sub.size < system.dofs.size and np.isin(sub, system.dofs).all():
        zero_axes = tuple(a for a in AXES if np.isin(DOF_NAMES.index(f"u_{a}"), system.dofs)
                          and not np.isin(DOF_NAMES.index(f"u_{a}"), sub))
        system = _ChainSystem.build(cell, n_beads, drive, loss_factor, None, [drive_block], drive_kind)
    modal = system.modes() if system.d * system.n <= _MODAL_MAX_N else None
    return ChainResponse(system, modal, zero_axes)


@dataclass(frozen=True, eq=False)
class ChainResponse:
    """A driven chain's last-bead velocity at any frequency (:func:`chain_response`).

    ``spectrum(f_Hz)`` sums the chain's modes when it was decomposed (exact; a lossless chain driven
    exactly at an eigenfrequency, or an ill-conditioned decomposition, goes to block elimination).
    """

    system: "_ChainSystem"
    modal: tuple | None  # (mu (N,), {axis: (scale, row coefficients (N,) or None for the driven DOF)})
    zero_axes: tuple = ()

    def spectrum(self, f_Hz) -> ChainSpectrum:
        """The :class:`ChainSpectrum` at ``f_Hz`` [Hz]."""
        f = check_frequencies(f_Hz)
        sp = self._modal_spectrum(f) if self.modal is not None else None
        if sp is None:
            sp = self.system.solve(f)
        if not self.zero_axes:
            return sp
        vel = {a: sp.velocity.get(a, np.zeros(f.size)) for a in AXES if a in sp.velocity or a in self.zero_axes}
        return ChainSpectrum(f, vel, sp.n_beads, sp.drive, sp.loss_factor, sp.drive_kind)

    def _modal_spectrum(self, f) -> ChainSpectrum | None:
        sy = self.system
        mu, rows = self.modal
        w = 2 * math.pi * f
        vel = {}
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / (mu[:, None] - (w**2)[None, :])
            for a, (scale, coef) in rows.items():
                x = np.full(f.size, 1.0 + 0j) if coef is None else coef @ inv
                vel[a] = np.abs(w * scale * x)
        # a lossless chain driven exactly at an eigenfrequency: block elimination says so (singular)
        if not all(np.all(np.isfinite(v)) for v in vel.values()):
            return None
        return ChainSpectrum(f, vel, sy.n, sy.drive, float(sy.loss_factor), sy.drive_kind)


@dataclass(frozen=True, eq=False)
class _ChainSystem:
    """The mass-scaled dynamic stiffness of one chain, its drive and its read-out, frequency aside."""

    cell: BlochCell
    n: int
    drive: str
    loss_factor: float
    drive_kind: str
    substrate: object
    dofs: np.ndarray
    d: int
    s: np.ndarray  # 1 / sqrt(mass) of every chain unknown
    stiff: np.ndarray  # the scaled bead-bead stiffness, real symmetric, undamped
    p_drive: int
    out_idx: dict  # axis -> chain unknown of the last bead
    transducer_real: tuple | None  # (bead 1's spring to the transducer bead, its pull), undamped

    @classmethod
    def build(cls, chain, n_beads, drive, loss_factor, substrate, planes, drive_kind) -> "_ChainSystem":
        if not isinstance(n_beads, (int, np.integer)) or n_beads < 1:
            raise ValueError(f"number of beads must be an integer >= 1, got {n_beads!r}")
        if drive not in AXES:
            raise ValueError(f"drive axis must be one of x, y, z, got {drive!r}")
        if drive_kind not in DRIVE_KINDS:
            raise ValueError(f"drive kind must be one of {', '.join(DRIVE_KINDS)}, got {drive_kind!r}")
        if not (math.isfinite(loss_factor) and loss_factor >= 0):
            raise ValueError(f"loss factor must be >= 0, got {loss_factor!r}")
        cell = as_cell(chain)
        n = int(n_beads)
        dofs = cell_dofs(cell, planes)
        d = dofs.size
        # the bead's translation u_<axis> is DOF DOF_NAMES.index(...) of the cell's first body
        local = {a: np.flatnonzero(dofs == DOF_NAMES.index(f"u_{a}")) for a in AXES}
        if local[drive].size == 0:
            raise ValueError(f"drive axis {drive!r} is not in the solved planes {list(planes)}")
        axes = [a for a in AXES if local[a].size]
        p_drive = int(local[drive][0])
        sel = np.ix_(dofs, dofs)
        s = 1.0 / np.sqrt(np.tile(cell.mass[dofs], n))  # nondimensional solve: rows/cols scaled by sqrt(M)
        stiff = s[:, None] * chain_stiffness(cell, n, dofs) * s[None, :]
        # the transducer bead: bead 1 keeps its spring to it (K_prev) and is pulled by K1^T u0, u0 = e_drive
        transducer = None
        if drive_kind == "transducer-bead":
            if cell.K_prev is None:
                raise ValueError("this cell does not record its inter-cell springs (K_next/K_prev): build it with "
                                 "assemble_cell")
            s1 = s[:d]
            transducer = (s1[:, None] * cell.K_prev[sel] * s1[None, :], -s1 * cell.K1[sel][p_drive, :])
        out_idx = {a: d * (n - 1) + int(local[a][0]) for a in axes}
        return cls(cell, n, drive, float(loss_factor), drive_kind, substrate, dofs, d, s, stiff, p_drive, out_idx,
                   transducer)

    def modes(self) -> tuple | None:
        """(mu, rows) of :class:`ChainResponse` (None: the decomposition is ill-conditioned)."""
        cell, sel, n, d, s, eta = self.cell, np.ix_(self.dofs, self.dofs), self.n, self.d, self.s, self.loss_factor
        S = None if cell.structural is None else cell.structural[sel]
        # one loss factor for every stiffness: A = (1 + i eta) K, K real symmetric (then eigh)
        if S is None or cell.structural_loss == eta:
            c, A, K0c, tr = 1 + 1j * eta, self.stiff.copy(), cell.K0[sel], self.transducer_real
        else:
            c, A = 1.0, self.stiff * (1 + 1j * eta)
            K0c = cell.K0[sel] * (1 + 1j * eta) + 1j * (cell.structural_loss - eta) * S
            tr = None if self.transducer_real is None else tuple(t * (1 + 1j * eta) for t in self.transducer_real)
        for b in range(n):
            bl = slice(d * b, d * b + d)
            A[bl, bl] += s[bl, None] * K0c * s[None, bl]
        with one_blas_thread():
            return _modal_decomposition(A, self.p_drive, self.drive_kind, s, d, tr, self.out_idx, c)

    def solve(self, f: np.ndarray) -> ChainSpectrum:
        """Block elimination at every frequency (any substrate)."""
        cell, sel, n, d, s, eta = self.cell, np.ix_(self.dofs, self.dofs), self.n, self.d, self.s, self.loss_factor
        if self.substrate is None:
            K0s = np.broadcast_to(cell.K0[sel], (f.size, d, d))
        else:
            K0s = np.array([cell.intra_stiffness(self.substrate(fi))[sel] for fi in f])
        S = None if cell.structural is None else cell.structural[sel]
        tr = None if self.transducer_real is None else tuple(t * (1 + 1j * eta) for t in self.transducer_real)
        vel = {a: np.empty(f.size) for a in self.out_idx}
        N = d * n
        # batched dense solves over frequency chunks (LAPACK gesv on a stack): a 15-bead
        # plane is 45 x 45, so a stack of 256 costs a few ms; chunks bound the memory
        chunk = max(1, int(2**22 // (N * N)))
        with one_blas_thread():  # a stack of small solves: BLAS threads only contend
            _solve_chunks(f, chunk, self.stiff * (1 + 1j * eta), K0s, S, s, d, n, N, self.p_drive, self.drive_kind,
                          eta, cell, self.out_idx, vel, tr)
        return ChainSpectrum(f, vel, n, self.drive, eta, self.drive_kind)


#: Above this condition number of the eigenvectors the modal route gives way to block elimination
#: (its round-off grows as the condition number; a near-defective pair of modes can make it large).
_MODAL_COND_MAX = 1e6
#: Up to this many unknowns the modal route is the faster (an N x N eigendecomposition costs ~N^3, block
#: elimination ~n d^3 per frequency): measured in benchmarks/bench_chain_spectrum.py.
_MODAL_MAX_N = 72


def _modal_decomposition(A, p_drive, drive_kind, s, d, transducer, out_idx, factor=1.0) -> tuple | None:
    """(mu, rows): the response x_out(omega) = rows[out] @ 1 / (mu - omega^2) of
    (factor A - omega^2 I) x = factor b, b set by the drive (None: ill-conditioned).

    A (the mass-scaled dynamic stiffness at omega = 0, divided by ``factor``) does not depend on frequency,
    so with A = W diag(mu) W^-1, x(omega) = W diag(1 / (factor mu - omega^2)) W^-1 factor b for every
    frequency: exact, and one N x N eigendecomposition instead of a solve per frequency. A real A (every
    stiffness damped by the one loss factor in ``factor`` = 1 + i eta) is symmetric: W is orthogonal
    (``eigh``); a complex one (the bodies' own loss differs) takes the general ``eig``. ``rows`` maps each
    read-out axis to (its sqrt(1/m) scale, its coefficients), coefficients None for the prescribed DOF
    (x = 1 / s there).
    """
    N = A.shape[0]
    b = np.zeros(N, dtype=complex)
    keep = np.arange(N)
    if drive_kind == "force":
        b[p_drive] = s[p_drive] / factor
    elif drive_kind == "transducer-bead":
        A[:d, :d] += transducer[0]
        b[:d] = transducer[1]
    else:  # u_p = 1 prescribed (x_p = 1 / s_p): the other DOFs see -A[:, p] x_p
        keep = np.flatnonzero(keep != p_drive)
        b = -A[keep, p_drive] / s[p_drive]
        A = A[np.ix_(keep, keep)]
    if np.isrealobj(A):
        mu, W = np.linalg.eigh(A)
        coef = W.T @ b
    else:
        mu, W = np.linalg.eig(A)
        if not np.all(np.isfinite(mu)):
            return None
        # the 1-norm condition number from the inverse (an SVD costs more than the eigendecomposition here)
        try:
            Winv = np.linalg.inv(W)
        except np.linalg.LinAlgError:
            return None
        if np.linalg.norm(W, 1) * np.linalg.norm(Winv, 1) > _MODAL_COND_MAX:
            return None
        coef = Winv @ b
    coef = factor * coef
    rows = {}
    for a, i in out_idx.items():
        if drive_kind == "displacement" and i == p_drive:
            rows[a] = (1.0, None)  # the prescribed DOF: u_p = 1
            continue
        j = int(np.flatnonzero(keep == i)[0])
        rows[a] = (s[i], W[j] * coef)
    return factor * mu, rows


def _solve_chunks(f, chunk, base, K0s, S, s, d, n, N, p_drive, drive_kind, loss_factor, cell, out_idx, vel,
                      transducer):
    """Fill ``vel`` chunk by chunk of frequencies.

    The chain's dynamic stiffness is block tridiagonal (one d x d block per bead): it
    is solved by block elimination, batched over the frequencies, in O(n d^3) per
    frequency instead of O((n d)^3) dense. The dynamic stiffness of a damped chain
    is never singular at a real frequency, so no pivoting across blocks is needed
    (tests compare against the dense solve).
    """
    blocks = [slice(d * b, d * b + d) for b in range(n)]
    Dbase = np.array([base[bl, bl] for bl in blocks])
    U = [base[blocks[b], blocks[b + 1]] for b in range(n - 1)]
    L = [base[blocks[b + 1], blocks[b]] for b in range(n - 1)]
    for c0 in range(0, f.size, chunk):
        fc = f[c0:c0 + chunk]
        w = 2 * math.pi * fc
        K0c = K0s[c0:c0 + chunk] * (1 + 1j * loss_factor)
        if S is not None:  # the bodies' own elasticity carries its own loss, not the springs'
            K0c = K0c + 1j * (cell.structural_loss - loss_factor) * S
        D = np.empty((fc.size, n, d, d), dtype=complex)
        for b, bl in enumerate(blocks):
            sb = s[bl]
            D[:, b] = Dbase[b][None] + sb[None, :, None] * K0c * sb[None, None, :]
        D[:, :, np.arange(d), np.arange(d)] -= (w**2)[:, None, None]
        r = np.zeros((fc.size, n, d), dtype=complex)
        U0 = U[0] if n > 1 else None
        if drive_kind == "force":
            r[:, 0, p_drive] = s[p_drive]
        elif drive_kind == "transducer-bead":
            D[:, 0] += transducer[0][None]
            r[:, 0] = transducer[1][None]
        else:  # u_p = 1 prescribed: row p of the first block becomes the equation x_p = 1 / s_p
            D[:, 0, p_drive, :] = 0.0
            D[:, 0, p_drive, p_drive] = 1.0
            r[:, 0, p_drive] = 1.0 / s[p_drive]
            if n > 1:
                U0 = U[0].copy()
                U0[p_drive, :] = 0.0
        x = _block_tridiagonal_solve(D, [U0] + U[1:], L, r)
        u = s[None, :] * x.reshape(fc.size, N)
        for a, i in out_idx.items():
            vel[a][c0:c0 + chunk] = np.abs(w * u[:, i])


def _block_tridiagonal_solve(D: np.ndarray, U: list, L: list, r: np.ndarray) -> np.ndarray:
    """x of the block tridiagonal systems D_i x_i + U_i x_{i+1} + L_{i-1} x_{i-1} = r_i, batched over axis 0.

    D (nf, n, d, d); U, L lists of n - 1 (d, d) blocks (the same for every frequency); r (nf, n, d).
    """
    nf, n, d, _ = D.shape
    XU, Xy = [], []
    C, y = D[:, 0], r[:, 0]
    for i in range(n - 1):
        rhs = np.concatenate([np.broadcast_to(U[i], (nf, d, d)), y[..., None]], axis=-1)
        sol = np.linalg.solve(C, rhs)
        XU.append(sol[..., :d])
        Xy.append(sol[..., d])
        C = D[:, i + 1] - L[i] @ sol[..., :d]
        y = r[:, i + 1] - np.einsum("ab,fb->fa", L[i], sol[..., d])
    x = np.empty((nf, n, d), dtype=complex)
    x[:, n - 1] = np.linalg.solve(C, y[..., None])[..., 0]
    for i in range(n - 2, -1, -1):
        x[:, i] = Xy[i] - np.einsum("fab,fb->fa", XU[i], x[:, i + 1])
    return x
