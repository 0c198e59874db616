"""Sweeps: many scenario variants, one HDF5 file and one summary row each, local or on Dask.

A sweep is a TOML file (or the same given on the command line)::

    name = "gain-study"
    scenario = "strip"              # built-in name or a TOML path
    [grid]                          # the cartesian product of these lists
    "graph.n" = [1000, 10000]
    "generator.gain" = [0.1, 0.2]
    "run.seed" = [0, 1, 2]
    [set]                           # applied to every variant
    "run.t_end" = 10.0

Every variant is validated (`load_scenario`) before anything runs, so a bad key or value is
reported with the variant that has it. Each variant then runs ``python -m engine run`` in
a fresh process (Taichi's precision and thread count are fixed per process, and a crash
stays inside its variant) and writes ``<out>/<name>-<index>.h5``; its summary row is read
back from that file (status, metrics, timings), so the file is the single source of truth.
Rows are appended to ``<out>/summary.jsonl`` as variants finish (a killed sweep keeps its
finished rows, and a rerun skips variants whose file is complete), and
``<out>/summary.csv`` / ``summary.md`` are written at the end, in variant order.

Locally the variants run ``workers`` at a time (default 1: each variant already uses every
core). With ``scheduler="tcp://host:8786"`` they are submitted to that Dask cluster
instead (``pip install 'ppc-swarm[sweep]'``); ``out`` must then be a path every worker
can write (a shared file system).
"""

from __future__ import annotations

import csv
import itertools
import json
import signal
import subprocess
import sys
import threading
import time
import tomllib
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config.toml import toml_value
from ..errors import CommandInterrupted, ScenarioError
from ..io.paths import OwnedFolder
from ..runner import StopRequest
from .tasks import Pool

#: Summary columns read from each run file's metrics (see `engine.metrics.Metrics`).
METRIC_COLUMNS = (
    "generator_margin", "tracking_margin", "collision_clearance", "connectivity_clearance",
    "formation_error_final", "formation_settle", "tracking_error_final", "tracking_settle",
    "sigma_peak", "tau_peak", "generator_fails_at", "collision_at", "disconnection_at",
    "tracking_fails_at", "view_margin", "view_disagreement", "messages_lost", "messages_cut",
)
TOP_KEYS = {"name", "scenario", "grid", "set"}


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: the scenario, the grid (key → values) and the overrides every variant gets."""

    scenario: str
    grid: dict[str, tuple] = field(default_factory=dict)
    fixed: dict[str, Any] = field(default_factory=dict)
    name: str = "sweep"

    def variants(self) -> list[dict[str, Any]]:
        """The overrides of every variant, grid keys varying last-fastest."""
        keys = list(self.grid)
        combos = itertools.product(*(self.grid[k] for k in keys)) if keys else [()]
        return [{**self.fixed, **dict(zip(keys, combo, strict=True))} for combo in combos]


def load_sweep(path: str | Path) -> SweepSpec:
    """Read a sweep file: the scenario, the grid of keys and the keys set for every variant.

    Parameters
    ----------
    path : str or Path
        The sweep's TOML file.

    Returns
    -------
    SweepSpec
        The validated sweep.

    Raises
    ------
    ScenarioError
        Names the key and what was expected.

    Examples
    --------
    >>> from pathlib import Path
    >>> from engine.analysis.sweep import load_sweep
    >>> _ = Path("gains.toml").write_text('''
    ... scenario = "strip"
    ... [grid]
    ... "generator.gain" = [0.1, 0.2]
    ... [set]
    ... "graph.n" = 50
    ... "run.t_end" = 0.05
    ... "run.sample_dt" = 0.05
    ... ''')
    >>> spec = load_sweep("gains.toml")
    >>> [v["generator.gain"] for v in spec.variants()], spec.fixed["graph.n"]
    ([0.1, 0.2], 50)
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ScenarioError("sweep", str(path), "an existing TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("sweep", str(path), f"valid TOML ({exc})") from None
    return spec_from_dict(data, base=path.parent)


def spec_from_dict(data: dict[str, Any], base: Path | None = None) -> SweepSpec:
    """A `SweepSpec` from parsed TOML (relative scenario paths are taken from ``base``)."""
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise ScenarioError(f"sweep.{unknown[0]}", data[unknown[0]],
                            f"one of the keys {', '.join(sorted(TOP_KEYS))}")
    if "scenario" not in data or not isinstance(data["scenario"], str):
        raise ScenarioError("sweep.scenario", data.get("scenario"),
                            "a built-in scenario name or a TOML path")
    scenario = data["scenario"]
    if base is not None and scenario.endswith(".toml") and not Path(scenario).is_absolute():
        scenario = str((base / scenario).resolve())
    grid: dict[str, tuple] = {}
    for key, values in (data.get("grid") or {}).items():
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"sweep.grid.{key}", values, "a non-empty list of values")
        grid[key] = tuple(values)
    fixed = dict(data.get("set") or {})
    name = str(data.get("name", "sweep"))
    if not name.replace("-", "").replace("_", "").isalnum():
        raise ScenarioError("sweep.name", name, "letters, digits, '-' and '_' only")
    return SweepSpec(scenario, grid, fixed, name)


def sweep_from_args(file: str | None, scenario: str | None, name: str, grid: list[str],
                    fixed: list[str]) -> SweepSpec:
    """The sweep of ``ppc-swarm sweep``: a TOML file, or ``scenario`` with ``--grid`` axes
    (``section.key=[v1, v2]``); ``fixed`` (``section.key=value``) applies to every variant."""
    from dataclasses import replace

    from ..config.loading import parse_override

    if file:
        spec = load_sweep(file)
    else:
        if not scenario:
            raise ScenarioError("sweep", None, "a sweep TOML file or --scenario with --grid")
        data: dict[str, Any] = {"scenario": scenario, "name": name, "grid": {}, "set": {}}
        for text in grid:
            key, value = parse_override(text)
            data["grid"][key] = value if isinstance(value, list) else [value]
        spec = spec_from_dict(data)
    extra = dict(parse_override(text) for text in fixed)
    return replace(spec, fixed={**spec.fixed, **extra}) if extra else spec


def validate(spec: SweepSpec) -> list[dict[str, Any]]:
    """Check every variant before any compute, as its run would (the scenario, the problem's
    cross-field checks, its executor's); returns the variants."""
    from ..config.loading import load_scenario
    from ..executors import executor_class
    from ..problem import build_problem

    out = spec.variants()
    for index, overrides in enumerate(out):
        try:
            prob = build_problem(load_scenario(spec.scenario, overrides))
            executor_class(prob.run.backend).check(prob)
        except ScenarioError as exc:
            raise ScenarioError(f"variant {index} ({_label(overrides, spec)}): {exc.key}",
                                exc.value, exc.expected) from None
    return out


def _label(overrides: dict[str, Any], spec: SweepSpec) -> str:
    return ", ".join(f"{k}={overrides[k]}" for k in spec.grid) or "base"


# ---------------------------------------------------------------------- one variant


class _Stop(StopRequest):
    """SIGINT and SIGTERM caught while a local sweep runs (main thread only, as a run's
    `StopRequest`): the first passes the signal to every running variant (each stops at its
    next sample, checkpointed if its scenario has checkpoints, and says so in its file) and
    starts no more."""

    def __init__(self) -> None:
        super().__init__()
        self.children: set[subprocess.Popen] = set()
        self.lock = threading.Lock()

    def _handle(self, signum: int, _frame: object) -> None:
        with self.lock:
            first = self.signum is None
            self.signum = signum
            children = list(self.children)
        if first:
            for child in children:
                if child.poll() is None:
                    child.send_signal(signum)


#: The stop of the sweep running in this process (None outside one, or on Dask workers).
_STOP: _Stop | None = None


def run_variant(scenario: str, overrides: dict[str, Any], path: str,
                timeout: float | None = None) -> dict[str, Any]:
    """Run one variant in a fresh process into ``path`` and return its summary row.

    Runs on whichever machine calls it (a Dask worker, or this one). A variant that stops
    on a guard still gives a row (its status says where it stopped); one whose process
    fails gives a row with ``status = "error: …"``; one the sweep's stop reached gives its
    file's ``interrupted by …`` status, or ``interrupted before it started``.
    """
    # the sweep owns its --out folder: a rerun replaces the variant files it wrote before
    cmd = [sys.executable, "-m", "engine", "run", scenario, "--out", path, "--overwrite",
           "--quiet"]
    for key, value in overrides.items():
        cmd += ["--set", f"{key}={toml_value(value)}"]
    row: dict[str, Any] = {"file": Path(path).name, "overrides": overrides}
    stop = _STOP
    start = time.perf_counter()
    if stop is not None:
        with stop.lock:
            if stop.signum is not None:
                return {**row, "process_s": 0.0, "status": "interrupted before it started"}
            # its own session: a Ctrl-C at the terminal reaches the sweep only, which passes
            # it on once (a second SIGINT would stop a run without its checkpoint)
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    text=True, start_new_session=True)
            stop.children.add(proc)
    else:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _, stderr = proc.communicate(timeout=timeout)
        lines = stderr.strip().splitlines()
        err = (lines[-1] if lines else f"exit {proc.returncode}") \
            if proc.returncode not in (0, 3, 130, 143) else ""
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        err = f"timeout after {timeout} s"
    finally:
        if stop is not None:
            with stop.lock:
                stop.children.discard(proc)
    row["process_s"] = time.perf_counter() - start
    if err and not Path(path).exists():
        return {**row, "status": f"error: {err}"}
    row.update(read_row(path))
    if err and row["status"] in ("running", "complete"):
        row["status"] = f"error: {err}"
    return row


def read_row(path: str | Path) -> dict[str, Any]:
    """Status, timings and the `METRIC_COLUMNS` of a run file."""
    from ..errors import RunFileError
    from ..io.reader import open_run

    try:
        with open_run(path) as run:
            attrs, metrics, status = run.attrs, run.metrics, run.status
    except RunFileError as exc:
        return {"status": f"error: {exc}"}
    row: dict[str, Any] = {"status": status, "n": int(attrs.get("n", 0)),
                           "l": int(attrs.get("l", 0)),
                           "wall_s": float(attrs.get("wall_s", np.nan)),
                           "ns_per_agent_step": float(attrs.get("stats_ns_per_agent_step",
                                                                np.nan))}
    for key in METRIC_COLUMNS:
        value = metrics.get(key)
        row[key] = float(np.asarray(value).ravel()[0]) if value is not None else np.nan
    settle = metrics.get("observer_settle")
    if settle is not None and np.size(settle):
        arr = np.asarray(settle, dtype=float)
        row["observer_settle_worst"] = [float(np.max(r)) if not np.isnan(r).any() else np.nan
                                        for r in arr]
    return row


# ---------------------------------------------------------------------- the sweep


def run_sweep(spec: SweepSpec, out: str | Path, scheduler: str | None = None,
              workers: int = 1, timeout: float | None = None,
              progress: Callable[[int, int, dict], None] | None = None) -> list[dict[str, Any]]:
    """Run every variant of a sweep, each in its own process and run file.

    Every variant is validated before anything runs; a rerun skips finished variants.

    Parameters
    ----------
    spec : SweepSpec
        The sweep (`load_sweep`).
    out : str or Path
        The folder: one run file per variant and ``summary.{csv,md,jsonl}``.
    scheduler : str, optional
        A Dask scheduler's address (``tcp://host:8786``): submit the variants there (the
        folder must be shared); default local processes.
    workers : int
        Local variants run at once.
    timeout : float, optional
        Wall seconds a variant may take.
    progress : callable, optional
        ``progress(done, total, row)`` after each variant.

    Returns
    -------
    list of dict
        One row per variant, in variant order: status, timings, metrics.

    Examples
    --------
    >>> from engine.analysis.sweep import load_sweep, run_sweep
    >>> rows = run_sweep(load_sweep("gains.toml"), "gains")  # load_sweep's file
    >>> [r["status"] for r in rows]
    ['complete', 'complete']
    """
    variants = validate(spec)
    folder = OwnedFolder(Path(out).resolve(), "sweep")
    out = folder.path
    for name in SUMMARY_FILES:  # a user's own summary there is refused before any run
        folder.claim(name)
    log = out / "summary.jsonl"
    done = _finished(log)
    rows: dict[int, dict[str, Any]] = {}
    todo = []
    for index, overrides in enumerate(variants):
        path = out / f"{spec.name}-{index:04d}.h5"
        prev = done.get(index)
        if prev is not None and prev.get("overrides") == _plain(overrides) and path.exists() \
                and str(prev.get("status")).startswith(FINAL) \
                and read_row(path).get("status") == prev.get("status"):
            rows[index] = prev  # finished before: kept (an interrupted one runs again)
        else:
            todo.append((index, overrides, str(path)))
    global _STOP
    with _Stop() as stop:
        _STOP = None if scheduler else stop
        try:
            for index, row in _execute(spec.scenario, todo, scheduler, workers, timeout):
                row = {"variant": index, **_plain(row)}
                rows[index] = row
                with log.open("a") as fh:  # appended row by row: a kill keeps every one
                    fh.write(json.dumps(row) + "\n")
                folder.own("summary.jsonl")
                if progress is not None:
                    progress(len(rows), len(variants), row)
        finally:
            _STOP = None
    ordered = [rows[i] for i in range(len(variants))]
    write_summary(spec, ordered, folder)
    if stop.signum is not None:
        finished = sum(str(r["status"]).startswith(FINAL) for r in ordered)
        raise CommandInterrupted(stop.signum, (
            f"sweep interrupted by {signal.Signals(stop.signum).name}: {finished} of "
            f"{len(ordered)} variants finished, the rest stopped and marked interrupted in "
            f"{out / 'summary.md'}; the same sweep command continues it (finished variants "
            "are kept)"))
    return ordered


#: Statuses of a variant that has run to its end (kept when the sweep is run again).
FINAL = ("complete", "failed")
#: The files a sweep writes into its folder beside the variants' run files.
SUMMARY_FILES = ("summary.jsonl", "summary.csv", "summary.md")


def _execute(scenario: str, todo: list[tuple[int, dict, str]], scheduler: str | None,
             workers: int, timeout: float | None) -> Iterable[tuple[int, dict]]:
    if not todo:
        return
    if scheduler:
        with Pool(scheduler=scheduler) as pool:
            calls = [(scenario, ov, path, timeout) for _i, ov, path in todo]
            for k, row in pool.completed(run_variant, calls):
                yield todo[k][0], row
        return
    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        futures = {pool.submit(run_variant, scenario, ov, path, timeout): i
                   for i, ov, path in todo}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()


def _finished(log: Path) -> dict[int, dict[str, Any]]:
    out: dict[int, dict[str, Any]] = {}
    if log.exists():
        for line in log.read_text().splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:  # a line cut by a kill
                continue
            out[int(row["variant"])] = row
    return out


def _plain(x: Any) -> Any:
    """JSON-ready copy (tuples to lists, NaN kept as NaN)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def write_summary(spec: SweepSpec, rows: list[dict[str, Any]], folder: OwnedFolder) -> None:
    """``summary.csv`` and ``summary.md`` in ``folder``: one row per variant, grid keys
    first."""
    keys = list(spec.grid)
    cols = ["variant", *keys, "status", "n", "l", "wall_s", "ns_per_agent_step",
            *METRIC_COLUMNS, "file"]
    with folder.write("summary.csv") as tmp, tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in rows:
            w.writerow([_cell(r, c, keys) for c in cols])
    lines = [f"# Sweep `{spec.name}` of `{spec.scenario}`", "",
             "Fixed: " + (", ".join(f"`{k} = {v}`" for k, v in spec.fixed.items()) or "none"),
             "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(_cell(r, c, keys)) for c in cols) + " |")
    folder.write_text("summary.md", "\n".join(lines) + "\n")


def _cell(row: dict[str, Any], col: str, keys: list[str]) -> Any:
    if col in keys:
        return row.get("overrides", {}).get(col)
    return row.get(col, "")


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x).replace("|", "\\|")
