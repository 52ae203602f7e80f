"""Block GMRES for the Newton step of a period map whose products come in batches
(docs/fem-model.md, "Parallel periods"; O'Leary, Linear Algebra Appl. 29 (1980) 293 for block
Krylov spaces, Saad, Iterative Methods for Sparse Linear Systems, 2nd ed. 2003, sec. 6.12).

A finite-difference product A v = v - M v costs one period; the periods of one batch are
independent (rom.continuation.batch), so ``width`` of them take the wall time of one. GMRES on
A dx = r builds its Krylov space one product after another; the block version here expands
``width`` directions per round:

* the space Z (N, k) is kept orthonormal with its products Y = A Z (N, k); the step is
  dx = Z y, y = argmin ||r - Y y|| (the GMRES minimal residual over span Z);
* the directions still to expand form a queue: r first, then the start block's products
  (``seeds``: directions whose products are already known, e.g. the previous Newton step's
  leading Ritz vectors, computed in the same batch as the base period), then every new product
  in the order it was made. Each round takes the next ``width`` of them, orthogonalised against
  Z (two Gram-Schmidt passes), and computes their products in one batch. With ``width`` 1 and no
  seeds this is Arnoldi's process, r, A v1, A v2, ..., i.e. plain GMRES;
* Ritz pairs of A on span Z (Rayleigh-Ritz, G = Z^T Y): theta, g; Ritz residual
  rho = ||Y g - theta Z g|| (unit g), the Floquet multipliers mu = 1 - theta.

On a map whose monodromy has p multipliers well away from 0 and the rest near 0 (the FEM: 8 of
modulus 0.3 .. 1, then <= 1e-4), a space holding r and the dominant invariant subspace solves
the step: plain GMRES needs ~p + 2 products in sequence, the block version ~(p + 2) / width
rounds once the start block has ``width`` directions.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Subspace", "block_gmres", "expand", "subspace_ritz", "leading_directions"]

#: a direction whose part orthogonal to Z is below this fraction of its norm adds nothing
#: (breakdown: span Z is invariant to working accuracy)
BREAKDOWN = 1e-12


class Subspace:
    """Orthonormal directions Z (N, k) with their products Y = A Z (N, k)."""

    def __init__(self, n: int):
        self.Z = np.zeros((n, 0))
        self.Y = np.zeros((n, 0))
        self.queue: list = []     # directions still to expand (module docstring)

    @property
    def k(self) -> int:
        return self.Z.shape[1]

    def orthogonal_part(self, v: np.ndarray, block=()) -> np.ndarray | None:
        """v minus its projection on Z and on the unit vectors ``block`` (two passes), unit
        length; None when it vanishes (BREAKDOWN)."""
        v = np.asarray(v, dtype=float)
        nv = float(np.linalg.norm(v))
        if nv == 0.0 or not np.all(np.isfinite(v)):
            return None
        w = v.copy()
        basis = [self.Z[:, i] for i in range(self.k)] + list(block)
        for _ in range(2):
            for b in basis:
                w = w - (b @ w) * b
        nw = float(np.linalg.norm(w))
        return w / nw if nw > BREAKDOWN * nv else None

    def add(self, z: np.ndarray, y: np.ndarray) -> None:
        self.Z = np.column_stack([self.Z, z])
        self.Y = np.column_stack([self.Y, y])

    def solve(self, r: np.ndarray) -> tuple[np.ndarray, float]:
        """(dx = Z y, ||r - Y y||) with y minimising the residual."""
        if self.k == 0:
            return np.zeros_like(r), float(np.linalg.norm(r))
        y, *_ = np.linalg.lstsq(self.Y, r, rcond=None)
        return self.Z @ y, float(np.linalg.norm(r - self.Y @ y))


def expand(sub: Subspace, apply_many, width: int, m: int, done, max_rounds: int | None = None) -> int:
    """Rounds of ``width`` products (module docstring) from the queue ``sub.queue`` until
    ``done(sub)``, m directions, an empty queue or ``max_rounds``; returns the rounds made."""
    rounds = 0
    while sub.k < m and not done(sub) and (max_rounds is None or rounds < max_rounds):
        block = []
        while sub.queue and len(block) < width and sub.k + len(block) < m:
            w = sub.orthogonal_part(sub.queue.pop(0), block)
            if w is not None:
                block.append(w)
        if not block:
            break
        products = apply_many(block)
        rounds += 1
        for z, y in zip(block, products):
            sub.add(z, y)
            sub.queue.append(y)
    return rounds


def block_gmres(apply_many, r: np.ndarray, tol: float, m: int, width: int, seeds: Subspace | None = None):
    """dx minimising ||r - A dx|| over the block Krylov space of the module docstring, stopped
    once ||r - A dx|| <= tol ||r|| or at m directions. ``apply_many(list of unit (N,) vectors)
    -> list of A v`` (one batch per round); ``seeds``: a Subspace whose products are known (used
    and extended in place). Returns (dx, subspace, rounds)."""
    sub = seeds if seeds is not None else Subspace(len(r))
    beta = float(np.linalg.norm(r))
    if beta == 0.0:
        return np.zeros_like(r), sub, 0
    sub.queue = [np.asarray(r, dtype=float)] + [sub.Y[:, i] for i in range(sub.k)] + sub.queue
    rounds = expand(sub, apply_many, width, m, lambda s: s.solve(r)[1] <= tol * beta)
    return sub.solve(r)[0], sub, rounds


def subspace_ritz(sub: Subspace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ritz pairs of A on span Z: (mu = 1 - theta (k,), largest modulus first; rho (k,);
    unit Ritz vectors Z g (N, k), complex)."""
    if sub.k == 0:
        return np.zeros(0, complex), np.zeros(0), np.zeros((sub.Z.shape[0], 0), complex)
    theta, g = np.linalg.eig(sub.Z.T @ sub.Y)
    g = g / np.linalg.norm(g, axis=0)
    rho = np.linalg.norm(sub.Y @ g - (sub.Z @ g) * theta, axis=0)
    mu = 1.0 - theta
    order = np.argsort(-np.abs(mu), kind="stable")
    vec = sub.Z @ g[:, order]
    return mu[order], rho[order], vec / np.linalg.norm(vec, axis=0)


def leading_directions(vectors: np.ndarray, count: int) -> list[np.ndarray]:
    """Up to ``count`` orthonormal real directions spanning the leading Ritz vectors (N, k)
    (complex ones by their real and imaginary parts, a conjugate skipped)."""
    out: list[np.ndarray] = []
    tmp = Subspace(vectors.shape[0])
    for j in range(vectors.shape[1]):
        if len(out) >= count:
            break
        v = vectors[:, j]
        if np.any(v.imag) and j > 0 and np.allclose(v, np.conj(vectors[:, j - 1])):
            continue
        for part in (v.real, v.imag):
            w = tmp.orthogonal_part(part, out) if np.any(part) else None
            if w is not None and len(out) < count:
                out.append(w)
    return out
