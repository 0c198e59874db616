"""
A sweep over gains
==================

``ppc-swarm sweep`` runs the cartesian product of scenario keys, each variant in its own
process and run file, and writes one summary row per variant (status, timings, metrics).
Here: the strip's generator gain k against its funnel margin and formation error.

Reduced size: 100 agents for 0.5 s (``PPC_SWARM_DOCS_FULL=1``: 1000 agents for 5 s).
"""

import os
from pathlib import Path

import matplotlib.pyplot as plt

from engine.analysis.sweep import load_sweep, run_sweep

FULL = bool(os.environ.get("PPC_SWARM_DOCS_FULL"))
Path("gains.toml").write_text(f"""
name = "gains"
scenario = "strip"
[grid]
"generator.gain" = [0.05, 0.1, 0.2, 0.4]
[set]
"graph.n" = {1000 if FULL else 100}
"run.t_end" = {5.0 if FULL else 0.5}
""")
spec = load_sweep("gains.toml")
rows = run_sweep(spec, "gains")  # one row per variant, in the grid's order
gains = list(spec.grid["generator.gain"])
for k, r in zip(gains, rows, strict=True):
    print(f"k = {k:<5} {r['status']:9} worst generator margin {r['generator_margin']:.3f}, "
          f"final formation error {r['formation_error_final']:.3g} m")

# %%
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(gains, [r["generator_margin"] for r in rows], "o-", label="worst generator margin")
ax.plot(gains, [r["formation_error_final"] for r in rows], "s-", label="final formation error (m)")
ax.set_xscale("log")
ax.set_xlabel("generator gain k")
ax.legend()
plt.show()
