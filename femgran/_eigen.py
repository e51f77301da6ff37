"""Batched dense eigensolver for many small real symmetric matrices.

LAPACK's per-call overhead dominates for 3×3 matrices (numpy's batched ``eigh``
spends about 2 µs per matrix), so the Bloch solver uses a cyclic Jacobi method
vectorised over the batch: each matrix entry is one numpy vector over the batch
and every rotation is a few dozen vector operations. Jacobi stopped on the
relative test |a_pq| <= eps sqrt(|a_pp a_qq|) also computes tiny eigenvalues (the
eta4 ~ 1e-8 rotational modes next to O(1) ones) to high *relative* accuracy
(Demmel & Veselić 1992), which a QR-based solver does not promise.
"""

from __future__ import annotations

import numpy as np

from .errors import ComputationError

__all__ = ["jacobi_eigh"]

_EPS = np.finfo(float).eps
_CHUNK = 8192  # batch entries per pass: keeps the working set in cache


def jacobi_eigh(
    B: np.ndarray, *, vectors: bool = True, max_sweeps: int = 30
) -> tuple[np.ndarray, np.ndarray | None]:
    """Eigen-decomposition of a batch of real symmetric matrices by cyclic Jacobi.

    Parameters
    ----------
    B : ndarray, shape (nb, n, n)
        Real symmetric matrices; only the upper triangle is read.
    vectors : bool
        Also accumulate the eigenvectors.
    max_sweeps : int
        Upper bound on sweeps; 3×3 matrices converge in 3–5.

    Returns
    -------
    w : ndarray, shape (nb, n)
        Eigenvalues, ascending.
    V : ndarray, shape (nb, n, n) or None
        Orthonormal eigenvectors, ``V[i, :, j]`` belongs to ``w[i, j]``.

    Raises
    ------
    ComputationError
        If the off-diagonal part has not converged after ``max_sweeps`` sweeps.
    """
    B = np.asarray(B, dtype=float)
    if B.ndim != 3 or B.shape[1] != B.shape[2]:
        raise ValueError(f"expected a batch of square matrices, got shape {B.shape}")
    nb, n, _ = B.shape
    w = np.empty((nb, n))
    V = np.empty((nb, n, n)) if vectors else None
    for start in range(0, nb, _CHUNK):
        sl = slice(start, min(start + _CHUNK, nb))
        w_c, V_c = _jacobi_chunk(B[sl], vectors, max_sweeps)
        w[sl] = w_c
        if vectors:
            V[sl] = V_c
    order = np.argsort(w, axis=1, kind="stable")
    w = np.take_along_axis(w, order, axis=1)
    if vectors:
        V = np.take_along_axis(V, order[:, None, :], axis=2)
    return w, V


def _jacobi_chunk(B, vectors, max_sweeps):
    nb, n, _ = B.shape
    diag = [B[:, i, i].copy() for i in range(n)]
    off = {(p, q): B[:, p, q].copy() for p in range(n) for q in range(p + 1, n)}
    if vectors:
        V = np.zeros((n, n, nb))
        for i in range(n):
            V[i, i] = 1.0
    tol2 = _EPS * _EPS
    for _ in range(max_sweeps + 1):
        if all(
            not np.any(a * a > tol2 * np.abs(diag[p] * diag[q]))
            for (p, q), a in off.items()
        ):
            break
        for (p, q) in list(off):
            apq = off[(p, q)]
            d = diag[q] - diag[p]
            # tan of the rotation angle, written so that apq = 0 gives t = 0 and
            # d = 0 gives the 45-degree rotation, without masks
            t = 2.0 * apq * np.copysign(1.0, d) / (np.abs(d) + np.hypot(d, 2.0 * apq) + 1e-300)
            c = 1.0 / np.sqrt(1.0 + t * t)
            s = t * c
            ta = t * apq
            diag[p] = diag[p] - ta
            diag[q] = diag[q] + ta
            off[(p, q)] = np.zeros_like(apq)
            for r in range(n):
                if r == p or r == q:
                    continue
                kp = (r, p) if r < p else (p, r)
                kq = (r, q) if r < q else (q, r)
                arp = off[kp]
                arq = off[kq]
                off[kp] = c * arp - s * arq
                off[kq] = s * arp + c * arq
            if vectors:
                vp = V[:, p].copy()
                vq = V[:, q]
                V[:, p] = c * vp - s * vq
                V[:, q] = s * vp + c * vq
    else:
        raise ComputationError(f"Jacobi eigensolver did not converge in {max_sweeps} sweeps")
    w = np.stack(diag, axis=1)
    return w, (np.moveaxis(V, -1, 0) if vectors else None)
