"""The rigidity matrix R(φ) and its numerical rank (docs/model.md §1), in any dimension d.

A framework of n agents in R^d has d(d+1)/2 trivial motions (d translations and d(d−1)/2
rotations), so it is infinitesimally rigid iff rank R = dn − d(d+1)/2 ([D11]; 2n − 3 in
the plane, 3n − 6 in space).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

#: The dimension of the graphs built and certified today: the Henneberg families, Laman's
#: count with its pebble game, and the peel of degree-2 vertices are the plane's.
PLANE = 2


def trivial_motions(d: int) -> int:
    """d(d+1)/2: the rigid motions of R^d (3 in the plane, 6 in space)."""
    return d * (d + 1) // 2


def count_label(d: int) -> str:
    """The rigid count's name in R^d: "2n-3" in the plane, "3n-6" in space."""
    return f"{d}n-{trivial_motions(d)}"


def rigid_rank(n: int, d: int) -> int:
    """dn − d(d+1)/2: the rank of R of an infinitesimally rigid framework of n ≥ d agents,
    and the edge count of a minimally rigid graph."""
    return d * n - trivial_motions(d)


def rigidity_matrix(pos: np.ndarray, edges: np.ndarray) -> sp.csr_matrix:
    """R(φ) [l, dn]: row e = (φ_i − φ_j)ᵀ in the d columns of i, −(φ_i − φ_j)ᵀ in those of j.

    ``pos`` is [n, d] (m), ``edges`` [l, 2] 0-based (each row an edge's two ends).
    """
    (n, d), l = pos.shape, edges.shape[0]
    i, j = edges[:, 0], edges[:, 1]
    diff = pos[i] - pos[j]  # [l, d]
    axis = np.arange(d)
    rows = np.repeat(np.arange(l), 2 * d)
    cols = np.concatenate([d * i[:, None] + axis, d * j[:, None] + axis], axis=1).ravel()
    vals = np.concatenate([diff, -diff], axis=1).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(l, d * n))


#: Frameworks with dn at most this take the dense SVD of R (exact singular values).
DENSE_COLUMNS = 1200
#: The sparse path squares R (RᵀR), so it resolves σ_{dn−d(d+1)/2}/σ_max only above about
#: √ of this many float64 epsilons.
SPARSE_RESOLUTION = 1e3 * np.finfo(float).eps


@dataclass(frozen=True)
class RankResult:
    """The numerical rank of R(φ) [l, dn], judged on its own singular values.

    rank = #{σ_k > tol · σ_max}. With k = dn − d(d+1)/2 (`rigid_rank`), a framework is
    infinitesimally rigid iff rank = k (for any edge count), and its rows are independent
    iff rank = l. Its conditioning is σ_k/σ_max: the smallest singular value of the
    non-trivial part (R always has the d(d+1)/2 trivial motions in its null space) against
    the largest; the field's name says 2n − 3, the plane's k, and ``describe`` says the
    framework's own (`count_label`). None means the method could not decide.
    """

    method: str  #: "dense SVD of R" or "sparse eigenvalues of RᵀR"
    rank: int | None  #: the numerical rank (dense SVD only)
    sigma_max: float
    sigma_2n3: float  #: the k-th largest singular value, k = `rigid_rank` (0 when l < k)
    tol: float  #: `graph.rigidity_tol`
    infinitesimally_rigid: bool | None
    independent_rows: bool | None
    d: int = PLANE  #: the framework's dimension

    @property
    def conditioning(self) -> float:
        """σ_k/σ_max, k = dn − d(d+1)/2 (0 for an under-braced framework)."""
        return self.sigma_2n3 / self.sigma_max if self.sigma_max > 0 else 0.0

    def describe(self) -> str:
        """One line: the compared quantity and the verdict."""
        rank = f"rank {self.rank}, " if self.rank is not None else ""
        verdict = {True: "rigid", False: "flexible", None: "not resolved"}[
            self.infinitesimally_rigid]
        return (f"{rank}sigma_{count_label(self.d)}/sigma_max = {self.conditioning:.3g} vs "
                f"graph.rigidity_tol = {self.tol:g} ({self.method}): {verdict}")


def rigidity_rank(pos: np.ndarray, edges: np.ndarray, tol: float) -> RankResult:
    """The rank of R at ``pos`` [n, d]: dense SVD up to `DENSE_COLUMNS` columns, else the
    smallest eigenvalues of the sparse RᵀR [dn, dn] by shift-invert (which squares the
    singular values, so it decides only above `SPARSE_RESOLUTION`)."""
    (n, d), l = pos.shape, edges.shape[0]
    r = rigidity_matrix(pos, edges)
    k, trivial = rigid_rank(n, d), trivial_motions(d)
    if d * n <= DENSE_COLUMNS:
        sigma = np.linalg.svd(r.toarray(), compute_uv=False)
        smax = float(sigma[0]) if sigma.size else 0.0
        s_k = float(sigma[k - 1]) if sigma.size >= k else 0.0
        rank = int((sigma > tol * smax).sum())
        return RankResult("dense SVD of R", rank, smax, s_k, tol, rank == k, rank == l, d)
    # σ_k² is the smallest eigenvalue of R Rᵀ [l, l] when l = k (no trivial zeros there),
    # else the (trivial + 1)-th smallest of RᵀR [dn, dn] (after the trivial motions).
    gram, index = ((r @ r.T).tocsc(), 0) if l == k else ((r.T @ r).tocsc(), trivial)
    method = "sparse eigenvalues of R Rᵀ" if l == k else "sparse eigenvalues of RᵀR"
    try:
        # σ_max to 1e-4 is plenty for a ratio; the top of the spectrum is clustered
        lam_max = float(spla.eigsh(gram, k=1, which="LA", return_eigenvectors=False,
                                   tol=1e-4, maxiter=5000)[0])
        low = np.sort(spla.eigsh(gram, k=index + 1, sigma=-1e-3 * SPARSE_RESOLUTION * lam_max,
                                 which="LM", return_eigenvectors=False, maxiter=300))
    except (spla.ArpackNoConvergence, RuntimeError):
        return RankResult(method + " (no convergence)", None, float("nan"), float("nan"), tol,
                          False if l < k else None, False if l > k else None, d)
    smax = float(np.sqrt(lam_max))
    s_k = float(np.sqrt(max(low[index], 0.0))) if l >= k else 0.0
    if l < k:
        rigid: bool | None = False
    elif low[index] > SPARSE_RESOLUTION * lam_max:
        rigid = bool(s_k > tol * smax)
    else:
        rigid = None  # below what a squared method resolves in float64
    independent = False if l > k else (rigid if l == k else None)
    return RankResult(method, None, smax, s_k, tol, rigid, independent, d)
