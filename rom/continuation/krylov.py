"""Arnoldi's process and GMRES written out (Saad & Schultz 1986; modified Gram-Schmidt with one
re-orthogonalisation pass), because the orbit solvers need the Arnoldi basis V and the
Hessenberg matrix H afterwards (scipy's gmres does not return them), and the Ritz pairs of
that relation (rom.continuation.newton_krylov's module docstring).
"""

from __future__ import annotations

import numpy as np

__all__ = ["arnoldi", "arnoldi_extend", "gmres", "ritz_pairs", "ritz_multipliers"]


def arnoldi(matvec, b: np.ndarray, m: int, tol: float = 0.0):
    """Modified Gram-Schmidt Arnoldi: V (N, k+1), H (k+1, k) with A V_k = V_{k+1} H, k <= m;
    stops early at a (near) breakdown or once the GMRES residual estimate is <= tol ||b||."""
    beta = float(np.linalg.norm(b))
    if beta == 0.0:
        return np.zeros((len(b), 1)), np.zeros((1, 0)), beta
    V = (np.asarray(b, dtype=float) / beta)[:, None]

    def gmres_done(V, H):
        k = H.shape[1]
        e1 = np.zeros(k + 1)
        e1[0] = beta
        y, *_ = np.linalg.lstsq(H, e1, rcond=None)
        return bool(np.linalg.norm(e1 - H @ y) <= tol * beta)

    V, H = arnoldi_extend(matvec, V, np.zeros((1, 0)), m, gmres_done if tol > 0.0 else None)
    return V, H, beta


def arnoldi_extend(matvec, V: np.ndarray, H: np.ndarray, m: int, done=None):
    """Continue the Arnoldi relation A V_k = V_{k+1} H (V (N, k+1), H (k+1, k)) to at most m
    columns of H; ``done(V, H)`` -> True ends it early; so does a (near) breakdown (then the last
    column of V is zero and h_{k+1,k} ~ 0: span V_k is invariant)."""
    k0 = H.shape[1]
    if k0 >= m or (k0 > 0 and not np.any(V[:, -1])):
        return V, H
    n = V.shape[0]
    Vn = np.zeros((n, m + 1))
    Hn = np.zeros((m + 1, m))
    Vn[:, :k0 + 1], Hn[:k0 + 1, :k0] = V, H
    scale = max(float(np.max(np.abs(H))) if H.size else 0.0, 1.0)
    k = k0
    for k in range(k0 + 1, m + 1):
        w = matvec(Vn[:, k - 1])
        for _ in range(2):  # modified Gram-Schmidt, one re-orthogonalisation pass
            for i in range(k):
                c = Vn[:, i] @ w
                Hn[i, k - 1] += c
                w = w - c * Vn[:, i]
        Hn[k, k - 1] = np.linalg.norm(w)
        if Hn[k, k - 1] <= 1e-14 * scale:
            break
        Vn[:, k] = w / Hn[k, k - 1]
        if done is not None and done(Vn[:, :k + 1], Hn[:k + 1, :k]):
            break
    return Vn[:, :k + 1], Hn[:k + 1, :k]


def gmres(matvec, b: np.ndarray, m: int, tol: float):
    """GMRES(m) without restart: x minimising ||b - A x|| over the Krylov space; also V, H."""
    V, H, beta = arnoldi(matvec, b, m, tol)
    k = H.shape[1]
    if k == 0:
        return np.zeros_like(b), V, H
    e1 = np.zeros(k + 1)
    e1[0] = beta
    y, *_ = np.linalg.lstsq(H, e1, rcond=None)
    return V[:, :k] @ y, V, H


def ritz_multipliers(H: np.ndarray, n_mult: int) -> np.ndarray:
    """Ritz values of M from the Arnoldi relation of A = I - M: mu = 1 - eig(H_k), largest
    modulus first."""
    return ritz_pairs(H)[0][:n_mult]


def ritz_pairs(H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mu, rho) of the Arnoldi relation A V_k = V_{k+1} H (H (k+1, k)) of A = I - M: the Ritz
    multipliers mu = 1 - theta (k,), largest modulus first, and their Ritz residuals
    rho = ||A V_k y - theta V_k y|| = |h_{k+1,k}| |e_k^T y| (unit y; module docstring)."""
    k = H.shape[1]
    if k == 0:
        return np.zeros(0, complex), np.zeros(0)
    theta, Y = np.linalg.eig(H[:k, :k])
    Y = Y / np.linalg.norm(Y, axis=0)
    rho = np.abs(H[k, k - 1]) * np.abs(Y[k - 1, :]) if H.shape[0] > k else np.zeros(k)
    mu = 1.0 - theta
    order = np.argsort(-np.abs(mu), kind="stable")
    return mu[order], rho[order]
