"""Where a file or a table came from: the machine and the software versions."""

from __future__ import annotations

import platform

import h5py
import numpy as np

from .._version import __version__


def machine() -> str:
    """CPU model, cores, memory and versions in one line, for tables and reports."""
    import os

    cpu, mem = "unknown CPU", ""
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((line.split(":", 1)[1].strip() for line in fh
                        if line.startswith("model name")), cpu)
        with open("/proc/meminfo") as fh:
            kb = int(next(line.split()[1] for line in fh if line.startswith("MemTotal")))
            mem = f", {kb / 2**20:.0f} GiB"
    except (OSError, StopIteration, ValueError):
        pass
    v = versions()
    return (f"{cpu}, {len(os.sched_getaffinity(0))} cores{mem}; Python {v['python']}, "
            f"taichi {v['taichi']}, numpy {v['numpy']}; fast_math=False")


def versions() -> dict[str, str]:
    """Versions of the software that wrote a file."""
    import importlib.metadata as md

    import scipy

    out = {"ppc_swarm": __version__, "python": platform.python_version(),
           "numpy": np.__version__, "scipy": scipy.__version__, "h5py": h5py.__version__,
           "hdf5": h5py.version.hdf5_version}
    try:
        out["taichi"] = md.version("taichi")
    except md.PackageNotFoundError:  # pragma: no cover - taichi is a dependency
        out["taichi"] = "unknown"
    return out


