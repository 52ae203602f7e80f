"""Orthogonal collocation for periodic orbits (Doedel's AUTO scheme; Doedel, Keller &
Kernevez 1991; Ascher & Russell).

Mesh 0 = s_0 < ... < s_N = 1 (NTST = N intervals).  On interval j the orbit is the
degree-m polynomial through m + 1 equidistant nodes x_{j,0..m} (x_{j,m} = x_{j+1,0}); it
satisfies the ODE at the m Gauss-Legendre points.  Unknowns u = (x_0, ..., x_{Nm}) (n (Nm+1),)
with the periodicity equation x_{Nm} - x_0 = 0.  Error O(h^{2m}) at mesh points, O(h^{m+1})
in between.

The Jacobian is assembled sparse in one vectorised pass (fixed CSR pattern).  Floquet
multipliers come from condensation of parameters (AUTO): on each interval the interior and
end nodes are eliminated, giving the block transfer matrix T_j with x_{j+1,0} = T_j x_{j,0}
for the linearised collocation equations; the monodromy is T_{N-1} ... T_0.  This is the
collocation's own linearisation, so a multiplier at +1 is exactly a singular Ju.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np
import scipy.sparse as sp
from numpy.polynomial.legendre import leggauss

from .extrema import orbit_extrema
from .discretisation import Linearisation
from .linalg import BorderedPattern, chain_product

__all__ = ["Collocation"]


def _lagrange(nodes: np.ndarray, z: np.ndarray):
    """Lagrange basis on `nodes` at points z (never a node): values and first derivatives,
    each (len z, m+1), by the product formula (no Vandermonde inverse: accurate to round-off
    also for m = 7, which matters near folds where errors in the scheme shift the fold)."""
    m1 = len(nodes)
    d = z[:, None] - nodes[None, :]                                   # (k, m+1)
    L = np.empty((len(z), m1))
    Ld = np.empty((len(z), m1))
    for k in range(m1):
        others = [j for j in range(m1) if j != k]
        L[:, k] = np.prod(d[:, others], axis=1) / np.prod(nodes[k] - nodes[others])
        Ld[:, k] = L[:, k] * np.sum(1.0 / d[:, others], axis=1)
    return L, Ld


def _bary(nodes: np.ndarray):
    """Barycentric weights (m+1,) and differentiation matrix (m+1, m+1) on `nodes`."""
    diff = nodes[:, None] - nodes[None, :]
    np.fill_diagonal(diff, 1.0)
    w = 1.0 / np.prod(diff, axis=1)
    D = (w[None, :] / w[:, None]) / diff
    np.fill_diagonal(D, 0.0)
    np.fill_diagonal(D, -D.sum(axis=1))
    return w, D


def _bary_eval(nodes, w, t, V):
    """Interpolant of node values V (k, m+1, n) at t (k,) in [0, 1] (barycentric, 2nd form)."""
    d = t[:, None] - nodes[None, :]
    exact = d == 0.0
    d = np.where(exact, 1.0, d)
    c = w[None, :] / d
    out = np.einsum("kq,kqa->ka", c, V) / c.sum(axis=1)[:, None]
    hit = exact.any(axis=1)
    if hit.any():
        out[hit] = V[hit, np.argmax(exact[hit], axis=1)]
    return out


class _CsrPattern(NamedTuple):
    """Data order (permutation of the assembled entries), column indices and row pointers."""

    order: np.ndarray
    cols: np.ndarray
    indptr: np.ndarray


def _csr_pattern(N: int, m: int, n: int) -> _CsrPattern:
    """CSR structure of the collocation Jacobian: N intervals, degree m, state dimension n."""
    j, i, k, a, b = np.meshgrid(np.arange(N), np.arange(m), np.arange(m + 1), np.arange(n),
                                np.arange(n), indexing="ij")
    rows = ((j * m + i) * n + a).ravel()
    cols = ((j * m + k) * n + b).ravel()
    nu = n * (N * m + 1)
    pr = N * m * n + np.arange(n)
    rows = np.concatenate([rows, pr, pr])
    cols = np.concatenate([cols, nu - n + np.arange(n), np.arange(n)])
    order = np.lexsort((cols, rows))
    return _CsrPattern(order, cols[order], np.searchsorted(rows[order], np.arange(nu + 1)))


class Collocation:
    """Orthogonal collocation with NTST intervals and degree m (m Gauss points).

    mesh: optional interval boundaries (NTST+1,) in [0, 1]; default uniform.
    """

    sparse = True

    def __init__(self, ntst: int = 40, m: int = 6, mesh: np.ndarray | None = None,
                 extrema_samples_per_interval: int = 8):
        self.m = int(m)
        if mesh is not None:
            mesh = np.asarray(mesh, dtype=float)
            if mesh[0] != 0.0 or mesh[-1] != 1.0 or np.any(np.diff(mesh) <= 0):
                raise ValueError("mesh must increase from 0 to 1")
            self.ntst = len(mesh) - 1
        else:
            self.ntst = int(ntst)
            mesh = np.linspace(0.0, 1.0, self.ntst + 1)
        self.mesh = mesh
        self.h = np.diff(mesh)
        self.name = f"collocation(ntst={self.ntst}, m={self.m})"
        self._es = int(extrema_samples_per_interval)
        m = self.m
        self.tau = np.linspace(0.0, 1.0, m + 1)                 # local node positions
        zg, _ = leggauss(m)
        self.zg = 0.5 * (zg + 1.0)                             # Gauss points in (0, 1)
        self.L, self.Ld = _lagrange(self.tau, self.zg)
        self.bw, self.D = _bary(self.tau)
        # global positions of nodes and collocation points
        self.s_nodes = np.append((mesh[:-1, None] + self.h[:, None] * self.tau[None, :-1]).ravel(), 1.0)
        self.s_coll = (mesh[:-1, None] + self.h[:, None] * self.zg[None, :]).ravel()
        self._patterns: dict = {}
        self.bordered = BorderedPattern()  # index arrays of the bordered Newton systems (palc, folds)

    # -- sparse pattern -----------------------------------------------------------------------
    def _pattern(self, n) -> "_CsrPattern":
        """CSR structure of Ju for state dimension n (a pure function of the mesh, m and n).

        Memoised per n in ``self._patterns``: the one mutable member, a cache that can only
        return what a fresh computation would (the object's results never depend on calls).
        """
        pat = self._patterns.get(n)
        if pat is None:
            pat = self._patterns[n] = _csr_pattern(self.ntst, self.m, n)
        return pat

    # -- helpers -------------------------------------------------------------------------------
    def _split(self, u, n):
        """Node array (N, m+1, n) per interval (shared ends duplicated)."""
        Xn = u.reshape(-1, n)
        N, m = self.ntst, self.m
        idx = np.arange(N)[:, None] * m + np.arange(m + 1)[None, :]
        return Xn[idx]

    def unknowns_from_orbit(self, problem, orbit, p) -> np.ndarray:
        """u from a callable s (k,) -> (k, n), or from an initial state x(0) (n,) (integrated)."""
        if not callable(orbit):
            x0 = np.asarray(orbit, dtype=float).reshape(-1)
            if x0.size == problem.n * (self.ntst * self.m + 1):
                return x0.copy()
            from .shooting import Shooting
            sh = Shooting(rtol=1e-12, atol=1e-14)
            orbit = (lambda s, x0=x0: sh.orbit(problem, x0, p, s))
        X = np.asarray(orbit(self.s_nodes[:-1]), dtype=float).reshape(-1, problem.n)
        return np.concatenate([X, X[:1]]).ravel()

    def evaluate(self, problem, u, p, ipars: Sequence[int], jac: bool = True) -> Linearisation:
        n, N, m = problem.n, self.ntst, self.m
        Xj = self._split(u, n)                                       # (N, m+1, n)
        Xc = np.einsum("ik,jka->jia", self.L, Xj)                   # (N, m, n) at Gauss pts
        dXc = np.einsum("ik,jka->jia", self.Ld, Xj) / self.h[:, None, None]
        ip = list(ipars)
        if not jac:
            g = problem.g_many(self.s_coll, Xc.reshape(-1, n), p)
            F = np.concatenate([(dXc.reshape(-1, n) - g).ravel(), Xj[-1, -1] - Xj[0, 0]])
            if not np.all(np.isfinite(F)):
                raise FloatingPointError("non-finite collocation residual")
            return Linearisation(F)
        g, A, gp = problem.g_jac_many(self.s_coll, Xc.reshape(-1, n), p, ip)
        F = np.concatenate([(dXc.reshape(-1, n) - g).ravel(), Xj[-1, -1] - Xj[0, 0]])
        if not (np.all(np.isfinite(F)) and np.all(np.isfinite(A))):
            raise FloatingPointError("non-finite collocation residual/Jacobian")
        A = A.reshape(N, m, n, n)
        # blocks[j, i, k] = Ld[i,k]/h_j I - L[i,k] A(j,i)   (N, m, m+1, n, n)
        blocks = ((self.Ld[None, :, :, None, None] / self.h[:, None, None, None, None])
                  * np.eye(n)[None, None, None] - self.L[None, :, :, None, None]
                  * A[:, :, None, :, :])
        pat = self._pattern(n)
        data = np.concatenate([blocks.ravel(), np.ones(n), -np.ones(n)])[pat.order]
        nu = n * (N * m + 1)
        Ju = sp.csr_matrix((data, pat.cols, pat.indptr), shape=(nu, nu))
        Jp = np.zeros((nu, len(ip)))
        Jp[:N * m * n] = -gp.reshape(N * m * n, len(ip))

        def mono(blocks=blocks):
            # condensation: [B_rest] [x_int; x_end] = -B_first x_start  ->  T_j (N, n, n)
            B = blocks.transpose(0, 1, 3, 2, 4).reshape(N, m * n, (m + 1) * n)
            return chain_product(-np.linalg.solve(B[:, :, n:], B[:, :, :n])[:, -n:, :])

        return Linearisation(F, Ju, Jp, mono, self.bordered)

    def weights(self, problem, u) -> np.ndarray:
        """Trapezoidal weights on the nodes (sum 1 per component): <u,u> ~ int |x|^2 ds."""
        n = problem.n
        w = np.zeros(self.ntst * self.m + 1)
        hn = np.repeat(self.h / self.m, self.m)
        w[:-1] += 0.5 * hn
        w[1:] += 0.5 * hn
        return np.repeat(w, n)

    def state0(self, problem, u) -> np.ndarray:
        return u[:problem.n].copy()

    def _poly(self, problem, u):
        """Piecewise interpolants x(s), x'(s), x''(s), each s (k,) -> (k, n)."""
        n = problem.n
        Xj = self._split(u, n)                                       # (N, m+1, n)
        dX = np.einsum("qk,jka->jqa", self.D, Xj)                    # node values of p'
        d2X = np.einsum("qk,jka->jqa", self.D, dX)

        def locate(s):
            s = np.mod(np.asarray(s, dtype=float), 1.0)
            j = np.clip(np.searchsorted(self.mesh, s, side="right") - 1, 0, self.ntst - 1)
            return j, np.clip((s - self.mesh[j]) / self.h[j], 0.0, 1.0)

        def x_of_s(s):
            j, t = locate(s)
            return _bary_eval(self.tau, self.bw, t, Xj[j])

        def dx_of_s(s):
            j, t = locate(s)
            return _bary_eval(self.tau, self.bw, t, dX[j]) / self.h[j][:, None]

        def d2x_of_s(s):
            j, t = locate(s)
            return _bary_eval(self.tau, self.bw, t, d2X[j]) / self.h[j][:, None] ** 2

        return x_of_s, dx_of_s, d2x_of_s

    def orbit(self, problem, u, p, s) -> np.ndarray:
        """States at scaled times s (k,) -> (k, n) (collocation polynomials)."""
        return self._poly(problem, u)[0](s)

    def extrema(self, problem, u, p):
        """(max (n,), min (n,)) of the collocation polynomials over one period."""
        x_of_s, dx_of_s, d2x_of_s = self._poly(problem, u)
        t = (np.arange(self._es) + 0.5) / self._es
        s = (self.mesh[:-1, None] + self.h[:, None] * t[None, :]).ravel()
        return orbit_extrema(x_of_s, dx_of_s, s, d2x_of_s=d2x_of_s)
