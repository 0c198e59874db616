"""
A 10⁴-agent sheet and its funnel margins
========================================

A sheet of 10⁴ agents (a Henneberg construction in the plane, the paper's gains,
broadcast velocity), its certificate, and the distribution of the generator-funnel
margins of its 2·10⁴ edges at the end, with the worst margins over time.

Reduced size: 0.3 s (``PPC_SWARM_DOCS_FULL=1``: 20 s, some minutes).
"""

import os

import matplotlib.pyplot as plt
import numpy as np

from engine import build_problem, load_scenario, open_run, simulate

T_END = 20.0 if os.environ.get("PPC_SWARM_DOCS_FULL") else 0.3

prob = build_problem(load_scenario("sheet", {"graph.n": 10_000, "run.t_end": T_END,
                                             "run.sample_dt": T_END / 6}))
print(prob.certificate.summary())
result = simulate(prob, out="sheet.h5", overwrite=True)
print(result.stats.describe())

# %%
# The margin of each edge, 1 at the centre of its funnel and 0 on the boundary.
with open_run("sheet.h5") as run:
    v = run.value("observables/edges/squared_error")[-1]
    lo = run.value("observables/edges/lower_bound")[-1]
    hi = run.value("observables/edges/upper_bound")[-1]
    margin = np.minimum((v - lo) / -lo, (hi - v) / hi)
    t = run.times
    worst = run.value("observables/summary/generator_margin_min")[()]
    track = run.value("observables/summary/tracking_margin_min")[()]

fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.5))
a.hist(margin, bins=60)
a.set_xlabel(f"generator-funnel margin at t = {t[-1]:.3g} s")
a.set_ylabel("edges")
b.plot(t, worst, "o-", label="generator, worst edge")
b.plot(t, track, "s-", label="tracking, worst joint")
b.set_xlabel("time t (s)")
b.set_ylabel("worst margin")
b.legend()
fig.tight_layout()
plt.show()
