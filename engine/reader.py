"""Read a run file written by `engine.output.H5MDWriter`.

``open_run(path)`` returns a `RunFile`: the scenario, status, metrics, ``times`` and lazy
per-quantity access (``run.value("particles/arms/position")[t0:t1, ids]``). Files left by
a killed writer (still flagged as open for SWMR writing) are opened in SWMR read mode.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from .scenario import Scenario, scenario_from_dict


class RunFileError(ValueError):
    """A file that is missing, not HDF5, not ours, truncated or corrupt."""


def _open(path: Path) -> h5py.File:
    if not path.exists():
        raise RunFileError(f"{path}: no such file")
    if not h5py.is_hdf5(path):
        raise RunFileError(f"{path}: not an HDF5 file")
    try:
        return h5py.File(path, "r")
    except OSError:
        try:  # a writer killed in SWMR mode leaves the file marked as open for writing
            return h5py.File(path, "r", swmr=True)
        except OSError as exc:
            raise RunFileError(f"{path}: cannot be opened ({exc})") from None


class RunFile:
    """An open run file; close it, or use it as a context manager."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.h5 = _open(self.path)
        try:
            creator = self.h5["h5md/creator"].attrs["name"]
        except KeyError:
            self.h5.close()
            raise RunFileError(
                f"{self.path}: not a ppc-swarm run file (no /h5md/creator)") from None
        if creator != "ppc-swarm":
            self.h5.close()
            raise RunFileError(f"{self.path}: written by {creator!r}, not ppc-swarm")

    def __enter__(self) -> RunFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close the file."""
        self.h5.close()

    @property
    def scenario(self) -> Scenario:
        """The resolved scenario the run used."""
        import tomllib

        text = self.h5["parameters/scenario"][()]
        text = text.decode() if isinstance(text, bytes) else text
        return scenario_from_dict(tomllib.loads(text))

    @property
    def status(self) -> str:
        """'complete', 'failed: …', 'error: …' or 'running' (a killed or live run)."""
        par = self.h5["parameters"]
        if "status" in par.attrs:
            return str(par.attrs["status"])
        raw = par["status"][()]
        return raw.decode().rstrip("\x00") if isinstance(raw, bytes) else str(raw)

    @property
    def metrics(self) -> dict[str, np.ndarray]:
        """Metrics stored at the end of the run (empty for a killed run)."""
        grp = self.h5.get("parameters/metrics")
        if grp is None:
            return {}
        out = {k: np.asarray(v) for k, v in grp.attrs.items()}
        out.update({k: grp[k][()] for k in grp})
        return dict(sorted(out.items()))

    @property
    def attrs(self) -> dict[str, object]:
        """Attributes of /parameters (backend, seed, versions, n, l, dt, …)."""
        return dict(self.h5["parameters"].attrs)

    @property
    def times(self) -> np.ndarray:
        """[T] sample times (s)."""
        return self.h5["particles/virtual/position/time"][()]

    @property
    def steps(self) -> np.ndarray:
        """[T] step indices."""
        return self.h5["particles/virtual/position/step"][()]

    @property
    def edges(self) -> np.ndarray:
        """[l, 2] 0-based edge endpoints."""
        return self.h5["connectivity/edges"][()]

    def value(self, element: str) -> h5py.Dataset:
        """The lazy ``value`` dataset of a time series, e.g. 'particles/arms/position'."""
        try:
            return self.h5[f"{element}/value"]
        except KeyError:
            raise RunFileError(f"{self.path}: no time series {element!r}") from None

    def position(self, group: str = "virtual") -> h5py.Dataset:
        """[T, n, 2] positions of 'virtual' agents (φ) or 'arms' (q), lazily."""
        return self.value(f"particles/{group}/position")


def open_run(path: str | Path) -> RunFile:
    """Open a run file; raises `RunFileError` with a one-line reason."""
    return RunFile(path)
