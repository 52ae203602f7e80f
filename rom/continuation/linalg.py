"""Bordered linear systems [[Ju, B], [C, D]] z = r for dense, sparse or matrix-free Ju (Keller 1977).

Matrix-free Ju (a ``scipy.sparse.linalg.LinearOperator``, e.g. I - M with finite-difference
monodromy products of a black-box period map): the bordered operator is solved by scipy's
GMRES, to relative residual ``rtol``."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lu_factor, lu_solve
from scipy.sparse.linalg import LinearOperator, gmres, splu

__all__ = ["BorderedSolver", "BorderedPattern", "bordered_csr_arrays"]


class BorderedPattern:
    """The CSR index arrays of [[Ju, B], [C, D]] (dense borders), per border width k, for one
    sparsity pattern of Ju. Owned by a discretisation whose Ju pattern is fixed (Collocation:
    ``Linearisation.bordered``), so that each Newton step rebuilds only the data vector. A
    memo: it returns what a fresh computation would (a changed pattern is recomputed)."""

    def __init__(self) -> None:
        self._entries: dict = {}

    def arrays(self, Ju: sp.csr_matrix, B: np.ndarray, C: np.ndarray, D: np.ndarray):
        """CSR arrays (data, indices, indptr) of [[Ju, B], [C, D]]."""
        N, k, nnz = Ju.shape[0], B.shape[1], Ju.nnz
        ent = self._entries.get(k)
        if ent is None or not (np.array_equal(ent[0], Ju.indptr) and np.array_equal(ent[1], Ju.indices)):
            ent = self._entries[k] = _index_arrays(Ju, k)
        _, _, pos_orig, pos_B, indices, indptr, tot = ent
        data = np.empty(tot)
        data[pos_orig] = Ju.data
        data[pos_B] = B
        data[nnz + k * N:] = np.concatenate([C, D], axis=1).ravel()
        return data, indices, indptr


def _index_arrays(Ju: sp.csr_matrix, k: int) -> tuple:
    """(Ju.indptr, Ju.indices, positions of Ju's and B's entries, indices, indptr, nnz total)."""
    N, nnz = Ju.shape[0], Ju.nnz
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
    return Ju.indptr.copy(), Ju.indices.copy(), pos_orig, pos_B, indices, indptr, tot


def bordered_csr_arrays(Ju: sp.csr_matrix, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                        pattern: BorderedPattern | None = None):
    """CSR arrays (data, indices, indptr) of [[Ju, B], [C, D]] with dense borders; the index
    arrays from ``pattern`` (reused across calls) or computed afresh."""
    return (BorderedPattern() if pattern is None else pattern).arrays(Ju, B, C, D)


class BorderedSolver:
    """Factorises [[Ju, B], [C, D]]; Ju (N, N) dense, sparse or a LinearOperator, B (N, k),
    C (k, N), D (k, k).

    ``solve(r, trans=False)`` with r (N+k,) or (N+k, q).  Sparse Ju: SuperLU of the
    transpose (the CSR arrays of A read as CSC are A^T, so no conversion is needed).
    LinearOperator Ju: nothing is factorised; each solve runs GMRES on the bordered operator
    to relative residual ``rtol`` (a LinAlgError if it does not get there in ``maxiter``,
    default N + k, iterations); ``trans=True`` is not available (no Ju^T). ``pattern``: the
    discretisation's BorderedPattern for a sparse Ju (``Linearisation.bordered``).
    """

    def __init__(self, Ju, B, C, D, rtol: float = 1e-10, maxiter: int | None = None,
                 pattern: BorderedPattern | None = None):
        B = np.asarray(B, dtype=float).reshape(Ju.shape[0], -1)
        k = B.shape[1]
        C = np.asarray(C, dtype=float).reshape(k, Ju.shape[0])
        D = np.asarray(D, dtype=float).reshape(k, k)
        self._sparse = False
        self._op = None
        if isinstance(Ju, LinearOperator):
            n = Ju.shape[0]

            def mv(z):
                z = np.ravel(z)
                return np.concatenate([Ju.matvec(z[:n]) + B @ z[n:], C @ z[:n] + D @ z[n:]])

            self._op = LinearOperator((n + k, n + k), matvec=mv, dtype=float)
            self._rtol, self._maxiter = float(rtol), maxiter or (n + k)
        elif sp.issparse(Ju):
            Ju = Ju.tocsr()
            data, indices, indptr = bordered_csr_arrays(Ju, B, C, D, pattern)
            n1 = Ju.shape[0] + k
            At = sp.csc_matrix((data, indices, indptr), shape=(n1, n1))
            self._lu = splu(At, permc_spec="NATURAL")
            self._sparse = True
        else:
            A = np.block([[np.asarray(Ju), B], [C, D]])
            self._lu = lu_factor(A, check_finite=True)

    def _solve_matrix_free(self, r: np.ndarray, trans: bool) -> np.ndarray:
        if trans:
            raise NotImplementedError("transposed solve needs Ju^T: not available for a matrix-free Ju")
        cols = r.reshape(r.shape[0], -1)
        out = np.empty_like(cols)
        for j in range(cols.shape[1]):
            z, info = gmres(self._op, cols[:, j], rtol=self._rtol, atol=0.0, restart=min(self._maxiter, 200),
                            maxiter=self._maxiter)
            if info != 0:
                raise np.linalg.LinAlgError(f"GMRES on the bordered system did not reach rtol {self._rtol:g} "
                                            f"(info {info})")
            out[:, j] = z
        return out.reshape(r.shape)

    def solve(self, r, trans: bool = False):
        r = np.asarray(r, dtype=float)
        if self._op is not None:
            return self._solve_matrix_free(r, trans)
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
