"""The run-file writer: H5MD 1.1 layout, streamed, crash-safe, checkpointed, resumable.

Layout (T samples, n agents, a ≤ n recorded agents, l edges, k ≤ l recorded edges; d the
formation's dimension, m the joints per agent, [D11])::

    /h5md                      version = [1, 1]; creator/{name, version}; author/name;
                               modules/units (SI); every value has its ``unit``
    /particles/virtual/        box (dimension d, boundary none); id [a] (recorded agents)
        position/{step,time,value [T, a, d]}   φ (m)
        velocity/{step,time,value [T, a, d]}   ς (m/s)
    /particles/arms/           box (dimension m); id [a]
        joint_angle [T, a, m] q (rad)     joint_rate [T, a, m] q̇ (rad/s)
        torque   [T, a, m] τ (N m)        observer [T, a, 3, m] x̂
        surface  [T, a, m] s              funnel   [T, a, m] ϱ_i(t)
        control  [T, a, m] u (rad/s²)     disturbance [T, a, m] true x_3
    /connectivity/edges [l, 2] ids of /particles/virtual (−1: end not recorded),
                 distances, r_ij, R_ij, h_lo, h_hi [l]; recorded_edges [k]
    /observables/edges/{distance, squared_error, lower_bound, upper_bound} [T, k]
    /observables/generator_funnel [T]    ϱ_ij(t)
    /observables/summary/<name> [T] or [T, 3]   per-sample summaries of *all* agents/edges
    /parameters/scenario (resolved TOML), edges [l, 2] (all), rho0_track [n, m], status,
                metrics/…
                attributes: seed, backend, versions; ``status`` written last
    /checkpoint (when record.checkpoint_every > 0): two slots, ``active`` names the valid one

The paths come from `engine.io.layout` and the full description is docs/output.md.
Every time series shares one ``step``/``time`` pair (hard links, as H5MD allows). The file
is written in SWMR mode: a killed run leaves every flushed batch readable (open with
``swmr=True``, as `engine.io.reader.open_run` does); ``/parameters/status`` reads ``running``
until a clean close writes ``complete`` or the error, and then the ``status`` attribute.
A checkpoint is written into the inactive slot, flushed, and only then made active, so a
kill at any moment leaves a consistent checkpoint.
"""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np

from .._version import __version__
from ..errors import DiskFullError, RunFileError
from ..frames import Frame
from ..metrics import SUMMARY, Metrics, state_shapes
from ..problem import Problem
from ..resources import frame_bytes
from ..state import HELD_NAMES, OBSERVER_ORDER, SENSED_NAMES
from . import checkpoint
from .layout import (
    AGENT_SERIES,
    CHUNK_ROWS,
    CLOCK,
    EDGE_SERIES,
    FORMAT_VERSION,
    LINK_SERIES,
    NOT_RECORDED,
    STATUS_LEN,
    SUMMARY_UNITS,
    chunk,
    plant_unit,
    recorded_ids,
    write_h5md_root,
)
from .lock import RunLock, busy, is_live
from .paths import no_space, output_file
from .provenance import versions

#: HDF5 file-format bounds: the 1.10 format, the oldest that SWMR needs and one that every
#: HDF5 ≥ 1.10 reader (h5dump, HDFView, MATLAB, older h5py) opens. "latest" under HDF5 2.x
#: writes layout messages that HDF5 1.x cannot read.
LIBVER = ("v110", "v110")

#: The `Frame` attributes indexed by agent, and by edge.

#: Free space kept on the run file's disk beyond each batch (bytes): enough to write the
#: final status and close the file cleanly when the disk fills up.
DISK_RESERVE = 2**20


def check_target(path: str | Path, overwrite: bool = False, _locked: bool = False) -> Path:
    """Refuse (`RunFileError`, before any compute) a run-file path that cannot be written
    as asked: a folder, a folder that cannot be created or written, a file being written
    by a live run, an existing file without ``overwrite``, and, even with ``overwrite``, a
    file that is not a ppc-swarm run file. Creates missing parent folders."""
    path = output_file(path)
    if not _locked and is_live(path):
        raise busy(path, "wait for that run to end or stop it first")
    if path.exists():
        if not overwrite:
            raise RunFileError(f"{path}: exists; give --overwrite (overwrite=True) to replace "
                               "it, `ppc-swarm resume` to continue it, or another --out")
        if not is_run_file(path):
            raise RunFileError(f"{path}: exists and is not a ppc-swarm run file; refusing to "
                               "overwrite it even with --overwrite")
    return path


def is_run_file(path: str | Path) -> bool:
    """True when ``path`` opens as a run file written by ppc-swarm."""
    from .reader import open_run

    try:
        with open_run(path):
            return True
    except RunFileError:
        return False


class H5MDWriter:
    """Stream the frames of one run into an H5MD file.

    ``append`` buffers frames (bounded by ``record.buffer_mb``) and writes them in one slice
    per dataset; ``checkpoint`` stores the integration state; ``close`` records metrics and
    the final status. `H5MDWriter.reopen` continues a file from its last checkpoint.

    The writer's own opens after the first (the resume's cut, the reopening, the final
    metrics) pass ``locking=False``: HDF5's file lock would refuse them while any reader
    (``watch``, ``inspect``) has the file open, and `RunLock` keeps every other writer out.
    """

    def __init__(self, path: str | Path, prob: Problem, backend: str,
                 overwrite: bool = False, _lock: RunLock | None = None) -> None:
        """Create the run file ``path`` (`check_target`'s rules; `RunFileError`). The writer
        holds the file's `RunLock` until `close`, and creates the file exclusively (HDF5
        mode "w-"), so of two writers racing for one path, one is refused."""
        self.path = Path(path)
        self.prob = prob
        rec = prob.record
        self.agent_ids, self.edge_ids, self._series = recorded(prob)
        #: the Frame attributes with a column per agent ("n") and per edge ("l") it records
        self._columns = {w: [a for _, a, kind, _ in self._series
                             if kind.startswith(w) and not a.startswith("_")] for w in "nl"}
        self.full: DiskFullError | None = None  #: set when the disk filled up: no more writes
        reopen = _lock is not None
        if not reopen:
            check_target(self.path, overwrite)
        self.lock = _lock or RunLock(self.path).acquire()
        try:
            if reopen:
                self._f = h5py.File(self.path, "r+", libver=LIBVER, locking=False)
            else:
                check_target(self.path, overwrite, _locked=True)  # again, now the lock is ours
                try:
                    self._f = h5py.File(self.path, "w" if overwrite else "w-", libver=LIBVER)
                except FileExistsError:
                    raise RunFileError(f"{self.path}: created by another writer meanwhile"
                                       ) from None
                except OSError as exc:
                    raise RunFileError(f"{self.path}: cannot create ({_reason(exc)})") from None
                self._create(backend)
            self._bind()
            self._f.swmr_mode = True
        except BaseException:
            self.lock.release()
            raise
        self._frames: list[tuple[Frame, dict[str, np.ndarray]]] = []
        # one buffered frame's columns: the series' items, and the clock's three values
        self._recorded_bytes = 8 * (sum(int(np.prod(self._item(kind)))
                                        for _, _, kind, _ in self._series) + 16)
        self.batch = max(1, min(4096, int(rec.buffer_mb * 2**20) // self._recorded_bytes))
        self.written = self._time.shape[0]

    # ------------------------------------------------------------------ layout

    def _item(self, kind: str) -> tuple[int, ...]:
        return item_shape(kind, self.agent_ids.size, self.edge_ids.size, self.prob.dims)

    def _create(self, backend: str) -> None:
        f, prob, rec = self._f, self.prob, self.prob.record
        filters: dict[str, object] = {"shuffle": True, "fletcher32": True}
        if rec.compression == "lzf":
            filters["compression"] = "lzf"
        elif rec.compression == "gzip":
            filters.update(compression="gzip", compression_opts=rec.gzip_level)
        write_h5md_root(f, __version__)
        dims = prob.dims  # Module I's box is R^d; the arms' coordinates are their m joints
        for group, dimension in (("particles/virtual", dims.d), ("particles/arms", dims.m)):
            box = f.create_group(f"{group}/box")
            box.attrs["dimension"] = np.int32(dimension)
            box.attrs["boundary"] = np.array([b"none"] * dimension)
            f[group].create_dataset("id", data=self.agent_ids)
        clock = f.create_group(CLOCK)
        series = {"maxshape": (None,), "chunks": (CHUNK_ROWS,), **filters}
        step = clock.create_dataset("step", (0,), np.int64, **series)
        time = clock.create_dataset("time", (0,), np.float64, **series)
        time.attrs["unit"] = np.bytes_("s")
        clock.create_dataset("value", (0,), np.float64, **series)
        units = prob.arms.plant.common_units  # the tables' rad and N m are an arm's
        elements = [(p, self._item(kind), plant_unit(unit, units))
                    for p, _, kind, unit in self._series]
        elements += [(f"observables/summary/{name}", shape,
                      plant_unit(SUMMARY_UNITS.get(name, ""), units))
                     for name, shape in SUMMARY.items()]
        for path_, item, unit in elements:
            grp = f.create_group(path_)
            grp["step"], grp["time"] = step, time
            value = grp.create_dataset("value", (0, *item), np.float64,
                                       maxshape=(None, *item), chunks=chunk(item), **filters)
            if unit:
                value.attrs["unit"] = np.bytes_(unit)
        con = f.create_group("connectivity")
        e = prob.edges
        # H5MD: the values are ids of /particles/virtual; an end not recorded is the fill
        ends = e.ends.astype(np.int32)
        shown = np.where(np.isin(ends, self.agent_ids), ends, NOT_RECORDED).astype(np.int32)
        edges = con.create_dataset("edges", data=shown, fillvalue=np.int32(NOT_RECORDED))
        edges.attrs["particles_group"] = f["particles/virtual"].ref
        con["distances"] = e.delta
        con["r_ij"], con["R_ij"] = e.r, e.R
        con["h_lo"], con["h_hi"] = e.h_lo, e.h_hi
        con["recorded_edges"] = self.edge_ids
        par = f.create_group("parameters")
        par.create_dataset("scenario", data=prob.scenario_toml, dtype=h5py.string_dtype())
        par["edges"] = ends  # the whole graph, whatever was recorded
        par["rho0_track"] = prob.controller.rho0
        par["rho0_raised"] = prob.controller.rho0_raised
        par.attrs.update({"format_version": FORMAT_VERSION, "seed": prob.run.seed,
                          "backend": backend, "scenario_name": prob.name, "n": prob.n,
                          "l": prob.l, "dt": prob.time.dt, "precision": prob.run.precision})
        for key, value in versions().items():
            par.attrs[f"version_{key}"] = value
        par.create_dataset("status", (), h5py.string_dtype(length=STATUS_LEN))
        if rec.checkpoint_every > 0:
            checkpoint.create_slots(f, *checkpoint_shapes(prob))

    def _bind(self) -> None:
        f = self._f
        self._step = f[f"{CLOCK}/step"]
        self._time = f[f"{CLOCK}/time"]
        self._rho = f[f"{CLOCK}/value"]
        self._ds = {p: f[f"{p}/value"] for p, *_ in self._series}
        self._summary = {name: f[f"observables/summary/{name}/value"] for name in SUMMARY}
        self._status = f["parameters/status"]
        self._status[()] = b"running"

    # ------------------------------------------------------------------ writing

    def append(self, frame: Frame, summary: dict[str, np.ndarray]) -> None:
        """Buffer one frame (only its recorded agents and edges) and its summary; a full
        buffer is written and flushed."""
        ids, eids = self.agent_ids, self.edge_ids
        if ids.size < self.prob.n:
            frame = replace(frame, **{a: np.asarray(getattr(frame, a))[ids]
                                      for a in self._columns["n"]})
        if eids.size < self.prob.l:
            frame = replace(frame, **{a: np.asarray(getattr(frame, a))[eids]
                                      for a in self._columns["l"]})
        self._frames.append((frame, summary))
        if len(self._frames) >= self.batch:
            self.flush()

    def _ensure_space(self, frames: int) -> None:
        """Stop (`DiskFullError`) before writing ``frames`` frames that would leave less
        than `DISK_RESERVE` free: the file stays consistent and resumable."""
        need = frames * (self._recorded_bytes + 8 * 32) + DISK_RESERVE  # + the summaries
        free = shutil.disk_usage(self.path.parent).free
        if free < need:
            self._disk_full(free)

    def _disk_full(self, free: int) -> None:
        """Drop the buffered frames (`resume` recomputes them) and raise `DiskFullError`."""
        t = self._frames[-1][0].time
        kept = float(self._time[self.written - 1]) if self.written else None
        self._frames = []
        self.full = DiskFullError(self.path, self.path.stat().st_size, free, t, kept,
                                  self.prob.record.checkpoint_every > 0)
        raise self.full

    def flush(self) -> None:
        """Write the buffered frames in one slice per dataset and flush the file."""
        if not self._frames or self.full:
            return
        self._ensure_space(len(self._frames))
        try:
            self._write()
        except OSError as exc:  # the disk filled between the check and the write
            if no_space(exc):
                self._disk_full(0)
            raise

    def _write(self) -> None:
        frames = [f for f, _ in self._frames]
        k0 = self.written
        k1 = k0 + len(frames)
        eids = self.edge_ids
        for ds, values in ((self._step, [f.step for f in frames]),
                           (self._time, [f.time for f in frames]),
                           (self._rho, [f.rho_gen for f in frames])):
            ds.resize((k1,))
            ds[k0:k1] = np.asarray(values)
        for path_, attr, _kind, _unit in self._series:
            if attr == "_lower":
                block = np.stack([-self.prob.edges.h_lo[eids] * f.rho_gen for f in frames])
            elif attr == "_upper":
                block = np.stack([self.prob.edges.h_hi[eids] * f.rho_gen for f in frames])
            else:  # the frames hold the recorded columns only (`append`)
                block = np.stack([np.asarray(getattr(f, attr), dtype=np.float64)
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
        if self.full:
            return
        checkpoint.write(self._f, step, self.written, time, state, metrics_state)

    def close(self, status: str, metrics: Metrics | None = None,
              extra: dict[str, object] | None = None) -> None:
        """Flush, then record metrics and the final ``status`` (written last), and release
        the lock. After a full disk only the status is written (no metrics: the samples
        since the last checkpoint are missing, and `resume` recomputes them)."""
        try:
            try:
                self.flush()
            except DiskFullError:
                pass
            if self.full is not None:  # whatever the caller thought, the file is short
                status = self.full.status
            self._status[()] = status.encode()[:STATUS_LEN]
            kept = float(self._time[self.written - 1]) if self.written else None
            self._f.close()
            if not self.full:
                try:
                    self._finish(status, metrics, extra)
                except OSError as exc:  # the final write itself found the disk full
                    if not no_space(exc):
                        raise
                    self.full = DiskFullError(self.path, self.path.stat().st_size, 0,
                                              kept or 0.0, kept,
                                              self.prob.record.checkpoint_every > 0)
                    _mark(self.path, self.full.status)
        finally:
            self.lock.release()
        if self.full is not None:  # never "wrote" for a file short of what it was asked
            raise self.full

    def _finish(self, status: str, metrics: Metrics | None,
                extra: dict[str, object] | None) -> None:
        with h5py.File(self.path, "r+", locking=False) as f:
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

        lock = RunLock(path).acquire()
        try:
            preflight(path, prob)  # all it will need, read and checked before any write
            clear_status_flags(path)
            point = cls._cut(path, prob, backend)
            return cls(path, prob, backend, _lock=lock), point
        except BaseException:
            lock.release()
            raise

    @staticmethod
    def _cut(path: str | Path, prob: Problem, backend: str) -> dict:
        """Cut the file back to its active checkpoint; returns the checkpoint."""
        with h5py.File(path, "r+", libver=LIBVER, locking=False) as f:
            point = checkpoint.read(f) or {"step": 0, "samples": 0, "time": 0.0,
                                           "state": None, "metrics": None}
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
            par.create_dataset("scenario", data=prob.scenario_toml, dtype=h5py.string_dtype())
            par.attrs["backend"] = backend
            par.attrs["resumed_from_step"] = point["step"]
        return point


def recorded(prob: Problem) -> tuple[np.ndarray, np.ndarray, list[tuple[str, str, str, str]]]:
    """The ids of the agents and edges ``prob`` records (``record.agents``/``edges``,
    seeded) and the series written for them (`AGENT_SERIES` if any agent, `EDGE_SERIES` if
    any edge, and under imperfect links their part of `LINK_SERIES`)."""
    rec = prob.record
    agent_ids = recorded_ids(rec.agents, prob.n, prob.run.seed, 11)
    edge_ids = recorded_ids(rec.edges, prob.l, prob.run.seed, 12)
    links = LINK_SERIES if prob.links.viewed else ()
    series = [s for s in (*AGENT_SERIES, *EDGE_SERIES, *links)
              if (agent_ids if s[2].startswith("n") else edge_ids).size]
    return agent_ids, edge_ids, series


def item_shape(kind: str, agents: int, edges: int, dims) -> tuple[int, ...]:
    """One sample's shape of a series of item ``kind`` (`engine.io.layout.AGENT_SERIES`)
    for ``agents`` recorded agents and ``edges`` recorded edges of a problem of ``dims``."""
    return {"nd": (agents, dims.d), "nm": (agents, dims.m),
            "n3m": (agents, OBSERVER_ORDER, dims.m), "n2": (agents, 2), "l": (edges,),
            "l2": (edges, 2), "": ()}[kind]


def checkpoint_shapes(prob: Problem) -> tuple[dict[str, tuple[int, ...]],
                                                 dict[str, tuple[int, ...]]]:
    """The shapes a checkpoint slot holds for ``prob``: its state arrays by name (`State.named`
    of the initial state, what is latched included) and the metrics accumulator's
    (`engine.metrics.state_shapes`)."""
    return ({name: a.shape for name, a in prob.initial.named().items()},
            state_shapes(prob.n))


def preflight(path: str | Path, prob: Problem) -> None:
    """Read and check everything `H5MDWriter.reopen` will use, before it writes a byte: the
    checkpoint (its state shaped as ``prob``'s), the clock, every recorded series and
    summary with its sample shape, and the parameters it rewrites. A damaged file is
    refused (`RunFileError` naming the path inside it) and left as it was."""
    agent_ids, edge_ids, series = recorded(prob)
    agents, edges = agent_ids.size, edge_ids.size
    want: dict[str, tuple[int, ...]] = {f"{CLOCK}/{name}": () for name in ("step", "time",
                                                                          "value")}
    want.update({f"{p}/value": item_shape(kind, agents, edges, prob.dims)
                 for p, _, kind, _ in series})
    want.update({f"observables/summary/{name}/value": shape for name, shape in SUMMARY.items()})
    try:
        with h5py.File(path, "r", libver=LIBVER, locking=False, swmr=True) as f:
            for name, item in want.items():
                ds = f.get(name)
                if not isinstance(ds, h5py.Dataset) or ds.shape[1:] != item \
                        or ds.maxshape[0] is not None:
                    raise RunFileError(f"{path}: {name} is missing or not a series of "
                                       f"samples shaped {list(item)}; cannot resume it")
            for name in ("parameters/status", "parameters/scenario"):
                if not isinstance(f.get(name), h5py.Dataset):
                    raise RunFileError(f"{path}: {name} is missing; cannot resume it")
            point = checkpoint.read(f)
            if prob.record.checkpoint_every > 0:  # where the resumed run's checkpoints go
                checkpoint.check_slots(f, *checkpoint_shapes(prob))
            clock = int(f[f"{CLOCK}/time"].shape[0])
    except (KeyError, ValueError, TypeError, OSError) as exc:
        raise RunFileError(f"{path}: its checkpoint cannot be read ({exc}); cannot resume "
                           "it") from None
    if point is None:
        return
    if not 0 <= point["samples"] <= clock or point["step"] < 0:
        raise RunFileError(f"{path}: its checkpoint names {point['samples']} samples at step "
                           f"{point['step']}, not a point of the file; cannot resume it")
    expected, metrics_shapes = checkpoint_shapes(prob)
    q_shape = prob.initial.q.shape  # what is latched at sampling instants, [n, m] each
    if prob.time.control_every > 0:
        expected.update(dict.fromkeys(HELD_NAMES, q_shape))
    if prob.sensing.sampled:
        expected.update(dict.fromkeys(SENSED_NAMES, q_shape))
    for name, shape in expected.items():
        got = point["state"].get(name)
        if got is None or got.shape != shape or not np.isfinite(got).all():
            raise RunFileError(f"{path}: checkpoint/{name} is missing, not shaped "
                               f"{list(shape)} or not finite; cannot resume it")
    metrics = point["metrics"]
    expected = {"scalars": None, "last_bad_obs": (3, prob.n)} if "scalars" in metrics \
        else metrics_shapes
    for name, shape in expected.items():
        if name not in metrics or (shape is not None and np.shape(metrics[name]) != shape):
            raise RunFileError(f"{path}: the checkpoint's metrics state {name!r} is missing "
                               "or misshapen; cannot resume it")
    for name, value in metrics.items():  # NaN is a value here ("never"); text is not
        if np.asarray(value).dtype.kind not in "biuf":
            raise RunFileError(f"{path}: the checkpoint's metrics state {name!r} is not "
                               "numbers; cannot resume it")


def _mark(path: Path, status: str) -> None:
    """Write ``status`` into the closed run file's ``/parameters/status`` (the fixed-length
    dataset needs no new space); best effort: the disk may refuse even that."""
    try:
        with h5py.File(path, "r+", locking=False) as f:
            f["parameters/status"][()] = status.encode()[:STATUS_LEN]
    except OSError:
        pass


def _reason(exc: OSError) -> str:
    """The OS's words for an h5py OSError ('Permission denied', 'Read-only file system')."""
    text = str(exc)
    for key in ("error message = '", "errno = "):
        if key in text:
            return text.split(key, 1)[1].split("'", 1)[0].split(",")[0]
    return exc.strerror or text.split("(", 1)[0].strip()


class BackgroundWriter:
    """Runs an `H5MDWriter` on its own thread, so the simulation only pays for the copy.

    Calls are queued in order (frames, checkpoints, close) on a bounded queue; h5py releases
    the GIL while HDF5 compresses and writes chunks, so stepping continues meanwhile. The
    queue holds at most ``record.buffer_mb`` of whole frames (at least two), and the writer
    keeps only the recorded columns, so its memory stays within about twice its buffer;
    when the disk is slower than the simulation, the simulation waits. An error on the
    writer thread is raised by the next call.
    """

    def __init__(self, writer: H5MDWriter) -> None:
        import queue
        import threading

        self.writer = writer
        self.path = writer.path
        prob = writer.prob
        whole = frame_bytes(prob.dims, prob.l)  # the queue holds whole frames
        depth = min(writer.batch, int(prob.record.buffer_mb * 2**20) // whole)
        self._queue: queue.Queue = queue.Queue(maxsize=max(2, depth))
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._work, name="h5md-writer", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            method, args = item
            if self._error is None or method == "close":  # close always runs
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
