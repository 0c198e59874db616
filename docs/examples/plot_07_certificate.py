"""
A graph certificate at 10⁶ agents
=================================

Before a run, every scenario's graph is certified minimally and infinitesimally rigid
(docs/model.md §1). For an explicit graph the certificate is a peel: vertices of degree 2
removed one by one, each non-collinear with its two neighbours — exact and O(n). Here a
random Henneberg graph is shuffled and given as an explicit graph, the way a user's own
graph would arrive, and certified.

Reduced size: 10⁵ agents (``PPC_SWARM_DOCS_FULL=1``: 10⁶, some seconds).
"""

import os
import time

import matplotlib.pyplot as plt
import numpy as np

from engine.graph.certificate import certify
from engine.graph.families import build_family

N = 1_000_000 if os.environ.get("PPC_SWARM_DOCS_FULL") else 100_000
rng = np.random.default_rng(0)
built = build_family("random", N, seed=0)
target, edges = built.target, built.edges
perm = rng.permutation(N)  # relabel the agents and reorder the edges: no construction left
edges = perm[edges][rng.permutation(len(edges))]
target = target[np.argsort(perm)]

t0 = time.perf_counter()
cert = certify(target, edges, N)
print(f"n = {N}, l = {len(edges)}: {cert.summary()}")
print(f"certified in {time.perf_counter() - t0:.2f} s")

# %%
# The degrees of the graph (a peel removes the degree-2 vertices first).
deg = np.bincount(edges.ravel(), minlength=N)
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.bar(*np.unique(deg, return_counts=True))
ax.set_yscale("log")
ax.set_xlabel("degree")
ax.set_ylabel("agents")
plt.show()
