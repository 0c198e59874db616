"""Exports of a run file for readers with narrower rules than H5MD's.

``h5md3d`` writes the virtual agents as an H5MD file that MDAnalysis reads: MDAnalysis
needs 3-D boxes and positions, takes the first particles group by name, and knows no
metre. So the file holds one particles group ``agents`` (box: dimension 3, boundary
``none`` × 3) with ``position`` φ padded with z = 0, in nm (the values scaled by 10⁹, unit
``nm``), and ``velocity`` ς in ``m s-1``; time in ``s`` (spelled as MDAnalysis knows them,
as plain strings). MDAnalysis converts both to its Å and Å/ps, so one metre of the swarm
reads as 10¹⁰ Å. The series are copied in blocks
of samples, so memory stays bounded whatever the file's size.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from .._version import __version__
from ..errors import RunFileError
from .layout import write_h5md_root
from .paths import output_file
from .reader import open_run

#: metres → the nanometres MDAnalysis reads
NM_PER_M = 1e9
#: samples copied per block
BLOCK = 256


def export_h5md3d(src: str | Path, dst: str | Path, overwrite: bool = False) -> Path:
    """Write the virtual agents of run file ``src`` to ``dst`` for MDAnalysis (see the
    module docstring); returns ``dst``. An existing ``dst`` needs ``overwrite``."""
    dst = output_file(dst)
    if dst.exists() and not overwrite:
        raise RunFileError(f"{dst}: exists; give --overwrite to replace it")
    with open_run(src) as run:
        if run.agent_ids.size == 0:
            raise RunFileError(f"{src}: records no agents (record.agents = none); nothing "
                               "to export")
        times, steps = run.times, run.steps
        t, m = run.position("virtual").shape[:2]
        with h5py.File(dst, "w", libver=("v110", "v110")) as f:
            write_h5md_root(f, __version__)
            grp = f.create_group("particles/agents")
            box = grp.create_group("box")
            box.attrs["dimension"] = np.int32(3)
            box.attrs["boundary"] = np.array([b"none"] * 3)
            grp["id"] = run.agent_ids
            for name, unit, scale in (("position", "nm", NM_PER_M), ("velocity", "m s-1", 1.0)):
                el = grp.create_group(name)
                el["step"], el["time"] = steps, times
                el["time"].attrs["unit"] = "s"
                value = el.create_dataset("value", (t, m, 3), np.float64,
                                          chunks=(1, m, 3) if m * 24 > 2**18 else None)
                value.attrs["unit"] = unit
                for k0 in range(0, t, BLOCK):
                    k1 = min(t, k0 + BLOCK)
                    block = np.zeros((k1 - k0, m, 3))
                    block[..., :2] = run.select(f"particles/virtual/{name}", slice(k0, k1)) * scale
                    value[k0:k1] = block
    return dst
