"""HDF5 output in the H5MD 1.1 layout, streamed in batches of frames, and its reader.

Layout (T samples, n agents, l edges)::

    /h5md                      version = [1, 1]; creator/{name, version}; author/name
    /particles/virtual/        box (dimension 2, boundary none)
        position/{step,time,value [T, n, 2]}   φ (m)
        velocity/{step,time,value [T, n, 2]}   ς (m/s)
    /particles/arms/           box
        position [T, n, 2] q (rad)        velocity [T, n, 2] q̇ (rad/s)
        torque   [T, n, 2] τ (N m)        observer [T, n, 3, 2] x̂
        surface  [T, n, 2] s              funnel   [T, n, 2] ϱ_i(t)
        control  [T, n, 2] u (rad/s²)     disturbance [T, n, 2] true x_3
    /connectivity/edges [l, 2] (0-based), distances [l], r_ij, R_ij, h_lo, h_hi [l]
    /observables/edges/{distance, squared_error, lower_bound, upper_bound} [T, l]
    /observables/generator_funnel [T]    ϱ_ij(t)
    /parameters/scenario (resolved TOML text), rho0_track [n, 2], status, metrics/…
                attributes: seed, backend, versions; ``status`` written last.

Every time series shares one ``step``/``time`` pair (hard links, as H5MD allows). The file
is written in SWMR mode: a killed run leaves every flushed batch readable (open with
``swmr=True``); ``/parameters/status`` reads ``running`` until a clean close writes
``complete`` or the error, and then the ``status`` attribute.
"""

from __future__ import annotations

import platform
from pathlib import Path

import h5py
import numpy as np

from . import __version__
from .frames import Frame
from .metrics import Metrics
from .problem import Problem

#: (HDF5 path, Frame attribute, per-item shape given (n, l)), for every time series.
SERIES: tuple[tuple[str, str, str], ...] = (
    ("particles/virtual/position", "phi", "n2"),
    ("particles/virtual/velocity", "sigma", "n2"),
    ("particles/arms/position", "q", "n2"),
    ("particles/arms/velocity", "dq", "n2"),
    ("particles/arms/torque", "tau", "n2"),
    ("particles/arms/observer", "xhat", "n32"),
    ("particles/arms/surface", "s", "n2"),
    ("particles/arms/funnel", "rho", "n2"),
    ("particles/arms/control", "u", "n2"),
    ("particles/arms/disturbance", "x3", "n2"),
    ("observables/edges/distance", "edge_dist", "l"),
    ("observables/edges/squared_error", "edge_varpi", "l"),
    ("observables/edges/lower_bound", "_lower", "l"),
    ("observables/edges/upper_bound", "_upper", "l"),
    ("observables/generator_funnel", "rho_gen", ""),
)
CLOCK = "particles/virtual/position"
STATUS_LEN = 256


def _item_shape(kind: str, n: int, l: int) -> tuple[int, ...]:
    return {"n2": (n, 2), "n32": (n, 3, 2), "l": (l,), "": ()}[kind]


def _chunk(item: tuple[int, ...], target_bytes: int = 256 * 1024) -> tuple[int, ...]:
    """Chunk of ~256 KiB: whole frames along time when small, else a slab of agents."""
    per_frame = int(np.prod(item, dtype=np.int64)) * 8 if item else 8
    if per_frame >= target_bytes:
        rows = max(1, target_bytes // max(1, per_frame // item[0]))
        return (1, min(item[0], rows), *item[1:])
    return (max(1, min(4096, target_bytes // per_frame)), *item)


def versions() -> dict[str, str]:
    """Versions of the software that wrote a file."""
    import scipy

    out = {"ppc_swarm": __version__, "python": platform.python_version(),
           "numpy": np.__version__, "scipy": scipy.__version__, "h5py": h5py.__version__,
           "hdf5": h5py.version.hdf5_version}
    try:
        import importlib.metadata as md

        out["taichi"] = md.version("taichi")
    except Exception:  # pragma: no cover - taichi is a dependency
        out["taichi"] = "unknown"
    return out


class H5MDWriter:
    """Stream frames of one run into an H5MD file; use as a context manager."""

    def __init__(self, path: str | Path, prob: Problem, backend: str,
                 buffer_bytes: int = 16 * 2**20) -> None:
        self.path = Path(path)
        self.prob = prob
        n, l = prob.n, prob.l
        self._f = h5py.File(self.path, "w", libver="latest")
        f = self._f
        h5 = f.create_group("h5md")
        h5.attrs["version"] = np.array([1, 1], dtype=np.int32)
        h5.create_group("creator").attrs.update({"name": "ppc-swarm", "version": __version__})
        h5.create_group("author").attrs["name"] = "ppc-swarm user"
        for group in ("particles/virtual", "particles/arms"):
            box = f.create_group(f"{group}/box")
            box.attrs["dimension"] = np.int32(2)
            box.attrs["boundary"] = np.array([b"none", b"none"])
        self._datasets: dict[str, h5py.Dataset] = {}
        clock = f.create_group(CLOCK)
        self._step = clock.create_dataset("step", (0,), np.int64, maxshape=(None,),
                                          chunks=(4096,))
        self._time = clock.create_dataset("time", (0,), np.float64, maxshape=(None,),
                                          chunks=(4096,))
        for path_, _attr, kind in SERIES:
            grp = f[path_] if path_ == CLOCK else f.create_group(path_)
            if path_ != CLOCK:
                grp["step"] = self._step
                grp["time"] = self._time
            item = _item_shape(kind, n, l)
            self._datasets[path_] = grp.create_dataset(
                "value", (0, *item), np.float64, maxshape=(None, *item), chunks=_chunk(item),
                shuffle=True, compression="lzf", fletcher32=True)
        con = f.create_group("connectivity")
        con.create_dataset("edges", data=prob.edges.astype(np.int32)).attrs[
            "particles_group"] = "/particles/virtual"
        con["distances"] = prob.delta
        con["r_ij"], con["R_ij"] = prob.r_edge, prob.R_edge
        con["h_lo"], con["h_hi"] = prob.h_lo, prob.h_hi
        par = f.create_group("parameters")
        par.create_dataset("scenario", data=prob.scenario.to_toml(), dtype=h5py.string_dtype())
        par["rho0_track"] = prob.rho0_track
        par["rho0_raised"] = prob.rho0_raised
        par.attrs["seed"] = prob.scenario.run.seed
        par.attrs["backend"] = backend
        par.attrs["scenario_name"] = prob.scenario.name
        par.attrs["n"], par.attrs["l"], par.attrs["dt"] = n, l, prob.dt
        for key, value in versions().items():
            par.attrs[f"version_{key}"] = value
        self._status = par.create_dataset("status", (), h5py.string_dtype(length=STATUS_LEN))
        self._status[()] = b"running"
        f.swmr_mode = True
        self._frames: list[Frame] = []
        per_frame = sum(int(np.prod(_item_shape(k, n, l))) * 8 for _, _, k in SERIES)
        self._batch = max(1, min(1024, buffer_bytes // per_frame))
        self.written = 0

    def __enter__(self) -> H5MDWriter:
        return self

    def __exit__(self, *exc) -> None:
        if self._f.id.valid:
            self.close("complete" if exc[0] is None else f"error: {exc[1]}")

    def append(self, frame: Frame) -> None:
        """Buffer one frame; a full buffer is written and flushed."""
        self._frames.append(frame)
        if len(self._frames) >= self._batch:
            self.flush()

    def flush(self) -> None:
        """Write the buffered frames in one slice per dataset and flush the file."""
        if not self._frames:
            return
        frames, k0 = self._frames, self.written
        k1 = k0 + len(frames)
        lo_b = -self.prob.h_lo
        hi_b = self.prob.h_hi
        for ds in (self._step, self._time):
            ds.resize((k1,))
        self._step[k0:k1] = [f.step for f in frames]
        self._time[k0:k1] = [f.time for f in frames]
        for path_, attr, _kind in SERIES:
            if attr == "_lower":
                block = np.stack([lo_b * f.rho_gen for f in frames])
            elif attr == "_upper":
                block = np.stack([hi_b * f.rho_gen for f in frames])
            else:
                block = np.stack([np.asarray(getattr(f, attr), dtype=np.float64) for f in frames])
            ds = self._datasets[path_]
            ds.resize((k1, *ds.shape[1:]))
            ds[k0:k1] = block
        self.written = k1
        self._frames = []
        self._f.flush()

    def close(self, status: str, metrics: Metrics | None = None,
              extra: dict[str, object] | None = None) -> None:
        """Flush, then record metrics and the final ``status`` (written last)."""
        self.flush()
        self._status[()] = status.encode()[:STATUS_LEN]
        self._f.close()
        with h5py.File(self.path, "r+") as f:
            par = f["parameters"]
            if metrics is not None:
                grp = par.require_group("metrics")
                for key, value in metrics.as_dict().items():
                    arr = np.asarray(value, dtype=float)
                    if arr.size > 16:  # per-agent arrays: a dataset (attributes cap at 64 KiB)
                        grp.create_dataset(key, data=arr)
                    else:
                        grp.attrs[key] = arr
            for key, value in (extra or {}).items():
                par.attrs[key] = value
            par.attrs["status"] = status
