"""Sparse direct factorisations of symmetric positive definite matrices, behind one interface.

Backends, fastest first where installed (measured in benchmarks/bench_modes.py):

* ``pardiso``: Intel MKL PARDISO through pypardiso (a pip wheel, x86_64),
* ``cholmod``: SuiteSparse CHOLMOD through scikit-sparse (optional extra
  ``femgran[cholmod]``; builds against Debian's libsuitesparse-dev),
* ``superlu``: SciPy's SuperLU, always available (the fallback).
"""

from __future__ import annotations

import importlib.util
import logging
import os

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from ..errors import ComputationError

__all__ = ["Factorization", "factorize", "available_backends", "check_backend", "pardiso_solver"]

logger = logging.getLogger(__name__)

_ORDER = ("pardiso", "cholmod", "superlu")


#: How to install each optional backend (said when one is asked for and missing).
_INSTALL = {"pardiso": "pip install pypardiso (x86_64 only)",
            "cholmod": "pip install 'femgran[cholmod]' (scikit-sparse; needs Debian's libsuitesparse-dev: "
                       "apt-get install libsuitesparse-dev)"}


def pardiso_solver(mtype: int = 11):
    """A new ``pypardiso.PyPardisoSolver`` of matrix type ``mtype`` (2: SPD, -2: symmetric indefinite, 11: real).

    pypardiso looks for MKL on every construction, by a recursive glob of the environment when
    ``ctypes`` cannot find it (0.4 s each; a magnet solve makes four): the first construction's library
    path is put in ``PYPARDISO_MKL_RT``, which pypardiso reads first (and worker processes inherit).
    """
    import pypardiso

    ps = pypardiso.PyPardisoSolver(mtype=mtype)
    path = getattr(ps.libmkl, "_name", None)
    if path and "PYPARDISO_MKL_RT" not in os.environ:
        os.environ["PYPARDISO_MKL_RT"] = path
    return ps


def check_backend(backend: str) -> None:
    """A ValueError unless ``backend`` is ``auto`` or installed here, saying how to install it."""
    if backend == "auto" or backend in available_backends():
        return
    if backend in _INSTALL:
        raise ValueError(f"--backend {backend} is not installed: {_INSTALL[backend]}, or use --backend auto")
    raise ValueError(f"unknown factorisation backend {backend!r}; choose from {('auto',) + _ORDER}")


def available_backends() -> list[str]:
    """Installed backends, fastest first."""
    out = []
    if importlib.util.find_spec("pypardiso") is not None:
        out.append("pardiso")
    if importlib.util.find_spec("sksparse") is not None:
        out.append("cholmod")
    out.append("superlu")
    return out


class Factorization:
    """A factorised SPD matrix: ``solve(b)`` for b of shape (n,) or (n, m).

    Attributes
    ----------
    backend : str
    n : int
    """

    def __init__(self, A: sp.spmatrix, backend: str, indefinite: bool = False):
        check_backend(backend)
        self.backend = backend
        self.n = A.shape[0]
        if indefinite and backend == "cholmod":
            backend = self.backend = "superlu"  # CHOLMOD's Cholesky needs a definite matrix
        if backend == "pardiso":
            self._A = sp.triu(A, format="csr")
            if indefinite:
                # PARDISO wants every diagonal entry stored, zeros included (saddle-point blocks)
                T = self._A.tocoo()
                d = np.arange(self.n)
                self._A = sp.coo_matrix((np.concatenate([T.data, np.zeros(self.n)]),
                                         (np.concatenate([T.row, d]), np.concatenate([T.col, d]))),
                                        shape=T.shape).tocsr()
                self._A.sum_duplicates()
            self._A.sort_indices()
            # real symmetric: positive definite (2) or indefinite (-2, Bunch-Kaufman pivoting)
            self._ps = pardiso_solver(mtype=-2 if indefinite else 2)
            self._ps.set_iparm(1, 1)  # user-set parameters
            self._ps.factorize(self._A)
        elif backend == "cholmod":
            from sksparse.cholmod import cholesky

            self._f = cholesky(sp.csc_matrix(A))
        elif backend == "superlu":
            # COLAMD beats SuperLU's symmetric orderings on these 3D meshes by 3-5x (measured)
            self._f = sla.splu(sp.csc_matrix(A), permc_spec="COLAMD")
        else:
            raise ValueError(f"unknown factorisation backend {backend!r}; choose from {_ORDER}")

    def solve(self, b: np.ndarray) -> np.ndarray:
        """x with A x = b."""
        b = np.asarray(b, dtype=float)
        if self.backend == "pardiso":
            ps = self._ps
            ps.set_phase(33)  # solve with the stored factors, skipping pypardiso's matrix hashing
            x = ps._call_pardiso(self._A, np.asfortranarray(b))
            return x
        if self.backend == "cholmod":
            return self._f(b)
        return self._f.solve(b)

    def as_operator(self) -> sla.LinearOperator:
        """The inverse as a LinearOperator (for eigsh's OPinv)."""
        return sla.LinearOperator((self.n, self.n), matvec=self.solve, matmat=self.solve, dtype=float)

    def free(self) -> None:
        """Release the factor's memory (PARDISO keeps it outside Python)."""
        if self.backend == "pardiso":
            self._ps.free_memory(everything=True)


def factorize(A: sp.spmatrix, backend: str = "auto", indefinite: bool = False) -> Factorization:
    """Factorise a symmetric sparse matrix (positive definite unless ``indefinite``) with ``backend``.

    ``"auto"`` takes the fastest installed backend; one that fails to load falls
    back to the next, with a log message.
    """
    if backend != "auto":
        return Factorization(A, backend, indefinite)
    last = None
    for name in available_backends():
        try:
            return Factorization(A, name, indefinite)
        except (ImportError, OSError) as exc:  # a wheel present but unusable here
            logger.warning("factorisation backend %s unavailable (%s); falling back", name, exc)
            last = exc
    raise ComputationError(f"no sparse factorisation backend works: {last}")
