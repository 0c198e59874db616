"""The generator's rate bound (docs/model.md §7.1): above the true rate, below Gershgorin."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from engine import build_problem, load_scenario
from engine.model.generator import generator_velocity
from engine.model.stiffness import DENSE_BELOW, LANCZOS_MARGIN, laplacian_lambda_max

#: Late enough that ϱ_ij(t) = ϱ_∞ to the last digit (e^{−40} of the decay is left).
LATE = 40.0


def _jacobian_rate(prob) -> float:
    """Largest |eigenvalue| of ∂ς/∂φ [2n, 2n] at the target formation (Λ = 0) late in the
    run, by central differences of the model's generator velocity."""
    n, phi = prob.n, prob.target.copy()
    eps = 1e-7
    jac = np.empty((2 * n, 2 * n))
    for col in range(2 * n):
        plus, minus = phi.copy(), phi.copy()
        plus.flat[col] += eps
        minus.flat[col] -= eps
        hi = generator_velocity(plus, LATE, prob.edges, prob.generator)
        lo = generator_velocity(minus, LATE, prob.edges, prob.generator)
        jac[:, col] = ((hi - lo) / (2 * eps)).ravel()
    return float(np.max(np.abs(np.linalg.eigvals(jac))))


@pytest.mark.parametrize(("scenario", "extra"), [
    ("paper", {}),
    ("sheet", {"graph.n": 60}),
    ("random", {"graph.n": 60}),
    ("random", {"graph.n": 60, "generator.law": "gradient"}),
])
def test_generator_bound_lies_above_the_linearised_rate_and_below_gershgorin(scenario, extra):
    prob = build_problem(load_scenario(scenario, extra))
    stiff = prob.stiffness
    rate = _jacobian_rate(prob)
    assert rate <= stiff.generator * (1 + 1e-6)
    assert stiff.generator <= stiff.generator_gershgorin
    # the Laplacian bound is not loose: within 2× of the true rate on these graphs
    assert stiff.generator < 2.0 * rate


def _laplacian(n: int, ends: np.ndarray, w: np.ndarray) -> sp.csr_matrix:
    i, j = ends[:, 0], ends[:, 1]
    adj = sp.coo_matrix((np.r_[w, w], (np.r_[i, j], np.r_[j, i])), shape=(n, n)).tocsr()
    return (sp.diags(np.asarray(adj.sum(axis=1)).ravel()) - adj).tocsr()


@pytest.mark.parametrize("family", ["strip", "sheet", "random"])
def test_lanczos_estimate_bounds_lambda_max_from_above_within_its_margin(family):
    n = 3 * DENSE_BELOW
    prob = build_problem(load_scenario(family, {"graph.n": n}))
    e = prob.edges
    w = np.random.default_rng(1).uniform(0.5, 2.0, e.count)  # uneven weights
    exact = float(sla.eigsh(_laplacian(n, e.ends, w), k=1, which="LA", tol=1e-12)[0][0])
    est = laplacian_lambda_max(n, e.ends, w)
    assert exact <= est <= exact * LANCZOS_MARGIN * (1 + 1e-9)
    # a function of its arguments alone, bit for bit (the schedule is rebuilt on resume)
    assert laplacian_lambda_max(n, e.ends, w) == est


def test_small_graphs_take_the_exact_eigenvalue():
    # a path of 3 unit edges: eigenvalues 0, 2 − √2, 2, 2 + √2
    ends = np.array([[0, 1], [1, 2], [2, 3]])
    assert laplacian_lambda_max(4, ends, np.ones(3)) == pytest.approx(2 + np.sqrt(2), rel=1e-14)
