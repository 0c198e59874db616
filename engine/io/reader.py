"""Read a run file written by `engine.io.writer.H5MDWriter` (layout: docs/output.md).

``open_run(path)`` returns a `RunFile`: the scenario, status, metrics, ``times`` and lazy
per-quantity access, e.g. ``run.position("arms")[t0:t1, ids]`` (joint angles in the
recorded columns) or ``run.select("particles/arms/joint_angle", agents=[3, 17])`` (by
agent id). A file
left by a killed writer (still flagged as open for SWMR writing) is opened in SWMR read
mode, so a live run can be followed too (``run.refresh()`` sees new samples).

Every problem with a file is a `RunFileError` with a one-line reason.
"""

from __future__ import annotations

import functools
from pathlib import Path

import h5py
import numpy as np

from ..config.schema import Scenario
from ..config.validation import scenario_from_dict
from ..errors import PPCSwarmError, RunFileError, require
from ..metrics import SUMMARY
from . import checkpoint
from .layout import AGENT_SERIES, CLOCK, EDGE_SERIES, FORMAT_VERSION, RENAMED


def _open(path: Path) -> h5py.File:
    if not path.exists():
        raise RunFileError(f"{path}: no such file")
    if not path.is_file():
        raise RunFileError(f"{path}: not a file")
    with open(path, "rb") as fh:
        if fh.read(8) != b"\x89HDF\r\n\x1a\n":
            raise RunFileError(f"{path}: not an HDF5 file")
    try:
        return h5py.File(path, "r")
    except OSError:
        pass
    from .h5clear import stored_eof

    try:  # a cut file would make the SWMR open below retry its missing metadata forever
        eof = stored_eof(path)
    except ValueError:
        eof = 0
    if path.stat().st_size < eof:
        raise RunFileError(f"{path}: HDF5 file is truncated or damaged (truncated file: "
                           f"{path.stat().st_size} of {eof} bytes)")
    try:  # a writer killed in SWMR mode leaves the file marked as open for writing
        return h5py.File(path, "r", swmr=True)
    except OSError as exc:
        if "lock" in str(exc).lower():
            from .lock import describe, holder

            raise RunFileError(f"{path}: locked by a process writing it ({describe(holder(path))}"
                               "); retry once it has finished") from None
        reason = str(exc).split("(", 1)[0].strip() or "unreadable"
        raise RunFileError(f"{path}: HDF5 file is truncated or damaged ({reason})") from None


def _damaged(path: Path, name: str, expected: str) -> RunFileError:
    """The one line for a run file whose ``/name`` (a path inside it, ``@`` an attribute)
    is missing or not ``expected``."""
    return RunFileError(f"{path}: /{name} is missing or not {expected}; the file is damaged "
                        "or was not written by ppc-swarm")


class RunFile:
    """An open run file (`open_run`); close it, or use it as a context manager.

    Parameters
    ----------
    path : str or Path
        A run file written by ppc-swarm.

    Examples
    --------
    >>> from engine import build_problem, load_scenario, open_run, simulate
    >>> _ = simulate(build_problem(load_scenario("paper", {"run.t_end": 0.2})),
    ...              out="example.h5", overwrite=True)
    >>> with open_run("example.h5") as run:
    ...     run.status, float(run.times[-1]), run.agent_ids.tolist()
    ('complete', 0.2, [0, 1, 2, 3])
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.h5 = _open(self.path)
        try:
            creator = self.h5["h5md/creator"].attrs["name"]
        except (KeyError, OSError):
            self.h5.close()
            raise RunFileError(
                f"{self.path}: not a ppc-swarm run file (no /h5md/creator)") from None
        creator = creator.decode() if isinstance(creator, bytes) else str(creator)
        if creator != "ppc-swarm":
            self.h5.close()
            raise RunFileError(f"{self.path}: written by {creator!r}, not ppc-swarm")
        raw = self.h5["parameters"].attrs.get("format_version", 0) \
            if "parameters" in self.h5 else 0
        if np.asarray(raw).dtype.kind not in ("i", "u", "f"):
            self.h5.close()
            raise _damaged(self.path, "parameters@format_version", "a number")
        version = int(raw)
        if version > FORMAT_VERSION:
            self.h5.close()
            raise RunFileError(f"{self.path}: format version {version} is newer than this "
                               f"ppc-swarm reads ({FORMAT_VERSION}); upgrade ppc-swarm")
        try:  # touch the metadata every reader needs: a truncated file fails here, once
            dict(self.h5["parameters"].attrs)
            self.h5["parameters/scenario"][()]
            self.h5[f"{CLOCK}/time"].shape  # noqa: B018
        except (OSError, RuntimeError, KeyError, ValueError) as exc:
            self.h5.close()
            reason = str(exc).split("(", 1)[0].strip()
            raise RunFileError(f"{self.path}: HDF5 file is truncated or damaged ({reason})"
                               ) from None
        try:
            self._check_layout()
        except BaseException:
            self.h5.close()
            raise

    def _check_layout(self) -> None:
        """Refuse (`RunFileError` naming the path inside the file) a file missing what the
        readers use, or holding it with the wrong type or rank: the datasets of the layout
        (docs/output.md), the attributes read as numbers, the stored scenario (TOML of a
        valid scenario), and, once the run has ended, one length for every series."""
        def bad(name: str, expected: str) -> RunFileError:
            return _damaged(self.path, name, expected)

        h5 = self.h5
        numeric = ("i", "u", "f")
        want: list[tuple[str, tuple[str, ...], tuple[int, ...]]] = [
            (f"{CLOCK}/step", ("i", "u"), (1,)), (f"{CLOCK}/time", ("f",), (1,)),
            (f"{CLOCK}/value", ("f",), (1,)), ("particles/virtual/id", ("i", "u"), (1,)),
            ("parameters/status", ("S", "O"), (0,)), ("parameters/scenario", ("S", "O"), (0,)),
        ]
        if "connectivity/recorded_edges" in h5 or self.format_version >= 2:
            want.append(("connectivity/recorded_edges", ("i", "u"), (1,)))
        want.append(("parameters/edges" if "parameters/edges" in h5 else "connectivity/edges",
                     ("i", "u"), (2,)))
        for name, kinds, ranks in want:
            ds = h5.get(name)
            if not isinstance(ds, h5py.Dataset) or ds.dtype.kind not in kinds \
                    or ds.ndim not in ranks:
                raise bad(name, f"a dataset of rank {ranks[0]}")
        agents = h5["particles/virtual/id"].shape[0]
        edges = h5["connectivity/recorded_edges"].shape[0] \
            if "connectivity/recorded_edges" in h5 else 1
        series = [(p, (3, 4)) for p, *_ in AGENT_SERIES if agents] + \
            [(p, (2,)) for p, *_ in EDGE_SERIES if edges]
        if "observables/summary" in h5 or self.format_version >= 2:  # summaries: all or none
            series += [(f"observables/summary/{name}", (1 + len(shape),))
                       for name, shape in SUMMARY.items()]
        lengths = {CLOCK: h5[f"{CLOCK}/time"].shape[0]}
        for element, ranks in series:
            name = f"{self._stored(element)}/value"
            ds = h5.get(name)
            if ds is None and element.startswith("observables/edges/"):
                continue  # bounds of files before they were recorded
            width = None if element.startswith("observables/summary") else (
                agents if ranks[0] > 2 else edges)  # one column per recorded agent or edge
            if not isinstance(ds, h5py.Dataset) or ds.dtype.kind not in numeric \
                    or ds.ndim not in ranks or (width is not None and ds.shape[1] != width):
                raise bad(name, "a series of the recorded agents or edges")
            lengths[name] = ds.shape[0]
        attrs = h5["parameters"].attrs
        for key in ("n", "l", "seed", "dt"):  # format_version: checked on opening
            value = attrs.get(key)
            if (value is None and key in ("n", "l")) or (
                    value is not None and np.asarray(value).dtype.kind not in numeric):
                raise bad(f"parameters@{key}", "a number")
        if not isinstance(attrs.get("backend", ""), str | bytes):
            raise bad("parameters@backend", "text")
        try:
            self.scenario  # noqa: B018  (parsed once: a stored scenario that does not read)
        except (ValueError, PPCSwarmError) as exc:
            raise RunFileError(f"{self.path}: its stored scenario (/parameters/scenario) is "
                               f"not a valid scenario ({str(exc).splitlines()[0][:160]})") from None
        status = self.status
        if status != "running" and len(set(lengths.values())) > 1:
            short = min(lengths, key=lengths.get)
            raise RunFileError(f"{self.path}: /{short} holds {lengths[short]} samples, the "
                               f"clock {lengths[CLOCK]}; the file is damaged")

    def __enter__(self) -> RunFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close the file."""
        self.h5.close()

    def refresh(self) -> None:
        """See samples appended by a live writer since opening (SWMR)."""
        if self.h5.swmr_mode:
            self.h5.visititems(lambda _n, o: o.refresh() if isinstance(o, h5py.Dataset) else None)

    # ------------------------------------------------------------------ what the run was

    @functools.cached_property
    def scenario(self) -> Scenario:
        """The resolved scenario the run used (parsed once per open file, when it is opened; a
        resume that rewrites it meanwhile is seen by the next `open_run`)."""
        import tomllib

        text = self.h5["parameters/scenario"][()]
        text = text.decode() if isinstance(text, bytes) else text
        return scenario_from_dict(tomllib.loads(text))

    @property
    def status(self) -> str:
        """'complete', 'failed: …', 'error: …' or 'running' (a killed or live run)."""
        par = self.h5["parameters"]
        raw = par.attrs["status"] if "status" in par.attrs else par["status"][()]
        if isinstance(raw, np.ndarray) and raw.ndim == 0:
            raw = raw[()]
        if isinstance(raw, bytes):
            return raw.decode(errors="replace").rstrip("\x00")
        if not isinstance(raw, str):
            raise RunFileError(f"{self.path}: /parameters status is not text")
        return raw

    @property
    def metrics(self) -> dict[str, np.ndarray]:
        """Metrics stored at the end of the run (empty for a killed run)."""
        grp = self.h5.get("parameters/metrics")
        if grp is None:
            return {}
        if not isinstance(grp, h5py.Group):
            raise RunFileError(f"{self.path}: /parameters/metrics is not a group; the file "
                               "is damaged")
        out = {f"@{k}": np.asarray(v) for k, v in grp.attrs.items()}
        out.update({f"/{k}": np.asarray(grp[k][()]) for k in grp})
        for where, value in out.items():
            if not (np.issubdtype(value.dtype, np.number) or value.dtype == bool):
                raise _damaged(self.path, f"parameters/metrics{where}", "numbers")
        return dict(sorted((where[1:], value) for where, value in out.items()))

    @property
    def attrs(self) -> dict[str, object]:
        """Attributes of /parameters (backend, seed, versions, n, l, dt, …)."""
        return dict(self.h5["parameters"].attrs)

    @property
    def format_version(self) -> int:
        """``/parameters@format_version`` (0 for files written before versioning)."""
        return int(self.h5["parameters"].attrs.get("format_version", 0))

    @property
    def checkpoint(self) -> dict[str, float] | None:
        """Step, sample count and time of the active checkpoint, or None."""
        try:
            return checkpoint.read(self.h5, state=False)
        except (KeyError, ValueError, TypeError, OSError) as exc:
            raise RunFileError(f"{self.path}: its checkpoint (/checkpoint) cannot be read "
                               f"({str(exc).split('(')[0].strip()}); the file is damaged") from None

    # ------------------------------------------------------------------ the samples

    @property
    def times(self) -> np.ndarray:
        """[T] sample times (s)."""
        return self.h5[f"{CLOCK}/time"][()]

    @property
    def steps(self) -> np.ndarray:
        """[T] step indices."""
        return self.h5[f"{CLOCK}/step"][()]

    @property
    def edges(self) -> np.ndarray:
        """[l, 2] 0-based agent ids of every edge's ends (the whole graph, whatever was
        recorded; `/connectivity/edges` marks unrecorded ends −1, as H5MD asks)."""
        if "parameters/edges" in self.h5:
            return self.h5["parameters/edges"][()]
        return self.h5["connectivity/edges"][()]

    @property
    def agent_ids(self) -> np.ndarray:
        """[m] ids of the agents whose series were recorded (all, or a seeded subset)."""
        return self.h5["particles/virtual/id"][()]

    def require_agents(self, purpose: str) -> None:
        """Refuse (`RunFileError`) a file that records no per-agent series, for ``purpose``
        ("export", "animate")."""
        if self.agent_ids.size == 0:
            raise RunFileError(f"{self.path}: records no agents (record.agents = none); "
                               f"nothing to {purpose}")

    @property
    def edge_ids(self) -> np.ndarray:
        """[k] ids of the edges whose series were recorded."""
        return self.h5["connectivity/recorded_edges"][()]

    def elements(self) -> list[str]:
        """Paths of every time series in the file, by their current names (the names of
        format version < 2 are translated)."""
        out: list[str] = []
        self.h5.visititems(lambda name, obj: out.append(name.rsplit("/", 1)[0])
                           if isinstance(obj, h5py.Dataset) and name.endswith("/value") else None)
        if self.format_version < 2:
            current = {old: new for new, old in RENAMED.items()}
            out = [current.get(name, name) for name in out]
        return sorted(out)

    def _stored(self, element: str) -> str:
        """The path under which this file stores ``element`` (its name before format 2)."""
        return RENAMED.get(element, element) if self.format_version < 2 else element

    def value(self, element: str) -> h5py.Dataset:
        """The lazy ``value`` dataset of one time series.

        Parameters
        ----------
        element : str
            The series' path, e.g. ``"particles/arms/joint_angle"`` or
            ``"observables/summary/generator_margin_min"`` (`elements` lists them; files before
            format version 2 answer to the same names).

        Returns
        -------
        h5py.Dataset
            [T, ...] values; slicing it reads only the chunks the slice touches.

        Raises
        ------
        RunFileError
            No such series, with the names recorded.
        """
        try:
            return self.h5[f"{self._stored(element)}/value"]
        except KeyError:
            raise RunFileError(f"{self.path}: no time series {element!r} (recorded: "
                               f"{', '.join(self.elements())})") from None

    def unit(self, element: str) -> str:
        """The unit the file wrote on one time series (UDUNITS, for the run's plants: "rad",
        "m s-1"; the observer's three: "rad, rad s-1, rad s-2"), or "" where it wrote none
        (a swarm that mixes plants of different units) or did not record the series."""
        try:
            raw = self.value(element).attrs.get("unit", b"")
        except RunFileError:  # not recorded
            return ""
        return raw.decode() if isinstance(raw, bytes) else str(raw)

    def position(self, group: str = "virtual") -> h5py.Dataset:
        """The positions of the virtual agents or the arms, lazily.

        Parameters
        ----------
        group : {"virtual", "arms"}
            ``"virtual"``: φ [T, m, d] (m); ``"arms"``: q [T, m, joints] (rad); m is the number
            of recorded agents.

        Returns
        -------
        h5py.Dataset
            The positions, read by slicing.
        """
        if group == "arms":
            return self.value("particles/arms/joint_angle")
        return self.value(f"particles/{group}/position")

    def select(self, element: str, times: slice = slice(None),
               agents: list[int] | np.ndarray | None = None) -> np.ndarray:
        """Read one series for a time slice and a list of agent (or edge) ids.

        Parameters
        ----------
        element : str
            The series' path (`value`).
        times : slice
            Sample indices.
        agents : sequence of int, optional
            0-based agent ids (edge ids for ``observables/edges/...``), not column numbers;
            default all recorded.

        Returns
        -------
        numpy.ndarray
            [T', len(agents), ...] values, in the order asked for; only the chunks holding them
            are read.

        Raises
        ------
        RunFileError
            An id that was not recorded.

        Examples
        --------
        >>> from engine import open_run
        >>> with open_run("example.h5") as run:  # written by RunFile's example
        ...     run.select("particles/arms/joint_angle", slice(0, 3), agents=[3, 1]).shape
        (3, 2, 2)
        """
        ds = self.value(element)
        if agents is None:
            return self._read(ds, (times,))
        ids = self.edge_ids if element.startswith("observables/edges") else self.agent_ids
        cols = np.searchsorted(ids, agents)
        if np.any(cols >= ids.size) or np.any(ids[np.minimum(cols, ids.size - 1)] != agents):
            missing = sorted(set(np.atleast_1d(agents).tolist()) - set(ids.tolist()))
            raise RunFileError(f"{self.path}: ids {missing[:10]} were not recorded in {element}")
        return self._read(ds, (times, cols))

    def _read(self, ds: h5py.Dataset, sel: tuple) -> np.ndarray:
        try:
            if len(sel) == 2:
                # h5py reads only the chunks of an increasing column list: read the sorted
                # unique columns, then put them in the order asked for
                wanted = np.atleast_1d(sel[1])
                cols, back = np.unique(wanted, return_inverse=True)
                block = ds[sel[0], cols.tolist()]
                return block[:, back.reshape(wanted.shape)]
            return ds[sel[0]]
        except (OSError, RuntimeError) as exc:
            raise RunFileError(f"{self.path}: corrupt data in {ds.name} ({exc})") from None

    def verify(self, samples: int | None = None) -> int:
        """Read every chunk of every dataset, so that HDF5's Fletcher-32 checks them.

        Parameters
        ----------
        samples : int, optional
            Check the time series over their first ``samples`` samples only (what `resume`
            keeps); default all.

        Returns
        -------
        int
            The number of datasets read.

        Raises
        ------
        RunFileError
            Names the first dataset whose data does not read back.
        """
        count = 0
        datasets: list[h5py.Dataset] = []
        self.h5.visititems(lambda _n, o: datasets.append(o) if isinstance(o, h5py.Dataset)
                           else None)
        for ds in datasets:
            try:
                if ds.chunks is None or ds.size == 0:
                    ds[()]
                    count += 1
                    continue
                series = ds.maxshape and ds.maxshape[0] is None
                if series and samples is not None:
                    if samples == 0:
                        continue
                    sel = (slice(0, min(samples, ds.shape[0])),) + (slice(None),) * (ds.ndim - 1)
                    chunks = ds.iter_chunks(sel)
                else:
                    chunks = ds.iter_chunks()
                for chunk in chunks:
                    ds[chunk]
                    count += 1
            except (OSError, RuntimeError) as exc:
                raise RunFileError(f"{self.path}: corrupt data in {ds.name} "
                                   f"({str(exc).split('(')[0].strip()})") from None
        return count

    def to_xarray(self, lazy: bool = True):
        """The per-agent and per-edge series as an ``xarray.Dataset`` (the ``xarray`` extra).

        Parameters
        ----------
        lazy : bool
            True: each variable is a dask array over the file's own HDF5 chunks, so a selection
            reads only the chunks it touches and memory stays bounded on files larger than RAM
            (keep this file open while computing); False: read everything into memory.

        Returns
        -------
        xarray.Dataset
            Variables named ``group_element`` (``arms_joint_angle`` …) over the dimensions
            ``time``, ``agent`` (or ``edge``) and ``axis`` (the components).

        Examples
        --------
        >>> from engine import open_run
        >>> with open_run("example.h5") as run:  # written by RunFile's example
        ...     ds = run.to_xarray()
        ...     float(ds["arms_joint_angle"].isel(agent=0, axis=0).mean("time").compute()) != 0
        True
        """
        xr = require("xarray", "xarray", "RunFile.to_xarray")
        da = require("dask.array", "xarray", "RunFile.to_xarray(lazy=True)") if lazy else None
        t = self.times
        data = {}
        for element in self.elements():
            ds = self.value(element)
            name = element.replace("particles/", "").replace("observables/", "").replace("/", "_")
            dims = ["time"]
            if ds.ndim >= 2:
                dims.append("edge" if element.startswith("observables/edges") else "agent")
            if element.startswith("observables/summary") and ds.ndim == 2:
                dims[1] = "state"
            dims += {4: ["state", "axis"], 3: ["axis"]}.get(ds.ndim, [])
            values = (da.from_array(ds, chunks=ds.chunks or ds.shape, lock=True, name=False)
                      if da is not None else self._read(ds, (slice(None),)))
            data[name] = (dims[: ds.ndim], values)
        coords = {"time": t}
        if "particles/virtual/id" in self.h5:
            coords["agent"] = self.agent_ids
        coords["edge"] = self.edge_ids
        return xr.Dataset(data, coords=coords, attrs={"status": self.status})


def open_run(path: str | Path) -> RunFile:
    """Open a run file for reading (read-only; a live writer's file in SWMR mode).

    Parameters
    ----------
    path : str or Path
        A run file written by ppc-swarm (``run``, ``resume``, ``report``, ``sweep``).

    Returns
    -------
    RunFile
        The open file: use it as a context manager, or close it.

    Raises
    ------
    RunFileError
        A missing, foreign, truncated or damaged file, with a one-line reason.

    Examples
    --------
    >>> from engine import build_problem, load_scenario, open_run, simulate
    >>> _ = simulate(build_problem(load_scenario("paper", {"run.t_end": 0.1})),
    ...              out="opened.h5", overwrite=True)
    >>> with open_run("opened.h5") as run:
    ...     run.status, run.position("virtual").shape
    ('complete', (11, 4, 2))
    """
    return RunFile(path)
