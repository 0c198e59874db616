"""Shared by the benchmark scripts: output folder, machine description, measurement
processes, HDF5 rows, bandwidth."""

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from engine.io.layout import AGENT_SERIES

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "results" / "scaling"


def machine() -> str:
    """CPU model, cores, memory, versions, fast_math: the line every table starts with."""
    from engine.io.provenance import machine as describe

    return describe()


def solver_label(keys: dict) -> str:
    """'scipy LSODA, rtol 1e-12, atol 1e-14': a reference run's solver, from a mapping with
    its ``method``, ``rtol`` and ``atol`` (a benchmark row, or a run file's ``[run]``)."""
    return f"scipy {keys['method']}, rtol {keys['rtol']:g}, atol {keys['atol']:g}"


def merged_rows(old: list[dict], new: list[dict], cases=()) -> list[dict]:
    """Tolerance rows (``case``, ``n``, ``arm_scheme``, ``engine_rtol``): ``old`` with those
    ``new`` has the same (case, n, scheme, tolerance) of replaced, then the rest of
    ``new``; ordered by case (as in ``cases``, then as first seen), n, the default scheme
    (RK4) first, and each from the loosest tolerance to the tightest (0, the default
    caps, first)."""
    def key(row: dict) -> tuple:
        return row["case"], row.get("n"), row["arm_scheme"], row["engine_rtol"]

    rows = {key(r): r for r in old}
    rows.update({key(r): r for r in new})
    order = list(dict.fromkeys([*cases, *(r["case"] for r in [*old, *new])]))
    return sorted(rows.values(), key=lambda r: (order.index(r["case"]), r.get("n") or 0,
                                                 r["arm_scheme"] != "rk4", r["arm_scheme"],
                                                 -r["engine_rtol"] if r["engine_rtol"] else -1))


#: The series a run is measured by against another (the Frame attributes `ppc-swarm
#: validate` holds to 1e-6), by their run-file paths from the layout's table.
SERIES = {attr: f"{path}/value" for path, attr, _, _ in AGENT_SERIES
          if attr in ("phi", "q", "xhat")}


def finished_series(path: Path, t_end: float | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """(the `SERIES` of a finished run file, each [T, n, ...], the ``[run]`` table of its
    scenario); refused: an unfinished one, or one whose horizon is not ``t_end`` (s)."""
    import tomllib

    import h5py

    with h5py.File(path, "r") as f:
        if f["parameters/status"][()].decode() != "complete":
            raise SystemExit(f"{path}: not a finished run")
        run = tomllib.loads(f["parameters/scenario"][()].decode())["run"]
        if t_end is not None and abs(run["t_end"] - t_end) > 1e-12:
            raise SystemExit(f"{path}: a run over {run['t_end']:g} s, not {t_end:g} s")
        return {name: f[p][()] for name, p in SERIES.items()}, run


def long_run_optimization(n_max: int) -> bool:
    """Taichi's advanced IR passes as the engine chooses them (`choose_optimization`) for a
    20 s run of ``n_max`` agents at the benchmarks' fixed step of 1e-4 s (2·10⁵ steps):
    for a benchmark process that times runs of up to ``n_max`` agents, so that its step
    costs are those of a long run at scale (results/scaling/compile.md)."""
    from engine.executors.taichi.executor import choose_optimization

    return choose_optimization(n_max, 200_000)


def child_rows(module: str, args: list[str], timeout: float,
               cache: str | None = None) -> tuple[list[dict], str | None]:
    """Run ``python -m MODULE ARGS`` from the repository root, one measurement in a process
    of its own.

    Parameters
    ----------
    module : str
        The benchmark module, ``"scaling.throughput"`` say.
    args : list of str
        Its command-line arguments.
    timeout : float
        Seconds before the process is killed.
    cache : str, optional
        The Taichi offline cache folder it uses; by default a fresh empty one, so that its
        compile is cold.

    Returns
    -------
    rows : list of dict
        The JSON objects it printed, one per line that starts with ``{``.
    error : str or None
        Where it timed out, exited non-zero or printed no row: one line saying so (the
        arguments and its last line on stderr); None otherwise.
    """
    cmd = [sys.executable, "-m", module, *args]
    label = " ".join(args)
    with tempfile.TemporaryDirectory(prefix="ticache-") as fresh:
        env = {**os.environ, "TI_OFFLINE_CACHE_FILE_PATH": cache or fresh}
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                                  cwd=ROOT, env=env)
        except subprocess.TimeoutExpired:
            return [], f"{label}: timeout after {timeout:.0f} s"
    rows = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    if proc.returncode != 0 or not rows:
        tail = proc.stderr.strip().splitlines()[-1:] or ["no output"]
        return rows, f"{label}: {tail[0]}"
    return rows, None


def pyplot():
    """matplotlib.pyplot on the Agg backend, or None without matplotlib (tables only)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt


def write_rows_h5(path: Path, rows: list[dict], attrs: dict, series: dict | None = None,
                  group: str = "rows", mode: str = "w") -> None:
    """Rows (dicts with the same keys, or a superset) as one dataset per column under
    ``/<group>``, ``attrs`` on the root, optional ``series`` {name: {key: array}} under
    ``/series/<name>``. Strings are UTF-8; missing values NaN (numbers) or ''. ``mode="a"``
    adds a second table to an existing file."""
    import h5py

    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys and not isinstance(r[k], dict | list)]
    with h5py.File(path, mode) as f:
        f.attrs.update({k: v for k, v in attrs.items()})
        grp = f.create_group(group)
        for k in keys:
            vals = [r.get(k) for r in rows]
            if all(isinstance(v, bool | int | float | np.number) or v is None for v in vals):
                grp[k] = np.array([np.nan if v is None else float(v) for v in vals])
            else:
                grp.create_dataset(k, data=["" if v is None else str(v) for v in vals],
                                   dtype=h5py.string_dtype())
        for name, ser in (series or {}).items():
            g = f.create_group(f"series/{name}")
            for k, v in ser.items():
                g[k] = np.asarray(v)


def read_rows_h5(path: Path, group: str = "rows") -> tuple[list[dict], dict]:
    """The rows and series `write_rows_h5` wrote to ``path`` (numbers as float, or int where
    whole; strings as str)."""
    import h5py

    with h5py.File(path, "r") as f:
        cols = {k: f[group][k][()] for k in f[group]}
        series = {f"{a}/{b}": {k: v[()] for k, v in f[f"series/{a}/{b}"].items()}
                  for a in f.get("series", {}) for b in f[f"series/{a}"]}
    count = len(next(iter(cols.values()))) if cols else 0

    def value(v):
        if isinstance(v, bytes):
            return v.decode()
        v = float(v)
        return int(v) if v.is_integer() else v

    return [{k: value(c[i]) for k, c in cols.items()} for i in range(count)], series


def stream_bandwidth(threads: int, mb: int = 256, repeats: int = 10) -> dict[str, float]:
    """Measured memory bandwidth (GB/s) of a Taichi triad a = b + s c over three arrays of
    ``mb`` MiB each (f64) with ``threads`` threads, the best of ``repeats``, and numpy's
    ``add(x, y, out=z)`` (one thread); ``bandwidth_gb_s`` is the larger of the two. Writes
    count twice (write-allocate read and write-back). Taichi must be initialised already."""
    import taichi as ti

    n = mb * 2**20 // 8

    @ti.kernel
    def triad(a: ti.types.ndarray(), b: ti.types.ndarray(), c: ti.types.ndarray(),
              s: ti.f64):
        for i in range(a.shape[0]):
            a[i] = b[i] + s * c[i]

    a = ti.ndarray(ti.f64, n)
    b = ti.ndarray(ti.f64, n)
    c = ti.ndarray(ti.f64, n)
    b.fill(1.0)
    c.fill(2.0)
    triad(a, b, c, 0.5)
    ti.sync()
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        triad(a, b, c, 0.5)
        ti.sync()
        best = min(best, time.perf_counter() - t0)
    x, y, z = np.ones(n), np.full(n, 2.0), np.empty(n)
    nbest = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.add(x, y, out=z)  # numpy's own triad-like pass, one thread
        nbest = min(nbest, time.perf_counter() - t0)
    # a triad moves 4 arrays' worth: reads b and c, and a is read (write-allocate) and
    # written back, as `engine.executors.taichi.layout.traffic_per_step` counts writes
    taichi_gb = 4 * n * 8 / best / 1e9
    numpy_gb = 4 * n * 8 / nbest / 1e9
    return {"triad_gb_s": taichi_gb, "numpy_add_gb_s": numpy_gb,
            "bandwidth_gb_s": max(taichi_gb, numpy_gb), "threads": threads}
