"""Certified upper bounds on the norm of the Coriolis tensor at a configuration: what the
bounds' search prunes with before its local refinement of c (paper P3)."""

from __future__ import annotations

import numpy as np


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(norm > 0, norm, 1.0)


def _top_eig(gram: np.ndarray, count: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Largest eigenvalues (clipped at 0) and eigenvectors of a batch of symmetric Gram
    matrices: singular values squared and vectors, without a full SVD."""
    w, V = np.linalg.eigh(gram)
    return np.maximum(w[:, ::-1][:, :count], 0.0), V[:, :, ::-1][:, :, :count]


def tensor_norm(
    T: np.ndarray,
    x0: np.ndarray | None = None,
    random_starts: int = 4,
    svd_starts: int = 3,
    tol: float = 1e-12,
    max_iter: int = 300,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spectral norm max ||sum_k x_k T[..., k] y|| over unit x, y, for a batch T (S, n, n, n).

    The higher-order power method (alternating x, y, z updates, each a contraction) finds local
    maxima; it runs from several starts (``x0`` if given, else the e_k with the largest slice;
    the top ``svd_starts`` singular vectors of the x-unfolding; ``random_starts`` seeded random
    directions) and keeps the best, a lower bound that is the exact norm at a local maximum.
    The smallest spectral norm of the unfoldings is a certified upper bound.
    Returns (lower, maximizing x, upper).
    """
    lower, x, upper, _, _ = power_method(T, x0, random_starts, svd_starts, tol, max_iter, seed)
    return lower, x, upper


def power_method(
    T, x0=None, random_starts=4, svd_starts=3, tol=1e-12, max_iter=300, seed=0, upper=True
):
    """:func:`tensor_norm`, also returning the maximizing y and z (and no upper bound, None,
    unless ``upper``). Every contraction is one batched matrix product over a reshaped T
    (n^2 x n per sample)."""
    S, n = T.shape[0], T.shape[1]
    by_k = T.reshape(S, n * n, n)  # (i, j) x k: contracting x
    bound = u_x = None
    if upper or svd_starts or x0 is None:
        unfold_x = np.ascontiguousarray(np.moveaxis(T, 3, 1)).reshape(S, n, n * n)
        sx, u_x = _top_eig(unfold_x @ unfold_x.transpose(0, 2, 1), max(1, min(svd_starts, n)))
        if x0 is None:
            x0 = np.eye(n)[np.argmax(np.linalg.norm(unfold_x, axis=2), axis=1)]
    if upper:
        unfold_z = T.reshape(S, n, n * n)
        sz, _ = _top_eig(unfold_z @ unfold_z.transpose(0, 2, 1))
        bound = np.sqrt(np.minimum(sx[:, 0], sz[:, 0]))
    rng = np.random.default_rng(seed)
    starts = [np.asarray(x0, float).reshape(S, n)]
    starts += [u_x[:, :, i] for i in range(min(svd_starts, n))]
    starts += [_unit(rng.standard_normal((S, n))) for _ in range(random_starts)]
    best = np.full(S, -1.0)
    best_x, best_y, best_z = np.zeros((S, n)), np.zeros((S, n)), np.zeros((S, n))
    for x in starts:
        A = (by_k @ x[:, :, None]).reshape(S, n, n)
        y = _top_eig(A.transpose(0, 2, 1) @ A)[1][:, :, 0]
        value = np.zeros(S)
        z = y
        for _ in range(max_iter):
            z = _unit((A @ y[:, :, None])[:, :, 0])
            y = _unit((A.transpose(0, 2, 1) @ z[:, :, None])[:, :, 0])
            zy = (z[:, :, None] * y[:, None, :]).reshape(S, 1, n * n)
            g = (zy @ by_k)[:, 0, :]
            new = np.linalg.norm(g, axis=1)
            x = _unit(g)
            A = (by_k @ x[:, :, None]).reshape(S, n, n)
            done = np.all(new - value <= tol * np.maximum(new, 1.0))
            value = new
            if done:
                break
        better = value > best
        best = np.where(better, value, best)
        best_x = np.where(better[:, None], x, best_x)
        best_y = np.where(better[:, None], y, best_y)
        best_z = np.where(better[:, None], z, best_z)
    return best, best_x, bound, best_y, best_z
