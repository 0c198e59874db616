"""
Engine against reference
========================

Both executors of one model: the Taichi engine and the independent numpy/scipy
reference (DOP853 at rtol 1e-10), compared at every sample. The scaled error is the RMS of
abs(engine − reference) / (atol + rtol · abs(reference)); ≤ 1 passes, and φ, q and x̂ are
also held to an absolute 1e-6.

Reduced size: 1 s (``PPC_SWARM_DOCS_FULL=1``: the paper's 20 s, 2–4 minutes).
"""

import os

import matplotlib.pyplot as plt
import numpy as np

from engine import build_problem, load_scenario, validate

T_END = 20.0 if os.environ.get("PPC_SWARM_DOCS_FULL") else 1.0

val = validate(build_problem(load_scenario("paper", {"run.t_end": T_END})))
for d in val.differences:
    print(f"{d.name:10} max |diff| {d.max_abs:.2e}   scaled {d.scaled:.2e}")
print("PASS" if val.ok else "FAIL")

# %%
# The difference in φ over time, per agent: it stays near the reference's own tolerance.
ref, eng = val.results["reference"].frames, val.results["taichi"].frames
t = np.array([f.time for f in ref])
diff = np.array([np.abs(a.phi - b.phi).max(axis=1) for a, b in zip(ref, eng, strict=True)])
fig, ax = plt.subplots(figsize=(7, 3.5))
ax.semilogy(t, np.maximum(diff, 1e-17), label=[f"agent {i}" for i in range(diff.shape[1])])
ax.set_xlabel("time t (s)")
ax.set_ylabel("max |φ_engine − φ_reference| (m)")
ax.legend()
plt.show()
