"""The linear solve of one Newton step on a period map, and the multipliers it leaves behind
(rom.continuation.newton_krylov's loop calls one of these; its module docstring has the method).

* :class:`ArnoldiStep` - GMRES, one finite-difference product (one period) after another;
  multipliers: Ritz values of the last step's Arnoldi relation;
* :class:`BlockStep` - block GMRES, ``width`` independent products per round
  (rom.continuation.block_krylov), the start block seeded with the previous step's leading
  Ritz vectors, whose products are computed in the same batch as the trial's period;
* :class:`PreconditionedStep` - GMRES right-preconditioned by (I - M_est)^-1, M_est a dense
  estimate of the monodromy (:class:`MonodromyEstimate`, e.g. a closed-form linear monodromy),
  made exact on every step's Krylov space, with a trust bound on the near-fold direction.
"""

from __future__ import annotations

import math

import numpy as np

from .batch import evaluate_many
from .block_krylov import Subspace, block_gmres, leading_directions, subspace_ritz
from .krylov import arnoldi, arnoldi_extend, gmres, ritz_multipliers, ritz_pairs

#: largest difference between the leading Krylov multiplier and its central-difference check
#: (step 10x the Newton products'): 3x the ~1e-5 accuracy of a finite-difference Arnoldi
#: multiplier; a larger one means the Newton products carried the map's noise (newton_krylov)
MULTIPLIER_CHECK_TOL = 3e-5


class MapFailed(Exception):
    """The map returned a non-ok outcome during a product (caught by the orbit solver)."""

    def __init__(self, outcome: str):
        super().__init__(outcome)
        self.outcome = outcome


class Counter:
    """Wraps the map: counts evaluations (``count``) and rounds of ``width`` parallel ones
    (``rounds``, the wall-time unit), raises MapFailed on a failed evaluation."""

    def __init__(self, fmap, width: int = 1):
        self.fmap, self.count, self.rounds, self.width = fmap, 0, 0, max(1, int(width))

    def __call__(self, x: np.ndarray):
        self.count += 1
        self.rounds += 1
        return self._checked(self.fmap(x))

    def many(self, xs) -> list:
        """Independent evaluations at each x of xs (batch.evaluate_many: in parallel if the map can)."""
        self.count += len(xs)
        self.rounds += math.ceil(len(xs) / self.width)
        return [self._checked(v) for v in evaluate_many(self.fmap, [(x,) for x in xs])]

    @staticmethod
    def _checked(val):
        if val.outcome != "ok" or val.state is None:
            raise MapFailed(val.outcome or "failed")
        if not np.all(np.isfinite(val.state)):
            raise MapFailed("failed")
        return val


def scale(x: np.ndarray, px: np.ndarray) -> float:
    """State norm for relative residuals and difference steps: max(||x||, ||P(x)||) (not 0 at rest)."""
    return max(float(np.linalg.norm(x)), float(np.linalg.norm(px)), 1e-300)


def fd_product(P, x: np.ndarray, px: np.ndarray, fd_step: float, central: bool = False):
    """v -> M v by a forward (or central) difference of the map at x (P(x) = px given)."""
    xn = scale(x, px)

    def mv(v: np.ndarray) -> np.ndarray:
        vn = float(np.linalg.norm(v))
        if vn == 0.0:
            return np.zeros_like(v)
        eps = fd_step * xn / vn
        if central:   # two independent periods: one batch
            plus, minus = P.many([x + eps * v, x - eps * v])
            return (plus.state - minus.state) / (2.0 * eps)
        return (P(x + eps * v).state - px) / eps

    return mv


def fd_products(P, x: np.ndarray, px: np.ndarray, fd_step: float, vs, central: bool = False) -> list:
    """[M v for v in vs] as fd_product, all periods in one batch."""
    xn = scale(x, px)
    eps = [fd_step * xn / float(np.linalg.norm(v)) for v in vs]
    if not central:
        return [(v.state - px) / e for v, e in zip(P.many([x + e * v for e, v in zip(eps, vs)]), eps)]
    vals = [v.state for v in P.many([x + s * e * v for e, v in zip(eps, vs) for s in (1.0, -1.0)])]
    return [(vals[2 * j] - vals[2 * j + 1]) / (2.0 * eps[j]) for j in range(len(vs))]


def leading_multiplier_confirmed(P, x: np.ndarray, px: np.ndarray, mu0: complex, z: np.ndarray | None,
                                 step: float) -> bool:
    """The leading Ritz multiplier mu0 checked by central-difference products at ``step`` (10x
    the Newton products' step, so the map's noise enters 10x less) on its Ritz vector z: the
    Rayleigh quotient z^H M z must lie within MULTIPLIER_CHECK_TOL of mu0. 2 periods for a real
    pair, 4 for a complex one (real and imaginary part of z), in one batch."""
    if z is None or not np.all(np.isfinite(z)):
        return False
    zr, zi = np.real(z), np.imag(z)
    parts = fd_products(P, x, px, step, [zr, zi] if np.any(zi) else [zr], central=True)
    mz = parts[0] + (1j * parts[1] if len(parts) > 1 else 0.0)
    mu_check = complex(np.vdot(z, mz) / np.vdot(z, z))
    return bool(abs(mu_check - mu0) <= MULTIPLIER_CHECK_TOL)


def floquet_multipliers_arnoldi(fmap, x: np.ndarray, n_arnoldi: int = 16, n_multipliers: int = 6,
                                fd_step: float = 1e-4, start: np.ndarray | None = None,
                                px: np.ndarray | None = None, central: bool = True,
                                ritz_tol: float | None = None) -> tuple[np.ndarray, int]:
    """Dominant Floquet multipliers (largest modulus first, <= n_multipliers) of the fixed point
    x of ``fmap``: Ritz values of an ``n_arnoldi``-step Arnoldi run on the finite-difference
    monodromy, started from ``start`` (default: a fixed pseudo-random vector). Returns
    (multipliers, map evaluations).

    Central differences (default; 2 evaluations per product) with step 1e-4 of the state norm:
    truncation O(step^2) and noise / step both ~1e-8 .. 1e-5 for a map with noise ~1e-9. Near a
    fold two real multipliers come from a complex pair that has just split, and such a pair is
    sensitive to errors of the operator: on the FEM at 2 elements next to the fold,
    forward differences move the larger one by 2e-3 between steps 1e-4 and 1e-6.
    ``ritz_tol``: stop the run early, once the ``n_multipliers`` leading Ritz residuals are all
    <= ritz_tol (the space holds them: newton_krylov's RITZ_TOL; None: all n_arnoldi steps)."""
    P = fmap if isinstance(fmap, Counter) else Counter(fmap)
    c0 = P.count
    x = np.asarray(x, dtype=float)
    if px is None:
        px = P(x).state
    mv = fd_product(P, x, px, fd_step, central)
    b = start if start is not None else np.random.default_rng(12345).standard_normal(len(x))
    m = min(n_arnoldi, len(x))
    if ritz_tol is None:
        V, H, _ = arnoldi(lambda v: v - mv(v), np.asarray(b, dtype=float), m)
    else:
        def done(V, H):
            return H.shape[1] >= n_multipliers and bool(np.all(ritz_pairs(H)[1][:n_multipliers] <= ritz_tol))

        b = np.asarray(b, dtype=float)
        V, H = arnoldi_extend(lambda v: v - mv(v), (b / np.linalg.norm(b))[:, None], np.zeros((1, 0)), m, done)
    return ritz_multipliers(H, n_multipliers), P.count - c0


def krylov_multipliers(mv, V: np.ndarray, H: np.ndarray, n_mult: int, n_more: int, ritz_tol: float):
    """The ``n_mult`` leading Ritz multipliers of the Arnoldi relation (V, H) of I - M, the
    relation continued with ``mv`` (v -> M v) by at most ``n_more`` steps while one of them has a
    Ritz residual > ritz_tol. Returns (mu, rho, converged, leading Ritz vector)."""
    n = V.shape[0]
    m = min(H.shape[1] + n_more, n)

    def done(V, H):
        return bool(np.all(ritz_pairs(H)[1][:n_mult] <= ritz_tol))

    if H.shape[1] == 0 or not done(V, H):
        V, H = arnoldi_extend(lambda v: v - mv(v), V, H, m, done)
    mu, rho = ritz_pairs(H)
    k = H.shape[1]
    z = None
    if k:
        theta, Y = np.linalg.eig(H[:k, :k])
        j = int(np.argmin(np.abs((1.0 - theta) - mu[0])))
        z = V[:, :k] @ Y[:, j]
        z = z / np.linalg.norm(z)
    return mu[:n_mult], rho[:n_mult], bool(np.all(rho[:n_mult] <= ritz_tol)), z


class ArnoldiStep:
    """GMRES with one product per period (module docstring); ``krylov`` the accepted step's (V, H)."""

    def __init__(self, fd_step: float):
        self.fd_step, self.krylov, self._pending = fd_step, None, None

    def trial_points(self, xt: np.ndarray, px: np.ndarray) -> list:
        return []

    def solve(self, P, x, px, r, eta, m, final=False):
        mv = fd_product(P, x, px, self.fd_step)
        dx, Vk, Hk = gmres(lambda v: v - mv(v), r, m, eta)
        self._pending = (Vk, Hk)
        return dx

    def limit(self, x, dx):
        return dx

    def accepted(self, xt, pxt, seed_values) -> None:
        self.krylov = self._pending

    def predict(self, r: np.ndarray) -> np.ndarray | None:
        """The next Newton correction (I - M)^-1 r estimated on the accepted step's Krylov space,
        no period: the GMRES minimiser over span V_k of ||r - A dx||, A V_k = V_{k+1} H (None
        without a space)."""
        if self.krylov is None or self.krylov[1].shape[1] == 0:
            return None
        V, H = self.krylov
        y, *_ = np.linalg.lstsq(H, V.T @ r, rcond=None)
        return V[:, :H.shape[1]] @ y

    def ritz(self, P, x, px, n_mult, n_more, ritz_tol):
        """(mu, rho, converged, leading Ritz vector) from the accepted step's data, continued at x."""
        if self.krylov is None:
            return None
        return krylov_multipliers(fd_product(P, x, px, self.fd_step), *self.krylov, n_mult, n_more, ritz_tol)


class BlockStep(ArnoldiStep):
    """Block GMRES with ``width`` products per round (module docstring). The trial's batch holds
    its period and ``width - 1`` products along the leading Ritz directions of this step (at the
    first step: fixed pseudo-random ones), which seed the next step's space."""

    def __init__(self, fd_step: float, width: int, n: int, n_mult: int = 6, seed_step: float = 1e-4):
        super().__init__(fd_step)
        self.width, self.seed_step, self.n_mult = int(width), float(seed_step), max(1, int(n_mult))
        self._trial_seeds = None
        self._dirs: list | None = None
        self._seed_dirs, self._seed_eps, self._seeds = [], 0.0, None

    def _start_directions(self, x: np.ndarray) -> list:
        """The first step's seeds: x itself (the orbit's own shape, within the dominant subspace
        of a resonant orbit), then fixed pseudo-random directions, orthonormal."""
        rnd = np.random.default_rng(12345).standard_normal((len(x), self.width - 1))
        q, _ = np.linalg.qr(np.column_stack([x, rnd[:, 1:]]) if np.any(x) else rnd)
        return [q[:, j] for j in range(self.width - 1)]

    def trial_points(self, xt, px):
        """The seed directions' perturbed starts (step fd_step max(||xt||, ||px||))."""
        if self._dirs is None:
            self._dirs = self._start_directions(xt)
        self._seed_dirs = list(self._dirs)
        self._seed_eps = self.seed_step * max(float(np.linalg.norm(xt)), float(np.linalg.norm(px)), 1e-300)
        return [xt + self._seed_eps * u for u in self._seed_dirs]

    def solve(self, P, x, px, r, eta, m, final=False):
        def apply_many(vs):
            return [v - mv for v, mv in zip(vs, fd_products(P, x, px, self.fd_step, vs))]

        dx, sub, _ = block_gmres(apply_many, r, eta, m, self.width, seeds=self._seeds)
        self._pending, self._seeds = sub, None
        mu, rho, vec = subspace_ritz(sub)
        dirs = leading_directions(vec, self.width - 1)
        if final and rho.size:   # the step is expected to converge: expand the least converged Ritz pair
            j = int(np.argmax(rho[:self.n_mult]))
            res = sub.Y @ (sub.Z.T @ vec[:, j]) - (1.0 - mu[j]) * vec[:, j]
            dirs = leading_directions(res[:, None], self.width - 1) + dirs
        self._dirs = dirs[:self.width - 1] or self._dirs
        return dx

    def accepted(self, xt, pxt, seed_values) -> None:
        self.krylov = self._pending
        sub = Subspace(len(xt))
        for u, v in zip(self._seed_dirs, seed_values):
            sub.add(u, u - (v.state - pxt) / self._seed_eps)
        self._seeds = sub
        self._trial_seeds = [(sub.Z[:, j], sub.Y[:, j]) for j in range(sub.k)]

    def predict(self, r: np.ndarray) -> np.ndarray | None:
        """As ArnoldiStep.predict, on the accepted step's block space (dx = Z y, min ||r - Y y||)."""
        if self.krylov is None or self.krylov.k == 0:
            return None
        return self.krylov.solve(r)[0]

    def ritz(self, P, x, px, n_mult, n_more, ritz_tol):
        sub = self.krylov
        if sub is None:
            return None
        for u, y in self._trial_seeds or ():   # products at x from the last trial's batch
            w = sub.orthogonal_part(u)
            if w is not None and abs(float(w @ u)) > 1.0 - 1e-8:   # outside span Z (a residual direction)
                sub.add(u, y)

        m = min(sub.k + n_more, len(x))
        mu, rho, vec = subspace_ritz(sub)
        while sub.k < m and np.any(rho[:n_mult] > ritz_tol):
            # expand along the Ritz residuals (A - theta) z of the unconverged leading pairs,
            # worst first: orthogonal to Z, they are the Krylov directions those pairs lack
            bad = [j for j in np.argsort(-rho[:n_mult], kind="stable") if rho[j] > ritz_tol]
            res = np.column_stack([sub.Y @ (sub.Z.T @ vec[:, j]) - (1.0 - mu[j]) * vec[:, j] for j in bad])
            block = []
            for d in leading_directions(res, min(self.width, m - sub.k)):
                w = sub.orthogonal_part(d, block)
                if w is not None:
                    block.append(w)
            if not block:
                break
            for z, y in zip(block, fd_products(P, x, px, self.fd_step, block)):
                sub.add(z, z - y)
            mu, rho, vec = subspace_ritz(sub)
        return mu[:n_mult], rho[:n_mult], bool(np.all(rho[:n_mult] <= ritz_tol)), (vec[:, 0] if vec.size else None)


class MonodromyEstimate:
    """A dense estimate M_est (N, N) of the monodromy used as the right preconditioner
    (I - M_est)^-1 of the Newton system; ``trust``: largest component of a Newton step along
    M_est's slow real eigenvector (the one closest to 1 among those of modulus > 0.9), relative
    to ||x|| (None: unbounded). Near a fold that component grows like 1 / (1 - mu)."""

    def __init__(self, m_est: np.ndarray, trust: float | None = None):
        self.m = np.array(m_est, dtype=float)
        self.trust = trust

    def inverse(self) -> np.ndarray:
        return np.linalg.inv(np.eye(self.m.shape[0]) - self.m)

    def update(self, W: np.ndarray, MW: np.ndarray) -> None:
        """Make M_est exact on span W (N, k), M W = MW known: rank-k correction."""
        self.m = self.m + (MW - self.m @ W) @ np.linalg.pinv(W)

    def slow_pair(self):
        """(mu, unit right eigenvector w, left eigenvector l with l.w = 1) or None."""
        mu, vec = np.linalg.eig(self.m)
        real = [k for k in range(len(mu)) if abs(mu[k].imag) < 1e-9 and abs(mu[k]) > 0.9]
        if not real:
            return None
        k = min(real, key=lambda j: abs(1.0 - mu[j].real))
        w = np.real(vec[:, k])
        w = w / np.linalg.norm(w)
        left = np.real(np.linalg.solve(vec.T, np.eye(len(mu))[:, k]))   # row k of vec^-1
        return float(mu[k].real), w, left / (left @ w)

    def limit(self, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
        slow = self.slow_pair() if self.trust is not None else None
        if slow is None:
            return dx
        _, w, left = slow
        s = float(left @ dx)
        bound = self.trust * float(np.linalg.norm(x))
        return dx + (math.copysign(bound, s) - s) * w if abs(s) > bound else dx

    def leading_directions(self, p: int) -> np.ndarray:
        """Orthonormal (N, <= p) span of M_est's leading eigenvectors (real and imaginary parts)."""
        ev, vec = np.linalg.eig(self.m)
        cols = []
        for k in np.argsort(-np.abs(ev), kind="stable"):
            if ev[k].imag < 0:          # a conjugate: its pair's real and imaginary parts are in already
                continue
            for part in (np.real(vec[:, k]), np.imag(vec[:, k])):
                if np.any(part) and len(cols) < p:
                    cols.append(part)
            if len(cols) >= p:
                break
        return np.linalg.qr(np.column_stack(cols))[0]


class PreconditionedStep(ArnoldiStep):
    """GMRES on (I - M)(I - M_est)^-1 (the Newton step unchanged), M_est updated on each step's
    Krylov space W = (I - M_est)^-1 V_k: M W = W - V_{k+1} H (the products are in hand)."""

    def __init__(self, fd_step: float, estimate: MonodromyEstimate):
        super().__init__(fd_step)
        self.estimate = estimate

    def solve(self, P, x, px, r, eta, m, final=False):
        pre = self.estimate.inverse()
        mv = fd_product(P, x, px, self.fd_step)
        y, V, H = gmres(lambda v: (lambda u: u - mv(u))(pre @ v), r, m, eta)
        k = H.shape[1]
        if k:
            W = pre @ V[:, :k]
            self.estimate.update(W, W - V[:, :k + 1] @ H)
        return pre @ y

    def limit(self, x, dx):
        return self.estimate.limit(x, dx)

    def predict(self, r):
        return None

    def ritz(self, P, x, px, n_mult, n_more, ritz_tol):
        """Rayleigh-Ritz of M on the span Q of M_est's n_mult leading eigenvectors: n_mult
        forward products in one batch, S = Q^T M Q; no Ritz residuals (rho empty)."""
        Q = self.estimate.leading_directions(n_mult)
        MQ = np.column_stack(fd_products(P, x, px, self.fd_step, [Q[:, j] for j in range(Q.shape[1])]))
        theta, Y = np.linalg.eig(Q.T @ MQ)
        o = np.argsort(-np.abs(theta), kind="stable")
        z = Q @ Y[:, o[0]]
        return theta[o], np.zeros(0), False, z / np.linalg.norm(z)
