"""
The paper's case and its claims
===============================

The paper's four two-link arms on the square (its Section 5), run on the Taichi engine,
and each claim of the paper judged from the run's metrics (docs/model.md §5): the
generator's funnel, the clearances, the tracking surfaces (on the observer's estimate, as
the paper judges them, and on the true joint angles), the observer, the controls, and
convergence.

Reduced size: 5 s of the paper's 20 (``PPC_SWARM_DOCS_FULL=1``: 20 s).
"""

import os

import matplotlib.pyplot as plt

from engine import build_problem, load_scenario, simulate
from engine.analysis import claims

T_END = 20.0 if os.environ.get("PPC_SWARM_DOCS_FULL") else 5.0

prob = build_problem(load_scenario("paper", {"run.t_end": T_END}))
result = simulate(prob, backend="taichi", out="paper.h5", overwrite=True)
print(result.stats.describe())

# %%
# Each claim, its measured number and its verdict:
for c in claims.evaluate(prob, result.metrics, result.failure):
    print(f"{c.section:5} {c.label:34} {c.verdict:14} {c.measured}")

# %%
# The formation: the virtual agents φ from t = 0 to the end, the square's edges at both.
from engine.analysis.figures import draw  # noqa: E402
from engine.io.reader import open_run  # noqa: E402

with open_run("paper.h5") as run:
    figs = draw(run, only=["fig2_trajectories", "fig6_surfaces"])
plt.show()
