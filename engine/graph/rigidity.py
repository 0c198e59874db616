"""The rigidity matrix R(φ) and the smallest eigenvalue of R Rᵀ (docs/model.md §1)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def rigidity_matrix(pos: np.ndarray, edges: np.ndarray) -> sp.csr_matrix:
    """R(φ) [l, 2n]: row e = (φ_i − φ_j)ᵀ in the columns of i, −(φ_i − φ_j)ᵀ in those of j.

    ``pos`` is [n, 2] (m), ``edges`` [l, 2] 0-based.
    """
    n, l = pos.shape[0], edges.shape[0]
    i, j = edges[:, 0], edges[:, 1]
    diff = pos[i] - pos[j]
    rows = np.repeat(np.arange(l), 4)
    cols = np.stack([2 * i, 2 * i + 1, 2 * j, 2 * j + 1], axis=1).ravel()
    vals = np.concatenate([diff, -diff], axis=1).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(l, 2 * n))


def smallest_eigenvalue_rrt(pos: np.ndarray, edges: np.ndarray) -> tuple[float, float]:
    """(smallest eigenvalue, ‖R Rᵀ‖_1) of R Rᵀ [l, l] at ``pos``; dense below 2000 edges."""
    r = rigidity_matrix(pos, edges)
    rrt = (r @ r.T).tocsc()
    norm = float(abs(rrt).sum(axis=0).max())
    return _smallest(rrt, edges.shape[0]), norm


def _smallest(rrt: sp.csc_matrix, l: int) -> float:
    if l <= 2000:
        return float(np.linalg.eigvalsh(rrt.toarray())[0])
    # Shift-invert about 0 finds the eigenvalue nearest zero; fall back to LOBPCG if singular.
    try:
        vals = spla.eigsh(rrt, k=1, sigma=0.0, which="LM", return_eigenvectors=False)
        return float(vals[0])
    except RuntimeError:
        rng = np.random.default_rng(0)
        x = rng.standard_normal((rrt.shape[0], 1))
        vals, _ = spla.lobpcg(rrt, x, largest=False, tol=1e-8, maxiter=2000)
        return float(vals[0])


