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

from .contact import ChainSetup
from .lattice import contact_stiffness_matrix, plane_dofs, substrate_stiffness_matrix

__all__ = ["ChainSpectrum", "finite_chain_spectrum", "AXES"]

AXES = ("x", "y", "z")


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
        ``force`` (a harmonic force on bead 1) or ``displacement`` (bead 1's motion along
        the drive axis prescribed, as by a transducer; its other DOFs free).
    """

    f_Hz: np.ndarray
    velocity: dict
    n_beads: int
    drive: str
    loss_factor: float
    drive_kind: str = "force"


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
                          loss_factor: float = 0.01, substrate=None, planes=None,
                          drive_kind: str = "force") -> ChainSpectrum:
    """Velocity of the last bead of an N-bead chain driven at the first.

    The drive is a unit harmonic force on bead 1 (``drive_kind="force"``) or a unit
    prescribed displacement of bead 1 along the drive axis (``"displacement"``, the
    transducer glued to the first bead; bead 1's other DOFs stay free).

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
    planes : list of str, optional
        Solve only these planes (they decouple); ``velocity`` then has only their axes
        (x, y for sagittal, z for horizontal). The drive must lie in them.
    drive_kind : {"force", "displacement"}
    """
    if not isinstance(n_beads, (int, np.integer)) or n_beads < 1:
        raise ValueError(f"number of beads must be an integer >= 1, got {n_beads!r}")
    if drive not in AXES:
        raise ValueError(f"drive axis must be one of x, y, z, got {drive!r}")
    if drive_kind not in ("force", "displacement"):
        raise ValueError(f"drive kind must be 'force' or 'displacement', got {drive_kind!r}")
    if not (math.isfinite(loss_factor) and loss_factor >= 0):
        raise ValueError(f"loss factor must be >= 0, got {loss_factor!r}")
    f = np.atleast_1d(np.asarray(f_Hz, dtype=float))
    if f.size == 0 or not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise ValueError("frequencies must be a non-empty list of positive numbers [Hz]")
    n = int(n_beads)
    dofs = plane_dofs(planes)
    d = dofs.size
    if AXES.index(drive) not in dofs:
        raise ValueError(f"drive axis {drive!r} is not in the solved planes {list(planes)}")
    axes = [a for a in AXES if AXES.index(a) in dofs]
    keep = (6 * np.arange(n)[:, None] + dofs[None, :]).ravel()
    Kbb, m = _chain_matrices(setup, n)
    Kbb, m = Kbb[np.ix_(keep, keep)], m[keep]
    F = np.zeros(d * n, dtype=complex)
    p_drive = int(np.flatnonzero(dofs == AXES.index(drive))[0])
    F[p_drive] = 1.0
    last = d * (n - 1)
    vel = {a: np.empty(f.size) for a in axes}
    sel = np.ix_(dofs, dofs)
    # nondimensional solve: rows/cols scaled by sqrt(M)
    s = 1.0 / np.sqrt(m)
    N = d * n
    base = (s[:, None] * Kbb * s[None, :]) * (1 + 1j * loss_factor)
    if substrate is None:
        subs = np.broadcast_to(substrate_stiffness_matrix(setup)[sel], (f.size, d, d))
    else:
        subs = np.array([substrate_stiffness_matrix(setup, *substrate(fi))[sel] for fi in f])
    rhs = s * F
    out_idx = {a: last + int(np.flatnonzero(dofs == AXES.index(a))[0]) for a in axes}
    # batched dense solves over frequency chunks (LAPACK gesv on a stack): a 15-bead
    # plane is 45 x 45, so a stack of 256 costs a few ms; chunks bound the memory
    chunk = max(1, int(2**22 // (N * N)))
    for c0 in range(0, f.size, chunk):
        fc = f[c0:c0 + chunk]
        w = 2 * math.pi * fc
        A = np.broadcast_to(base, (fc.size, N, N)).copy()
        sub = subs[c0:c0 + chunk] * (1 + 1j * loss_factor)
        for b in range(n):
            sb = s[d * b:d * b + d]
            A[:, d * b:d * b + d, d * b:d * b + d] += sb[None, :, None] * sub * sb[None, None, :]
        A[:, np.arange(N), np.arange(N)] -= (w**2)[:, None]
        if drive_kind == "force":
            x = np.linalg.solve(A, np.broadcast_to(rhs, (fc.size, N))[..., None])[..., 0]
        else:  # u_p = 1 prescribed: A_ff x_f = -A_fp x_p, x_p = 1 / s_p in the scaled DOFs
            free = np.flatnonzero(np.arange(N) != p_drive)
            xp = 1.0 / s[p_drive]
            x = np.empty((fc.size, N), dtype=complex)
            x[:, p_drive] = xp
            if free.size:
                x[:, free] = np.linalg.solve(A[:, free][:, :, free], -(A[:, free, p_drive] * xp)[..., None])[..., 0]
        u = s[None, :] * x
        for a, i in out_idx.items():
            vel[a][c0:c0 + chunk] = np.abs(w * u[:, i])
    return ChainSpectrum(f, vel, n, drive, float(loss_factor), drive_kind)
