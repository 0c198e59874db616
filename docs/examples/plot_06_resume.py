"""
Resume after an interruption
============================

A run with checkpoints is killed mid-way (SIGKILL: no chance to clean up), then
``resume`` continues it into the same file. The resumed file holds the very same bits as
a run that was never interrupted.

Reduced size: 3 s of the paper's case (``PPC_SWARM_DOCS_FULL=1``: 20 s).
"""

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np

from engine import build_problem, load_scenario, open_run, resume, simulate

T_END = 20.0 if os.environ.get("PPC_SWARM_DOCS_FULL") else 3.0
keys = {"run.t_end": T_END, "record.checkpoint_every": T_END / 10}
for name in ("killed.h5", "whole.h5"):
    if os.path.exists(name):
        os.remove(name)

# the run in its own process, killed once a checkpoint is in its file
cmd = [sys.executable, "-m", "engine", "run", "paper", "--quiet", "--out", "killed.h5",
       "--t-end", str(T_END), "--checkpoint-every", str(T_END / 10)]
proc = subprocess.Popen(cmd)
while proc.poll() is None:
    try:
        with open_run("killed.h5") as run:
            point = run.checkpoint
        if point is not None and point["time"] > 0:
            proc.send_signal(signal.SIGKILL)
            break
    except Exception:  # not written yet
        pass
    time.sleep(0.05)
proc.wait()
with open_run("killed.h5") as run:
    resumed_at = run.checkpoint["time"]
    print(f"killed: status {run.status!r}, checkpoint at t = {resumed_at:g} s")

# %%
# Resume it, and compare it with a run that was never interrupted.
plan, result = resume("killed.h5")
print(f"resumed {plan.samples} samples to t = {plan.t_end:g} s: {result.failure or 'complete'}")
simulate(build_problem(load_scenario("paper", keys)), out="whole.h5")
with h5py.File("killed.h5", "r") as a, h5py.File("whole.h5", "r") as b:
    for name in ("particles/virtual/position/value", "particles/arms/observer/value"):
        same = np.array_equal(a[name][()], b[name][()])
        print(f"{name}: identical bits: {same}")
        assert same

# %%
# The resumed run's virtual agents, the moment of the kill marked: one continuous run.
import matplotlib.pyplot as plt  # noqa: E402

with open_run("killed.h5") as run:
    t, phi = run.times, run.position("virtual")[()]
fig, ax = plt.subplots(figsize=(7, 3.5))
for i in range(phi.shape[1]):
    ax.plot(t, phi[:, i, 0], label=f"agent {i}")
ax.axvline(resumed_at, color="red", ls=":", label="resumed from here")
ax.set_xlabel("time t (s)")
ax.set_ylabel("φ_x (m)")
ax.legend()
plt.show()
