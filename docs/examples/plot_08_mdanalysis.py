"""
MDAnalysis on an export
=======================

MDAnalysis reads H5MD files with 3-D positions and a length unit it knows:
``ppc-swarm export RUN.h5 --to h5md3d OUT.h5`` (or `export_h5md3d`) writes the virtual
agents that way, in the plane at z = 0, in nm (MDAnalysis then shows Å). Here its
analysis tools measure the formation: the radius of gyration over time.

Reduced size: the strip of 300 agents for 2 s (``PPC_SWARM_DOCS_FULL=1``: 3000 for 20 s).
"""

import os

import matplotlib.pyplot as plt
import MDAnalysis
import numpy as np

from engine import build_problem, load_scenario, simulate
from engine.io.export import export_h5md3d

FULL = bool(os.environ.get("PPC_SWARM_DOCS_FULL"))
N, T_END = (3000, 20.0) if FULL else (300, 2.0)
simulate(build_problem(load_scenario("strip", {"graph.n": N, "run.t_end": T_END,
                                               "run.sample_dt": T_END / 40})),
         out="strip.h5", overwrite=True)
export_h5md3d("strip.h5", "strip_md.h5", overwrite=True)

u = MDAnalysis.Universe.empty(N, trajectory=True)
u.add_TopologyAttr("masses", np.ones(N))  # every agent weighs the same
u.load_new("strip_md.h5", format="H5MD")
print(u.trajectory)
rg = np.array([(ts.time, u.atoms.radius_of_gyration()) for ts in u.trajectory])

# %%
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(rg[:, 0], rg[:, 1] / 10)  # Å → nm: the export's unit, one per metre of φ
ax.set_xlabel("time (ps: MDAnalysis's unit; one per second of the run)")
ax.set_ylabel("radius of gyration (nm ≙ m)")
plt.show()
