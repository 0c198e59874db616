"""HDF5 output in the H5MD 1.1 layout: streamed, crash-safe, checkpointed, resumable.

Layout (T samples, n agents, m ≤ n recorded agents, l edges, k ≤ l recorded edges)::

    /h5md                      version = [1, 1]; creator/{name, version}; author/name
    /particles/virtual/        box (dimension 2, boundary none); id [m] (recorded agents)
        position/{step,time,value [T, m, 2]}   φ (m)
        velocity/{step,time,value [T, m, 2]}   ς (m/s)
    /particles/arms/           box; id [m]
        position [T, m, 2] q (rad)        velocity [T, m, 2] q̇ (rad/s)
        torque   [T, m, 2] τ (N m)        observer [T, m, 3, 2] x̂
        surface  [T, m, 2] s              funnel   [T, m, 2] ϱ_i(t)
        control  [T, m, 2] u (rad/s²)     disturbance [T, m, 2] true x_3
    /connectivity/edges [l, 2] (0-based), distances, r_ij, R_ij, h_lo, h_hi [l];
                 recorded_edges [k]
    /observables/edges/{distance, squared_error, lower_bound, upper_bound} [T, k]
    /observables/generator_funnel [T]    ϱ_ij(t)
    /observables/summary/<name> [T] or [T, 3]   per-sample summaries of *all* agents/edges
    /parameters/scenario (resolved TOML), rho0_track [n, 2], status, metrics/…
                attributes: seed, backend, versions; ``status`` written last
    /checkpoint (when record.checkpoint_every > 0): two slots, ``active`` names the valid one

Every time series shares one ``step``/``time`` pair (hard links, as H5MD allows). The file
is written in SWMR mode: a killed run leaves every flushed batch readable (open with
``swmr=True``, as `engine.reader.open_run` does); ``/parameters/status`` reads ``running``
until a clean close writes ``complete`` or the error, and then the ``status`` attribute.
A checkpoint is written into the inactive slot, flushed, and only then made active, so a
kill at any moment leaves a consistent checkpoint.
"""

from __future__ import annotations

import platform
from pathlib import Path

import h5py
import numpy as np

from . import __version__
from .frames import Frame
from .metrics import SUMMARY, Metrics
from .problem import Problem

#: (HDF5 path, Frame attribute, item kind) of every per-agent and per-edge time series.
AGENT_SERIES: tuple[tuple[str, str, str], ...] = (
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
)
EDGE_SERIES: tuple[tuple[str, str, str], ...] = (
    ("observables/edges/distance", "edge_dist", "l"),
    ("observables/edges/squared_error", "edge_varpi", "l"),
    ("observables/edges/lower_bound", "_lower", "l"),
    ("observables/edges/upper_bound", "_upper", "l"),
)
CLOCK = "observables/generator_funnel"  #: the element that owns the shared step/time
STATUS_LEN = 256
STATE_NAMES = ("phi", "q", "dq", "x1", "x2", "x3")


def _chunk(item: tuple[int, ...], target_bytes: int = 256 * 1024) -> tuple[int, ...]:
    """Chunk of ~256 KiB (10 KiB – 1 MiB): whole frames along time when a frame is small,
    else one frame split into slabs of agents (fast both frame-wise and per agent)."""
    per_frame = int(np.prod(item, dtype=np.int64)) * 8 if item else 8
    if per_frame >= target_bytes:
        rows = max(1, target_bytes // max(1, per_frame // item[0]))
        pieces = -(-item[0] // rows)
        rows = -(-item[0] // pieces)  # equal slabs: a ragged last chunk wasted up to 15 %
        return (1, rows, *item[1:])
    return (max(1, min(4096, target_bytes // per_frame)), *item)


def recorded_ids(choice: str | int, total: int, seed: int, salt: int) -> np.ndarray:
    """Ids recorded for ``record.agents``/``record.edges``: all, none, or N seeded (sorted)."""
    if choice == "all":
        return np.arange(total, dtype=np.int64)
    if choice == "none":
        return np.zeros(0, dtype=np.int64)
    k = min(int(choice), total)
    rng = np.random.default_rng([seed, salt])
    return np.sort(rng.choice(total, size=k, replace=False)).astype(np.int64)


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


class H5MDWriter:
    """Stream the frames of one run into an H5MD file.

    ``append`` buffers frames (bounded by ``record.buffer_mb``) and writes them in one slice
    per dataset; ``checkpoint`` stores the integration state; ``close`` records metrics and
    the final status. `H5MDWriter.reopen` continues a file from its last checkpoint.
    """

    def __init__(self, path: str | Path, prob: Problem, backend: str,
                 _reopen: bool = False) -> None:
        self.path = Path(path)
        self.prob = prob
        rec = prob.scenario.record
        self.agent_ids = recorded_ids(rec.agents, prob.n, prob.scenario.run.seed, 11)
        self.edge_ids = recorded_ids(rec.edges, prob.l, prob.scenario.run.seed, 12)
        self._series = [s for s in AGENT_SERIES if self.agent_ids.size] + [
            s for s in EDGE_SERIES if self.edge_ids.size]
        if _reopen:
            self._f = h5py.File(self.path, "r+", libver="latest")
        else:
            self._f = h5py.File(self.path, "w", libver="latest")
            self._create(backend)
        self._bind()
        self._f.swmr_mode = True
        self._frames: list[tuple[Frame, dict[str, np.ndarray]]] = []
        m, k = self.agent_ids.size, self.edge_ids.size
        per_frame = 8 * (m * 24 + k * 4 + 16)
        self.batch = max(1, min(4096, int(rec.buffer_mb * 2**20) // per_frame))
        self.written = self._time.shape[0]

    # ------------------------------------------------------------------ layout

    def _item(self, kind: str) -> tuple[int, ...]:
        m, k = self.agent_ids.size, self.edge_ids.size
        return {"n2": (m, 2), "n32": (m, 3, 2), "l": (k,), "": ()}[kind]

    def _create(self, backend: str) -> None:
        f, prob, rec = self._f, self.prob, self.prob.scenario.record
        filters: dict[str, object] = {"shuffle": True, "fletcher32": True}
        if rec.compression == "lzf":
            filters["compression"] = "lzf"
        elif rec.compression == "gzip":
            filters.update(compression="gzip", compression_opts=rec.gzip_level)
        h5 = f.create_group("h5md")
        h5.attrs["version"] = np.array([1, 1], dtype=np.int32)
        h5.create_group("creator").attrs.update({"name": "ppc-swarm", "version": __version__})
        h5.create_group("author").attrs["name"] = "ppc-swarm user"
        for group in ("particles/virtual", "particles/arms"):
            box = f.create_group(f"{group}/box")
            box.attrs["dimension"] = np.int32(2)
            box.attrs["boundary"] = np.array([b"none", b"none"])
            f[group].create_dataset("id", data=self.agent_ids)
        clock = f.create_group(CLOCK)
        step = clock.create_dataset("step", (0,), np.int64, maxshape=(None,), chunks=(4096,),
                                    **filters)
        time = clock.create_dataset("time", (0,), np.float64, maxshape=(None,), chunks=(4096,),
                                    **filters)
        clock.create_dataset("value", (0,), np.float64, maxshape=(None,), chunks=(4096,),
                             **filters)
        elements = [(p, self._item(kind)) for p, _, kind in self._series]
        elements += [(f"observables/summary/{name}", shape) for name, shape in SUMMARY.items()]
        for path_, item in elements:
            grp = f.create_group(path_)
            grp["step"], grp["time"] = step, time
            grp.create_dataset("value", (0, *item), np.float64, maxshape=(None, *item),
                               chunks=_chunk(item), **filters)
        con = f.create_group("connectivity")
        con.create_dataset("edges", data=prob.edges.astype(np.int32)).attrs[
            "particles_group"] = "/particles/virtual"
        con["distances"] = prob.delta
        con["r_ij"], con["R_ij"] = prob.r_edge, prob.R_edge
        con["h_lo"], con["h_hi"] = prob.h_lo, prob.h_hi
        con["recorded_edges"] = self.edge_ids
        par = f.create_group("parameters")
        par.create_dataset("scenario", data=prob.scenario.to_toml(), dtype=h5py.string_dtype())
        par["rho0_track"] = prob.rho0_track
        par["rho0_raised"] = prob.rho0_raised
        par.attrs.update({"seed": prob.scenario.run.seed, "backend": backend,
                          "scenario_name": prob.scenario.name, "n": prob.n, "l": prob.l,
                          "dt": prob.dt, "precision": prob.scenario.run.precision})
        for key, value in versions().items():
            par.attrs[f"version_{key}"] = value
        par.create_dataset("status", (), h5py.string_dtype(length=STATUS_LEN))
        if rec.checkpoint_every > 0:
            self._create_checkpoint()

    def _create_checkpoint(self) -> None:
        n = self.prob.n
        ck = self._f.create_group("checkpoint")
        ck.create_dataset("active", data=np.int64(-1))  # no valid slot yet
        for slot in ("0", "1"):
            g = ck.create_group(slot)
            for name in ("step", "samples"):
                g.create_dataset(name, data=np.int64(-1))
            g.create_dataset("time", data=np.float64(np.nan))
            for name in STATE_NAMES:
                g.create_dataset(name, (n, 2), np.float64)
            g.create_dataset("last_bad_obs", (3, n), np.float64)
            g.create_dataset("metrics_scalars", (64,), np.float64)

    def _bind(self) -> None:
        f = self._f
        self._step = f[f"{CLOCK}/step"]
        self._time = f[f"{CLOCK}/time"]
        self._rho = f[f"{CLOCK}/value"]
        self._ds = {p: f[f"{p}/value"] for p, _, _ in self._series}
        self._summary = {name: f[f"observables/summary/{name}/value"] for name in SUMMARY}
        self._status = f["parameters/status"]
        self._status[()] = b"running"

    # ------------------------------------------------------------------ writing

    def append(self, frame: Frame, summary: dict[str, np.ndarray]) -> None:
        """Buffer one frame and its summary; a full buffer is written and flushed."""
        self._frames.append((frame, summary))
        if len(self._frames) >= self.batch:
            self.flush()

    def flush(self) -> None:
        """Write the buffered frames in one slice per dataset and flush the file."""
        if not self._frames:
            return
        frames = [f for f, _ in self._frames]
        k0 = self.written
        k1 = k0 + len(frames)
        ids, eids = self.agent_ids, self.edge_ids
        all_agents = ids.size == self.prob.n
        all_edges = eids.size == self.prob.l
        for ds, values in ((self._step, [f.step for f in frames]),
                           (self._time, [f.time for f in frames]),
                           (self._rho, [f.rho_gen for f in frames])):
            ds.resize((k1,))
            ds[k0:k1] = np.asarray(values)
        for path_, attr, kind in self._series:
            if attr == "_lower":
                block = np.stack([-self.prob.h_lo[eids] * f.rho_gen for f in frames])
            elif attr == "_upper":
                block = np.stack([self.prob.h_hi[eids] * f.rho_gen for f in frames])
            else:
                sel = None if (all_agents if kind != "l" else all_edges) else (
                    ids if kind != "l" else eids)
                block = np.stack([np.asarray(getattr(f, attr), dtype=np.float64)
                                  if sel is None else np.asarray(getattr(f, attr))[sel]
                                  for f in frames])
            ds = self._ds[path_]
            ds.resize((k1, *ds.shape[1:]))
            ds[k0:k1] = block
        for name, ds in self._summary.items():
            ds.resize((k1, *ds.shape[1:]))
            ds[k0:k1] = np.stack([s[name] for _, s in self._frames])
        self.written = k1
        self._frames = []
        self._f.flush()

    def checkpoint(self, step: int, time: float, state: dict[str, np.ndarray],
                   metrics_state: dict[str, np.ndarray]) -> None:
        """Store the integration state at ``step`` (a recorded sample) crash-safely."""
        self.flush()
        ck = self._f["checkpoint"]
        active = int(ck["active"][()])
        slot = ck["1" if active == 0 else "0"]
        for name in STATE_NAMES:
            slot[name][...] = state[name]
        slot["last_bad_obs"][...] = metrics_state["last_bad_obs"]
        scalars = np.full(64, np.nan)
        scalars[: metrics_state["scalars"].size] = metrics_state["scalars"]
        slot["metrics_scalars"][...] = scalars
        slot["step"][()] = step
        slot["samples"][()] = self.written
        slot["time"][()] = time
        self._f.flush()
        ck["active"][()] = int(slot.name.rsplit("/", 1)[1])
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
                if "metrics" in par:
                    del par["metrics"]
                grp = par.create_group("metrics")
                for key, value in metrics.as_dict().items():
                    arr = np.asarray(value, dtype=float)
                    if arr.size > 16:  # per-agent arrays: a dataset (attributes cap at 64 KiB)
                        grp.create_dataset(key, data=arr)
                    else:
                        grp.attrs[key] = arr
            for key, value in (extra or {}).items():
                par.attrs[key] = value
            par.attrs["status"] = status

    # ------------------------------------------------------------------ resuming

    @classmethod
    def reopen(cls, path: str | Path, prob: Problem, backend: str) -> tuple[H5MDWriter, dict]:
        """Reopen ``path`` at its active checkpoint: later samples are cut away.

        Returns the writer and the checkpoint (``step``, ``samples``, ``time``, the state
        arrays and the metrics state); with no checkpoint, a restart from step 0.
        """
        from .h5clear import clear_status_flags

        clear_status_flags(path)
        with h5py.File(path, "r+", libver="latest") as f:
            ck = f.get("checkpoint")
            active = -1 if ck is None else int(ck["active"][()])
            if active < 0:
                point: dict = {"step": 0, "samples": 0, "time": 0.0, "state": None,
                               "metrics": None}
            else:
                slot = ck[str(active)]
                point = {
                    "step": int(slot["step"][()]), "samples": int(slot["samples"][()]),
                    "time": float(slot["time"][()]),
                    "state": {name: slot[name][()] for name in STATE_NAMES},
                    "metrics": {"scalars": slot["metrics_scalars"][()],
                                "last_bad_obs": slot["last_bad_obs"][()]},
                }
            k = point["samples"]

            def cut(name: str, obj: object) -> None:
                if isinstance(obj, h5py.Dataset) and obj.maxshape and obj.maxshape[0] is None:
                    obj.resize((k, *obj.shape[1:]))

            f.visititems(cut)
            point["times"] = f[f"{CLOCK}/time"][:k]
            par = f["parameters"]
            for key in ("status", "wall_s"):
                if key in par.attrs:
                    del par.attrs[key]
            if "metrics" in par:
                del par["metrics"]
            del par["scenario"]
            par.create_dataset("scenario", data=prob.scenario.to_toml(),
                               dtype=h5py.string_dtype())
            par.attrs["backend"] = backend
            par.attrs["resumed_from_step"] = point["step"]
        return cls(path, prob, backend, _reopen=True), point


class BackgroundWriter:
    """Runs an `H5MDWriter` on its own thread, so the simulation only pays for the copy.

    Calls are queued in order (frames, checkpoints, close) on a bounded queue; h5py releases
    the GIL while HDF5 compresses and writes chunks, so stepping continues meanwhile. The
    queue holds at most one writer batch (``record.buffer_mb`` of frames, at least two
    frames), so the writer's memory stays within about twice its buffer; when the disk is
    slower than the simulation, the simulation waits. An error on the writer thread is
    raised by the next call.
    """

    def __init__(self, writer: H5MDWriter) -> None:
        import queue
        import threading

        self.writer = writer
        self.path = writer.path
        self._queue: queue.Queue = queue.Queue(maxsize=max(2, writer.batch))
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._work, name="h5md-writer", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            method, args = item
            if self._error is None:
                try:
                    getattr(self.writer, method)(*args)
                except BaseException as exc:  # re-raised on the simulation thread
                    self._error = exc

    def _put(self, method: str, *args: object) -> None:
        if self._error is not None:
            raise self._error
        self._queue.put((method, args))

    def append(self, frame: Frame, summary: dict[str, np.ndarray]) -> None:
        """Queue one frame (its arrays are already copies owned by the frame)."""
        self._put("append", frame, summary)

    def checkpoint(self, step: int, time: float, state: dict[str, np.ndarray],
                   metrics_state: dict[str, np.ndarray]) -> None:
        """Queue a checkpoint after the frames queued so far."""
        self._put("checkpoint", step, time, state, metrics_state)

    def close(self, status: str, metrics: Metrics | None = None,
              extra: dict[str, object] | None = None) -> None:
        """Write everything queued, close the file, and stop the thread."""
        self._queue.put(("close", (status, metrics, extra)))
        self._queue.put(None)
        self._thread.join()
        if self._error is not None:
            raise self._error
