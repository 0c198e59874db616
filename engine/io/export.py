"""Exports of a run file: for readers with narrower rules than H5MD's, and re-chunked.

``h5md`` with ``chunks = "agent"`` copies a run file whole, every object, attribute and
hard link as it is, except that each per-agent and per-edge series ``value`` [T, m, …] is
re-chunked from one sample per chunk (what a streaming writer must write) to about
`CHUNK_BYTES` per chunk spanning as many samples as fit, up to all of them, and then as
many agents. One agent's whole time series is then one chunk read instead of T. It
is copied in blocks of at most `BLOCK_BYTES`, so memory stays bounded. Object references
(``particles_group``) are pointed at the copy's own groups.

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
from .lock import busy, is_live
from .paths import new_output_file, staged, written_by_ppc_swarm
from .reader import open_run

#: metres → the nanometres MDAnalysis reads
NM_PER_M = 1e9
#: samples copied per block
BLOCK = 256


def _target(src: str | Path, dst: str | Path, overwrite: bool) -> Path:
    """``dst`` checked by the output guard (an existing file is replaced only with
    ``overwrite`` and only if ppc-swarm wrote it), for a ``src`` no live run is writing (an
    export of a growing file would hold a fraction of its samples)."""
    if is_live(src):
        raise busy(src, "export it once that run has ended")
    if Path(dst).resolve() == Path(src).resolve():
        raise RunFileError(f"{dst}: is the run file being exported; give another output path")
    return new_output_file(dst, overwrite, ours=written_by_ppc_swarm,
                           kind="an HDF5 file ppc-swarm wrote")


def export_h5md3d(src: str | Path, dst: str | Path, overwrite: bool = False) -> Path:
    """Write a run's virtual agents as 3-D H5MD positions for MDAnalysis.

    MDAnalysis needs 3-D positions, the first particles group and a length unit it knows:
    the agents' φ go to ``/particles/agents`` with z = 0 in the plane, in nm.

    Parameters
    ----------
    src : str or Path
        The run file.
    dst : str or Path
        The file to write (under a temporary name, moved into place when complete).
    overwrite : bool
        Replace an existing export of ours at ``dst``.

    Returns
    -------
    Path
        ``dst``.

    Examples
    --------
    >>> from engine import build_problem, load_scenario, simulate
    >>> _ = simulate(build_problem(load_scenario("paper", {"run.t_end": 0.2})),
    ...              out="example.h5", overwrite=True)
    >>> from engine.io.export import export_h5md3d
    >>> export_h5md3d("example.h5", "example_md.h5", overwrite=True).name
    'example_md.h5'
    """
    dst = _target(src, dst, overwrite)
    with open_run(src) as run, staged(dst, overwrite) as tmp:
        run.require_agents("export")
        times, steps = run.times, run.steps
        t, m, d = run.position("virtual").shape
        with h5py.File(tmp, "w", libver=("v110", "v110")) as f:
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
                    block[..., :d] = run.select(f"particles/virtual/{name}", slice(k0, k1)) * scale
                    value[k0:k1] = block
    return dst


#: Target size of one chunk of a re-chunked series, and the most one copy block holds.
CHUNK_BYTES = 2**20
BLOCK_BYTES = 256 * 2**20


def agent_chunks(shape: tuple[int, ...], itemsize: int) -> tuple[int, ...]:
    """Chunk shape of a [T, m, …] series for per-agent reads: all T samples if a chunk of
    `CHUNK_BYTES` holds them (else as many as fit), then as many agents as fit."""
    t, m, rest = shape[0], shape[1], tuple(shape[2:])
    per = itemsize * int(np.prod(rest, dtype=np.int64))
    tc = int(max(1, min(t, CHUNK_BYTES // per)))
    mc = int(max(1, min(m, CHUNK_BYTES // (per * tc))))
    return (max(1, tc), max(1, mc), *rest)


def _per_item(name: str, ds: h5py.Dataset) -> bool:
    """Whether ``ds`` is a per-agent or per-edge time series (re-chunked)."""
    return (name.endswith("/value") and ds.ndim >= 2 and ds.shape[0] > 0 and ds.shape[1] > 0
            and (name.startswith("particles/") or name.startswith("observables/edges/")))


def _copy_rechunked(ds: h5py.Dataset, parent: h5py.Group, key: str) -> None:
    chunks = agent_chunks(ds.shape, ds.dtype.itemsize)
    out = parent.create_dataset(key, ds.shape, ds.dtype, chunks=chunks,
                                maxshape=(None, *ds.shape[1:]), compression=ds.compression,
                                compression_opts=ds.compression_opts, shuffle=ds.shuffle,
                                fillvalue=ds.fillvalue)
    out.attrs.update(ds.attrs)
    per = ds.dtype.itemsize * int(np.prod(ds.shape[2:], dtype=np.int64))
    tb = chunks[0]
    mb = max(chunks[1], (BLOCK_BYTES // max(1, per * tb)) // chunks[1] * chunks[1])
    for t0 in range(0, ds.shape[0], tb):
        for a0 in range(0, ds.shape[1], mb):
            out[t0 : t0 + tb, a0 : a0 + mb] = ds[t0 : t0 + tb, a0 : a0 + mb]


def export_rechunked(src: str | Path, dst: str | Path, overwrite: bool = False) -> Path:
    """Copy a run file whole, its per-agent and per-edge series chunked for per-agent reads.

    Each chunk then holds all samples of a block of agents (about 1 MiB), so one agent's
    series is one chunk read; values, attributes, links and references are copied as they
    are, in blocks of at most 256 MiB.

    Parameters
    ----------
    src : str or Path
        The run file.
    dst : str or Path
        The copy to write.
    overwrite : bool
        Replace an existing file of ours at ``dst``.

    Returns
    -------
    Path
        ``dst``.

    Examples
    --------
    >>> from engine import build_problem, load_scenario, simulate
    >>> _ = simulate(build_problem(load_scenario("paper", {"run.t_end": 0.2})),
    ...              out="example.h5", overwrite=True)
    >>> from engine.io.export import export_rechunked
    >>> export_rechunked("example.h5", "example_by_agent.h5", overwrite=True).name
    'example_by_agent.h5'
    """
    dst = _target(src, dst, overwrite)
    with open_run(src):  # a readable run file, or one line saying why not
        pass
    with staged(dst, overwrite) as tmp, h5py.File(src, "r", locking=False) as f, \
            h5py.File(tmp, "w", libver=("v110", "v110")) as g:
        g.attrs.update(f.attrs)
        copied: dict[int, str] = {}
        refs: list[tuple[str, str, str]] = []  # (object, attribute, target) to point anew

        def visit(name: str, link) -> None:
            if not isinstance(link, h5py.HardLink):
                g[name] = link  # soft and external links as they are
                return
            obj = f[name]
            key = hash(obj.id)
            if key in copied:  # a second name of an object already copied: a hard link
                g[name] = g[copied[key]]
                return
            copied[key] = name
            parent, leaf = name.rsplit("/", 1) if "/" in name else ("/", name)
            if isinstance(obj, h5py.Group):
                grp = g.require_group(name)
                for k, v in obj.attrs.items():
                    if isinstance(v, h5py.Reference):
                        refs.append((name, k, f[v].name))
                    else:
                        grp.attrs[k] = v
            elif _per_item(name, obj):
                _copy_rechunked(obj, g.require_group(parent), leaf)
            else:
                f.copy(obj, g.require_group(parent), name=leaf, without_attrs=True)
                for k, v in obj.attrs.items():
                    if isinstance(v, h5py.Reference):
                        refs.append((name, k, f[v].name))
                    else:
                        g[name].attrs[k] = v

        f.visititems_links(visit)
        for name, attr, target in refs:
            g[name].attrs[attr] = g[target].ref
    return dst
