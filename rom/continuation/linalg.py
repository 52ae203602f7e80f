"""Bordered linear systems [[Ju, B], [C, D]] z = r for dense or sparse Ju (Keller 1977)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lu_factor, lu_solve
from scipy.sparse.linalg import splu

__all__ = ["BorderedSolver", "bordered_csr_arrays"]

_cache: dict = {}


def bordered_csr_arrays(Ju: sp.csr_matrix, B: np.ndarray, C: np.ndarray, D: np.ndarray):
    """CSR arrays (data, indices, indptr) of [[Ju, B], [C, D]] with dense borders.

    The index arrays depend only on Ju's pattern and k, so they are cached (the
    collocation pattern is fixed); only the data vector is rebuilt.
    """
    N = Ju.shape[0]
    k = B.shape[1]
    nnz = Ju.nnz
    key = (N, nnz, k)
    ent = _cache.get(key)
    if ent is None or not (np.array_equal(ent[0], Ju.indptr) and np.array_equal(ent[1], Ju.indices)):
        rows = np.repeat(np.arange(N), np.diff(Ju.indptr))
        pos_orig = np.arange(nnz) + k * rows
        pos_B = (Ju.indptr[1:, None] + k * np.arange(N)[:, None] + np.arange(k)[None, :])
        tot = nnz + k * N + k * (N + k)
        indices = np.empty(tot, dtype=np.int32)
        indices[pos_orig] = Ju.indices
        indices[pos_B] = N + np.arange(k)[None, :]
        indices[nnz + k * N:] = np.tile(np.arange(N + k), k)
        indptr = np.concatenate([Ju.indptr + k * np.arange(N + 1),
                                 nnz + k * N + (N + k) * np.arange(1, k + 1)]).astype(np.int32)
        ent = (Ju.indptr.copy(), Ju.indices.copy(), pos_orig, pos_B, indices, indptr, tot)
        _cache.clear()
        _cache[key] = ent
    _, _, pos_orig, pos_B, indices, indptr, tot = ent
    data = np.empty(tot)
    data[pos_orig] = Ju.data
    data[pos_B] = B
    data[nnz + k * N:] = np.concatenate([C, D], axis=1).ravel()
    return data, indices, indptr


class BorderedSolver:
    """Factorises [[Ju, B], [C, D]]; Ju (N, N) dense or sparse, B (N, k), C (k, N), D (k, k).

    ``solve(r, trans=False)`` with r (N+k,) or (N+k, q).  Sparse Ju: SuperLU of the
    transpose (the CSR arrays of A read as CSC are A^T, so no conversion is needed).
    """

    def __init__(self, Ju, B, C, D):
        B = np.asarray(B, dtype=float).reshape(Ju.shape[0], -1)
        k = B.shape[1]
        C = np.asarray(C, dtype=float).reshape(k, Ju.shape[0])
        D = np.asarray(D, dtype=float).reshape(k, k)
        if sp.issparse(Ju):
            Ju = Ju.tocsr()
            data, indices, indptr = bordered_csr_arrays(Ju, B, C, D)
            n1 = Ju.shape[0] + k
            At = sp.csc_matrix((data, indices, indptr), shape=(n1, n1))
            self._lu = splu(At, permc_spec="NATURAL")
            self._sparse = True
        else:
            A = np.block([[np.asarray(Ju), B], [C, D]])
            self._lu = lu_factor(A, check_finite=True)
            self._sparse = False

    def solve(self, r, trans: bool = False):
        r = np.asarray(r, dtype=float)
        if self._sparse:  # factor is of A^T
            z = self._lu.solve(r, trans="N" if trans else "T")
        else:
            z = lu_solve(self._lu, r, trans=1 if trans else 0)
        if not np.all(np.isfinite(z)):
            raise np.linalg.LinAlgError("singular bordered system")
        return z


def chain_product(blocks) -> np.ndarray:
    """Monodromy from per-segment transfer matrices: blocks[K-1] @ ... @ blocks[0], shape (n, n)."""
    out = np.eye(blocks[0].shape[0])
    for b in blocks:
        out = b @ out
    return out
