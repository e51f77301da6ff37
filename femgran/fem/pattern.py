"""The sparsity of element matrices on a mesh, built once and shared by every matrix assembled on it.

An assembly is then one weighted ``bincount`` of the element entries into the CSR data (no COO sort, no
duplicate sum per matrix). Used by the elasticity operators (scalar pattern, 3 x 3 blocks) and by the
magnetostatic Newton tangents (one pattern per mesh, a matrix per step).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["ElementPattern"]


class ElementPattern:
    """CSR pattern of element matrices whose DOFs are ``element_dofs`` (nb, nel), ``n`` unknowns.

    A DOF index of -1 is an eliminated unknown (a Dirichlet node): its rows and columns are left out, so the
    matrices are those on the free unknowns (their element entries are dropped, not summed). ``upper``: the
    upper triangle only, diagonal included (what a symmetric factorisation reads: PARDISO's SPD type).
    """

    def __init__(self, element_dofs: np.ndarray, n: int, upper: bool = False):
        nb, nel = element_dofs.shape
        rows = np.repeat(element_dofs.T, nb, axis=1).ravel()  # (nel * nb * nb,) in (e, i, j) order
        cols = np.tile(element_dofs.T, (1, nb)).ravel()
        self.keep = None
        if upper or (element_dofs < 0).any():
            keep = (rows >= 0) & (cols >= 0)
            if upper:
                keep &= rows <= cols
            self.keep = np.flatnonzero(keep)
            rows, cols = rows[self.keep], cols[self.keep]
        keys = rows.astype(np.int64) * n + cols
        uniq, self.pos = np.unique(keys, return_inverse=True)
        self.indices = (uniq % n).astype(np.int32)
        self.indptr = np.searchsorted(uniq // n, np.arange(n + 1)).astype(np.int32)
        self.n = n
        self.nnz = uniq.size

    def _entries(self, Ae: np.ndarray) -> np.ndarray:
        flat = Ae.reshape(-1, *Ae.shape[3:])
        return flat if self.keep is None else flat[self.keep]

    def matrix(self, Ae: np.ndarray) -> sp.csr_matrix:
        """Scalar matrix from element matrices (nel, nb, nb)."""
        data = np.bincount(self.pos, weights=self._entries(Ae), minlength=self.nnz)
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))

    def block_matrix(self, Ae: np.ndarray) -> sp.csr_matrix:
        """Vector matrix (DOF 3 s + c) from element blocks (nel, nb, nb, 3, 3)."""
        flat = self._entries(Ae)
        blocks = np.empty((self.nnz, 3, 3))
        for a in range(3):
            for b in range(3):
                blocks[:, a, b] = np.bincount(self.pos, weights=flat[:, a, b], minlength=self.nnz)
        bsr = sp.bsr_matrix((blocks, self.indices, self.indptr), shape=(3 * self.n, 3 * self.n))
        return bsr.tocsr()
