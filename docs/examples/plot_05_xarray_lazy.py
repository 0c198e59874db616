"""
Reading a large run lazily with xarray
======================================

``RunFile.to_xarray()`` gives every per-agent and per-edge series as an xarray Dataset
whose variables are dask arrays over the file's own HDF5 chunks: a selection reads only
the chunks it touches, so memory stays bounded on files larger than RAM.

Reduced size: a sheet of 2000 agents for 1 s (``PPC_SWARM_DOCS_FULL=1``: 10⁵ agents).
"""

import os

import matplotlib.pyplot as plt

from engine import build_problem, load_scenario, open_run, simulate

N = 100_000 if os.environ.get("PPC_SWARM_DOCS_FULL") else 2000
simulate(build_problem(load_scenario("sheet", {"graph.n": N, "run.t_end": 1.0,
                                               "run.sample_dt": 0.05})),
         out="large.h5", overwrite=True)

with open_run("large.h5") as run:
    ds = run.to_xarray()  # nothing is read yet
    print(ds)
    # %%
    # The mean joint angles of 100 agents over time, and the spread of the tracking
    # surfaces over all agents: each reads only the chunks it needs.
    mean_q = ds["arms_joint_angle"].isel(agent=slice(0, 100)).mean("agent").compute()
    spread = abs(ds["arms_surface"]).max("agent").compute()

fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.5))
mean_q.plot.line(x="time", ax=a)
a.set_title("mean q of agents 0–99 (rad)")
spread.plot.line(x="time", ax=b)
b.set_title("max |s| over all agents (rad/s)")
fig.tight_layout()
plt.show()
