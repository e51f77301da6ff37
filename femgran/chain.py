"""Finite chains: N beads on N substrates, driven at the first bead, response of the last.

The paper's "linear spectrum": a harmonic force on bead 1 along x, y or z and the
velocity amplitude of bead N along each axis, from 100 Hz to 15 kHz. Dynamic
stiffness K (1 + i eta) - omega^2 M (hysteretic loss factor eta) solved directly
at every frequency; the substrate stiffnesses may depend on frequency (a
contact in series with the magnet's dynamic compliance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_banded

from .contact import ChainSetup
from .lattice import contact_stiffness_matrix, substrate_stiffness_matrix

__all__ = ["ChainSpectrum", "finite_chain_spectrum", "AXES"]

AXES = ("x", "y", "z")


@dataclass(frozen=True, eq=False)
class ChainSpectrum:
    """Velocity amplitude of the last bead against frequency.

    Attributes
    ----------
    f_Hz : ndarray, shape (nf,)
    velocity : dict of str to ndarray
        |v| of bead N along x, y, z [m/s per N of drive force].
    n_beads : int
    drive : str
    loss_factor : float
    """

    f_Hz: np.ndarray
    velocity: dict
    n_beads: int
    drive: str
    loss_factor: float


def _chain_matrices(setup: ChainSetup, n: int):
    R = setup.radius
    Kc = contact_stiffness_matrix((R, 0, 0), (-R, 0, 0), (1, 0, 0), setup.K_N, setup.K_S, setup.K_T)
    K = np.zeros((6 * n, 6 * n))
    for i in range(n - 1):
        s = slice(6 * i, 6 * i + 12)
        K[s, s] += Kc
    m = np.array([setup.mass] * 3 + [setup.inertia] * 3)
    return K, np.tile(m, n)


def finite_chain_spectrum(setup: ChainSetup, n_beads: int, f_Hz, *, drive: str = "x",
                          loss_factor: float = 0.01, substrate=None) -> ChainSpectrum:
    """Velocity of the last bead of an N-bead chain driven by a unit harmonic force on the first.

    Parameters
    ----------
    setup : ChainSetup
    n_beads : int
        N >= 1 (N = 1: one bead on its substrate).
    f_Hz : array_like
        Frequencies [Hz] (> 0).
    drive : {"x", "y", "z"}
        Direction of the force on bead 1.
    loss_factor : float
        Hysteretic loss factor eta >= 0 of every spring.
    substrate : callable, optional
        ``substrate(f_Hz) -> (Kt_S, Kt_N, Kt_T)`` frequency-dependent substrate stiffnesses.
    """
    if not isinstance(n_beads, (int, np.integer)) or n_beads < 1:
        raise ValueError(f"number of beads must be an integer >= 1, got {n_beads!r}")
    if drive not in AXES:
        raise ValueError(f"drive axis must be one of x, y, z, got {drive!r}")
    if not (math.isfinite(loss_factor) and loss_factor >= 0):
        raise ValueError(f"loss factor must be >= 0, got {loss_factor!r}")
    f = np.atleast_1d(np.asarray(f_Hz, dtype=float))
    if f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise ValueError("frequencies must be a non-empty list of positive numbers [Hz]")
    n = int(n_beads)
    Kbb, m = _chain_matrices(setup, n)
    ax = AXES.index(drive)
    F = np.zeros(6 * n, dtype=complex)
    F[ax] = 1.0
    last = 6 * (n - 1)
    vel = {a: np.empty(f.size) for a in AXES}
    fixed_sub = substrate_stiffness_matrix(setup) if substrate is None else None
    # nondimensional solve: rows/cols scaled by sqrt(M)
    s = 1.0 / np.sqrt(m)
    # the chain matrix is banded (half-bandwidth 11: neighbours only): LAPACK's banded solver
    bw = 11
    N6 = 6 * n
    ii, jj = np.nonzero(np.abs(np.arange(N6)[:, None] - np.arange(N6)[None, :]) <= bw)
    rhs = s * F
    for i, fi in enumerate(f):
        sub = fixed_sub if substrate is None else substrate_stiffness_matrix(setup, *substrate(fi))
        K = Kbb.copy()
        for b in range(n):
            K[6 * b:6 * b + 6, 6 * b:6 * b + 6] += sub
        w = 2 * math.pi * fi
        A = (s[:, None] * K * s[None, :]) * (1 + 1j * loss_factor)
        A[np.diag_indices(N6)] -= w**2
        ab = np.zeros((2 * bw + 1, N6), dtype=complex)
        ab[bw + ii - jj, jj] = A[ii, jj]
        u = s * solve_banded((bw, bw), ab, rhs, check_finite=False)
        for j, a in enumerate(AXES):
            vel[a][i] = abs(w * u[last + j])
    return ChainSpectrum(f, vel, n, drive, float(loss_factor))
