"""Checking eigenpairs: the normwise backward error, independent of units and scaling.

Rigid modes (omega ~ 0) are judged against the stiffness scale ||K||_1 / ||M||_1.
"""

from __future__ import annotations


import numpy as np


__all__ = ["backward_errors", "stiffness_scale", "BACKWARD_ERROR_MAX", "RIGID_RTOL"]

BACKWARD_ERROR_MAX = 1e-8
#: |lambda| below this fraction of the stiffness scale ||K||_1 / ||M||_1 is a rigid-body mode.
RIGID_RTOL = 1e-12
#: Classification choices of :func:`solve_modes` (True = "beam", False = "none").


def stiffness_scale(K, M) -> float:
    """||K||_1 / ||M||_1 [rad^2/s^2]: the order of the largest eigenvalue of the discrete body."""
    return _norm1(K) / max(_norm1(M), 1e-300)


def _norm1(A) -> float:
    """1-norm (largest absolute column sum) of a sparse matrix."""
    return float(abs(A).sum(axis=0).max())


def backward_errors(K, M, X, lam) -> np.ndarray:
    """Normwise backward error of each pair (lam_j, x_j) of K x = lam M x (1-norms).

    eta_j = ||K x - lam M x||_1 / (||K||_1 ||x||_1 + |lam| ||M||_1 ||x||_1): the smallest
    relative perturbation of K and M of which the pair is exact (Higham & Higham 1998).
    It does not depend on the units or on how K and M are scaled, and judges a rigid
    mode (lam ~ 0) against the stiffness scale ||K||: a computed pair is as good as
    double precision allows when eta is a modest multiple of 1e-16.
    """
    X = np.asarray(X)
    if X.ndim == 1:
        X = X[:, None]
    lam = np.atleast_1d(lam)
    nK, nM = _norm1(K), _norm1(M)
    R = K @ X - (M @ X) * lam[None, :]
    xn = np.abs(X).sum(axis=0)
    return np.abs(R).sum(axis=0) / np.maximum((nK + np.abs(lam) * nM) * xn, 1e-300)


