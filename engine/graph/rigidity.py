"""The rigidity matrix R(φ) and its numerical rank (docs/model.md §1)."""

from __future__ import annotations

from dataclasses import dataclass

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


#: Frameworks with 2n at most this take the dense SVD of R (exact singular values).
DENSE_COLUMNS = 1200
#: The sparse path squares R (RᵀR), so it resolves σ_{2n−3}/σ_max only above about √ of
#: this many float64 epsilons.
SPARSE_RESOLUTION = 1e3 * np.finfo(float).eps


@dataclass(frozen=True)
class RankResult:
    """The numerical rank of R(φ) [l, 2n], judged on its own singular values.

    rank = #{σ_k > tol · σ_max}. A framework is infinitesimally rigid iff rank = 2n − 3
    (for any edge count), and its rows are independent iff rank = l. Its conditioning is
    σ_{2n−3}/σ_max: the smallest singular value of the non-trivial part (R always has the
    3 trivial motions, translations and rotation, in its null space) against the largest.
    None means the method could not decide.
    """

    method: str  #: "dense SVD of R" or "sparse eigenvalues of RᵀR"
    rank: int | None  #: the numerical rank (dense SVD only)
    sigma_max: float
    sigma_2n3: float  #: the (2n − 3)-th largest singular value (0 when l < 2n − 3)
    tol: float  #: `graph.rigidity_tol`
    infinitesimally_rigid: bool | None
    independent_rows: bool | None

    @property
    def conditioning(self) -> float:
        """σ_{2n−3}/σ_max (0 for an under-braced framework)."""
        return self.sigma_2n3 / self.sigma_max if self.sigma_max > 0 else 0.0

    def describe(self) -> str:
        """One line: the compared quantity and the verdict."""
        rank = f"rank {self.rank}, " if self.rank is not None else ""
        verdict = {True: "rigid", False: "flexible", None: "not resolved"}[
            self.infinitesimally_rigid]
        return (f"{rank}sigma_2n-3/sigma_max = {self.conditioning:.3g} vs graph.rigidity_tol "
                f"= {self.tol:g} ({self.method}): {verdict}")


def rigidity_rank(pos: np.ndarray, edges: np.ndarray, tol: float) -> RankResult:
    """The rank of R at ``pos`` [n, 2]: dense SVD up to `DENSE_COLUMNS` columns, else the
    smallest eigenvalues of the sparse RᵀR [2n, 2n] by shift-invert (which squares the
    singular values, so it decides only above `SPARSE_RESOLUTION`)."""
    n, l = pos.shape[0], edges.shape[0]
    r = rigidity_matrix(pos, edges)
    k = 2 * n - 3
    if 2 * n <= DENSE_COLUMNS:
        sigma = np.linalg.svd(r.toarray(), compute_uv=False)
        smax = float(sigma[0]) if sigma.size else 0.0
        s_k = float(sigma[k - 1]) if sigma.size >= k else 0.0
        rank = int((sigma > tol * smax).sum())
        return RankResult("dense SVD of R", rank, smax, s_k, tol, rank == k, rank == l)
    # σ_{2n−3}² is the smallest eigenvalue of R Rᵀ [l, l] when l = 2n − 3 (no trivial
    # zeros there), else the 4th smallest of RᵀR [2n, 2n] (after the 3 trivial motions).
    gram, index = ((r @ r.T).tocsc(), 0) if l == k else ((r.T @ r).tocsc(), 3)
    method = "sparse eigenvalues of R Rᵀ" if l == k else "sparse eigenvalues of RᵀR"
    try:
        # σ_max to 1e-4 is plenty for a ratio; the top of the spectrum is clustered
        lam_max = float(spla.eigsh(gram, k=1, which="LA", return_eigenvectors=False,
                                   tol=1e-4, maxiter=5000)[0])
        low = np.sort(spla.eigsh(gram, k=index + 1, sigma=-1e-3 * SPARSE_RESOLUTION * lam_max,
                                 which="LM", return_eigenvectors=False, maxiter=300))
    except (spla.ArpackNoConvergence, RuntimeError):
        return RankResult(method + " (no convergence)", None, float("nan"), float("nan"), tol,
                          False if l < k else None, False if l > k else None)
    smax = float(np.sqrt(lam_max))
    s_k = float(np.sqrt(max(low[index], 0.0))) if l >= k else 0.0
    if l < k:
        rigid: bool | None = False
    elif low[index] > SPARSE_RESOLUTION * lam_max:
        rigid = bool(s_k > tol * smax)
    else:
        rigid = None  # below what a squared method resolves in float64
    independent = False if l > k else (rigid if l == k else None)
    return RankResult(method, None, smax, s_k, tol, rigid, independent)
