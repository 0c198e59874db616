"""Engine throughput against the numpy baseline, per family, n, precision and threads.

    python -m scaling.throughput [--sizes 4 100 1000 10000 100000 1000000]
                                 [--families strip sheet random] [--repeats 5]
                                 [--reference-span 20]

One step of the engine's default integrator (the cascade, docs/model.md §7.2) at a fixed
dt is the unit; the time-to-solution table multiplies it by the step count of the default
schedule (§7.3). The numba, JAX and C peers (`scaling.peers`; C with the system's compiler,
a row saying why where there is none) run in their own process, each
checked against the reference's right-hand side first. Each (precision, threads) pair runs in a
fresh process (both are fixed per process by `ti.init`), in fact two: one on Taichi's basic
IR passes and one on its advanced ones, each timing the (family, n) whose 20-s run chooses
its passes (`choose_optimization` of `schedule_20s`), so that every row costs what a real
run of that scenario costs. Each has an empty Taichi offline cache
(so the compile times are cold), and first reports its import and
``ti.init`` time and the machine's memory bandwidth with that many threads (a Taichi
triad), then for every (family, n): builds the problem, compiles (first call minus second,
reported apart: it is paid once per process and kernel), runs warm-up steps, then times
``repeats`` blocks of at least 0.2 s, each ending in ``ti.sync()``; median and min ns per
agent-step. Side by side, in the same script: the reference's numpy right-hand side
(`engine.model.rhs`) driven by the same fixed-step RK4 with the same dt, at every n that
fits ``--baseline-budget`` seconds, and the ratio baseline / engine per n; and for the
paper's case (n = 4) the adaptive scipy reference over ``--reference-span`` simulated
seconds against the engine's wall time over the same span.

``--rounds R`` runs every measurement process R times, in turn (engine, baseline, peers,
then again), and keeps each measurement's median round (`merge_rounds`): the machine's
drift over a pass then falls on the engine and the peers alike, and the table says how far
the rounds differed.

Cost growth: the exponent of a least-squares fit log(time per step) = p log n + c over
n ≥ 10⁴ (parallel kernels), per family. Memory: the engine's ndarray bytes per agent
(`engine.executors.taichi.layout.nbytes`) and the process's resident set after warm-up.
Memory bound: `layout.traffic_per_step` bytes per agent-step (nothing cached) divided by
the measured bandwidth (the better of a Taichi triad with the engine's threads and numpy's
one-thread add, writes counted twice) gives the floor a step cannot beat on this machine.

Writes ``results/scaling/throughput.{h5,md,png}`` (raw rows, table, plot).
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from .common import (
    OUT,
    child_rows,
    machine,
    pyplot,
    stream_bandwidth,
    write_rows_h5,
)

#: Horizon of the time-to-solution table (s): the paper's.
T_SOLUTION = 20.0
#: The largest fixed RK4 step whose 20 s paper run stays within 1e-6 of the reference in φ,
#: q and x̂ (results/scaling/timetosolution.md), and the smallest step of the engine's
#: schedule there: a fixed step must hold at the stiffest time, so the fixed-step peers and
#: the numpy baseline take PEER_DT / PAPER_H_MIN times the engine's smallest step of each
#: scenario, at most PEER_DT. Their RK4 is the engine's whole-loop RK4 (same right-hand
#: side, checked), so their error at a step is the engine's.
PEER_DT = 2.5e-4
PAPER_H_MIN = 0.01 / 30  # 29 Module II steps per sample at dt_max, rounded up for 2 substeps


def peer_step(engine_row: dict) -> float:
    """The fixed step (s) of the peers and the baseline for an engine row's scenario."""
    return min(PEER_DT, engine_row["h_min_20s"] * PEER_DT / PAPER_H_MIN)


def family_problem(family: str, n: int, extra: dict | None = None):
    """The built-in ``family`` at n agents (the paper's case: its own four) with the scenario
    keys ``extra``; certified by the family's construction only (``graph.certify_limit``
    0: no pebble game or rank of R, which benchmarks at 10⁶ need not pay)."""
    from engine import build_problem, load_scenario

    if family == "paper":
        return build_problem(load_scenario("paper", extra or {}))
    ov = {"graph.n": n, "graph.certify_limit": 0, **(extra or {})}
    return build_problem(load_scenario(family, ov))


def _rss_gb() -> float:
    with open("/proc/self/statm") as fh:
        import os

        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e9


def schedule_20s(prob) -> dict:
    """The default schedule of ``prob``'s scenario over `T_SOLUTION` s with 2001 samples:
    Module I's steps, Module II's smallest step, and Module II's steps per substep count."""
    from engine.executors.schedule import build_schedule
    from engine.problem import with_run

    sch = build_schedule(with_run(prob, t_end=T_SOLUTION, sample_dt=T_SOLUTION / 2000,
                                  dt=T_SOLUTION / 200_000, step_policy="stiffness",
                                  generator_substeps=0))
    by_sub = {int(k): int(np.sum(sch.arm_counts[sch.sub == k])) for k in np.unique(sch.sub)}
    return {"steps_20s": int(sch.counts.sum()), "arm_steps_20s": by_sub,
            "h_min_20s": float(np.min(sch.arm_h))}


def advanced_20s(prob, schedule: dict | None = None) -> bool:
    """Whether the engine compiles ``prob``'s 20-s run (`schedule_20s`, or ``schedule``
    where it is at hand) with Taichi's advanced IR passes (`choose_optimization`)."""
    from engine.executors.taichi.executor import choose_optimization

    sch = schedule_20s(prob) if schedule is None else schedule
    return choose_optimization(prob.n, sum(sch["arm_steps_20s"].values()))


class TimedRun:
    """The engine in this process (Taichi initialised with precision and threads) on the
    built-in ``family`` at a fixed step of 1e-4 s, Module II on ``sub`` substeps per step of
    Module I (``run.generator_substeps``), with the scenario keys ``extra``: built, compiled
    and warmed up, ready to time blocks of its intervals (many steps per launch). Parallel
    mode takes ``unroll`` steps per launch, by default those of the scenario's 20-s run
    (`choose_unroll` of `schedule_20s`'s steps, under this process's IR passes), whatever
    the timed blocks' length. With ``only_own_passes``, a scenario whose 20-s run takes the
    other IR passes than this process's (`advanced_20s`) is built but not compiled:
    ``skipped`` is then True."""

    def __init__(self, family: str, n: int, precision: str, threads: int, sub: int = 1,
                 extra: dict | None = None, unroll: int | None = None,
                 only_own_passes: bool = False) -> None:
        from engine.executors.taichi.executor import TaichiExecutor, choose_mode, choose_unroll
        from engine.taichi_runtime import runtime

        t0 = time.perf_counter()
        unit = math.lcm(6, sub)  # a multiple of 1, 2, 3 and of this run's substep count
        self.per = int(max(unit, min(2000, 5_000_000 // n)))
        self.per -= self.per % unit
        self.family, self.sub, self.precision, self.threads = family, sub, precision, threads
        # 1000 intervals; with more than 3 substeps (a schedule that takes them for part of
        # its horizon) Module I's fixed step passes its bound later on: the first 2 s only
        intervals = 1000 if sub <= 3 else max(8, int(2.0 / (self.per * 1e-4)))
        t_end = intervals * self.per * 1e-4
        self.prob = family_problem(family, n, {
            "run.precision": precision, "run.threads": threads, "run.step_policy": "fixed",
            "run.dt": 1e-4, "run.generator_substeps": sub, "run.sample_dt": self.per * 1e-4,
            "run.t_end": t_end, **(extra or {})})
        self.build_s = time.perf_counter() - t0
        self.schedule_20s = schedule_20s(self.prob)
        info = runtime()
        self.advanced = info is not None and info.advanced_optimization
        self.skipped = only_own_passes and advanced_20s(self.prob,
                                                        self.schedule_20s) != self.advanced
        if self.skipped:
            return
        if unroll is None:
            unroll = choose_unroll(choose_mode(self.prob), self.schedule_20s["steps_20s"],
                                   self.advanced)
        self.run = TaichiExecutor(self.prob, unroll=unroll)
        self.run.warm_up()
        self.run.prime()
        self.compile_s = self.run.stats.compile_s
        self.run.advance(0, 1)  # warm-up interval; the state keeps advancing (t stays small)
        self.run.sync()
        self.j = 1

    def block(self) -> float:
        """ns per agent-step over intervals of at least 0.2 s, ending in ``ti.sync()``."""
        t0 = time.perf_counter()
        count, last = 0, self.run.schedule.intervals
        while (time.perf_counter() - t0 < 0.2 or count == 0) and self.j < last:
            self.run.advance(self.j, 1)
            self.run.sync()
            self.j, count = self.j + 1, count + 1
        if count == 0:
            raise RuntimeError(f"{self.family} n = {self.prob.n}: no interval left to time")
        return (time.perf_counter() - t0) / (count * self.per * self.prob.n) * 1e9

    def row(self, samples: list[float]) -> dict:
        """The benchmark row of the timed ``samples`` (ns per agent-step)."""
        from engine.executors.taichi.layout import nbytes, traffic_per_step

        prob, run = self.prob, self.run
        status = run.arrays.status.to_numpy()
        return {"kind": "engine", "family": self.family, "n": prob.n, "l": prob.l,
                "sub": self.sub, **self.schedule_20s, "precision": self.precision,
                "threads": self.threads, "mode": run.stats.mode, "unroll": run.unroll,
                "advanced_optimization": self.advanced,
                "integrator": f"{prob.run.integrator}:{prob.run.arm_scheme}",
                "median_ns": float(np.median(samples)), "min_ns": float(np.min(samples)),
                "repeats": len(samples), "block_steps": self.per, "compile_s": self.compile_s,
                "alloc_s": run.stats.alloc_s, "build_s": self.build_s,
                "ok": bool(status[0] == 0),
                "engine_bytes": nbytes(prob.dims, prob.l, prob.arms.plant.params,
                                       self.precision),
                "traffic_bytes": traffic_per_step(prob.n, prob.l, self.precision),
                "rss_gb": _rss_gb()}


def engine_one(family: str, n: int, precision: str, threads: int, repeats: int,
               sub: int = 1, extra: dict | None = None,
               only_own_passes: bool = False) -> dict | None:
    """`TimedRun` timed over ``repeats`` blocks: its row (median and min ns per agent-step);
    None where ``only_own_passes`` skipped it (its 20-s run takes the other IR passes)."""
    timed = TimedRun(family, n, precision, threads, sub, extra,
                     only_own_passes=only_own_passes)
    if timed.skipped:
        return None
    row = timed.row([timed.block() for _ in range(repeats)])
    del timed
    gc.collect()
    return row


def engine_pair(family: str, n: int, precision: str, threads: int, repeats: int,
                base: dict, other: dict) -> tuple[dict, dict]:
    """Two timed runs (`TimedRun`) alive at once, ``base`` and ``other`` keys, their blocks
    interleaved (base first on even repeats, other first on odd ones), so that the machine's
    drift over a pass falls on both alike: their rows, ``other``'s with ``paired_ratio``,
    the median over repeats of its block's time over base's block beside it."""
    runs = [TimedRun(family, n, precision, threads, 1, keys) for keys in (base, other)]
    samples: list[list[float]] = [[], []]
    for r in range(repeats):
        for k in ((0, 1) if r % 2 == 0 else (1, 0)):
            samples[k].append(runs[k].block())
    rows = [t.row(s) for t, s in zip(runs, samples, strict=True)]
    rows[1]["paired_ratio"] = float(np.median(np.array(samples[1]) / np.array(samples[0])))
    del runs
    gc.collect()
    return rows[0], rows[1]


def span(backend: str, t_span: float) -> dict:
    """One executor on the paper's case over ``t_span`` simulated seconds (no file)."""
    from engine.runner import simulate

    prob = family_problem("paper", 4, {"run.t_end": t_span, "run.sample_dt": 0.1})
    t0 = time.perf_counter()
    res = simulate(prob, backend)
    wall = time.perf_counter() - t0
    st = res.stats
    row = {"kind": f"span_{'engine' if backend == 'taichi' else 'reference'}",
           "t_span": t_span, "ok": res.ok, "steps": st.steps, "wall_s": wall}
    if backend == "taichi":
        row.update(step_s=st.step_s, record_s=st.record_s, compile_s=st.compile_s,
                   init_s=st.init_s, after_compile_s=wall - st.compile_s - st.init_s)
    else:
        row.update(nfev=st.nfev, method=st.method)
    return row


def peers_one(family: str, n: int, repeats: int, budget_s: float) -> list[dict]:
    """The numba, JAX and C peers (`scaling.peers`), each checked against the reference's
    right-hand side first, timed by blocks of RK4 steps of the same fixed dt."""
    from .peers.c_loop import CPeer, Unavailable
    from .peers.flat import check_peer, flatten, initial_state
    from .peers.jax_loop import JaxPeer
    from .peers.numba_loop import NumbaPeer

    prob = family_problem(family, n)
    flat, rows = flatten(prob), []
    for cls in (NumbaPeer, JaxPeer, CPeer):
        t0 = time.perf_counter()
        try:
            peer = cls(flat)
        except Unavailable as exc:  # no C compiler here: the row says so
            rows.append({"kind": "peer", "peer": cls.name, "family": family, "n": prob.n,
                         "skipped": str(exc)})
            continue
        err = check_peer(peer.rhs, prob)
        y = peer.advance(initial_state(prob), 0.0, 1e-4, 1)  # compile (count is static in JAX)
        t1 = time.perf_counter()
        y = peer.advance(y, 1e-4, 1e-4, 1)
        per_step = max(time.perf_counter() - t1, 1e-7)
        block = max(1, min(int(0.2 / per_step) + 1, int(budget_s / repeats / per_step) + 1))
        y = peer.advance(y, 2e-4, 1e-4, block)  # compiles this block length
        compile_s = time.perf_counter() - t0 - per_step * (block + 1)
        samples, t = [], 2e-4 + block * 1e-4
        for _ in range(repeats):
            t1 = time.perf_counter()
            y = peer.advance(y, t, 1e-4, block)
            samples.append((time.perf_counter() - t1) / (block * prob.n) * 1e9)
            t += block * 1e-4
        rows.append({"kind": "peer", "peer": cls.name, "family": family, "n": prob.n,
                     "median_ns": float(np.median(samples)), "min_ns": float(np.min(samples)),
                     "repeats": repeats, "block_steps": block, "rhs_error": err,
                     "compile_s": max(0.0, compile_s),
                     "finite": bool(np.all(np.isfinite(np.asarray(y))))})
    return rows


def baseline_one(family: str, n: int, repeats: int, budget_s: float) -> dict:
    """The numpy right-hand side of the reference, driven by the same fixed-step RK4."""
    from engine import model

    prob = family_problem(family, n)
    y = prob.initial.flat()
    dt = prob.time.dt

    def step(t: float, y: np.ndarray) -> np.ndarray:
        k1 = model.rhs(t, y, prob)
        k2 = model.rhs(t + dt / 2, y + dt / 2 * k1, prob)
        k3 = model.rhs(t + dt / 2, y + dt / 2 * k2, prob)
        k4 = model.rhs(t + dt, y + dt * k3, prob)
        return y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    with np.errstate(all="ignore"):
        t0 = time.perf_counter()
        y = step(0.0, y)
        per_step = time.perf_counter() - t0
        block = max(1, int(0.2 / per_step) + 1)
        reps = max(1, min(repeats, int(budget_s / (block * per_step))))
        samples, t = [], dt
        for _ in range(reps):
            t0 = time.perf_counter()
            for _ in range(block):
                y = step(t, y)
                t += dt
            samples.append((time.perf_counter() - t0) / (block * prob.n) * 1e9)
    return {"kind": "baseline", "family": family, "n": prob.n, "median_ns":
            float(np.median(samples)), "min_ns": float(np.min(samples)), "repeats": reps,
            "block_steps": block, "finite": bool(np.all(np.isfinite(y)))}


#: What names one measurement across rounds (`merge_rounds`); the IR passes tell a round's
#: two engine processes apart (their start-up rows).
MEASUREMENT_KEYS = ("kind", "peer", "family", "n", "precision", "threads", "sub",
                    "advanced_optimization")


def merge_rounds(rounds: list[list[dict]]) -> list[dict]:
    """One row per measurement (`MEASUREMENT_KEYS`) from rounds of the same processes run
    one after the other: the row of the round whose ``median_ns`` is the median of the
    rounds' (the lower of the middle two for an even count), every round's value kept in
    ``round_ns`` in round order. Rows without a time (start-up, bandwidth, a skipped peer)
    come from the first round; every round's errors are kept."""
    merged: dict[tuple, list[dict]] = {}
    errors: list[dict] = []
    for rows in rounds:
        for r in rows:
            if r.get("kind") == "error":
                errors.append(r)
            else:
                merged.setdefault(tuple(r.get(k) for k in MEASUREMENT_KEYS), []).append(r)
    out = []
    for same in merged.values():
        timed = [r for r in same if "median_ns" in r]
        if not timed:
            out.append(same[0])
            continue
        median = sorted(timed, key=lambda r: r["median_ns"])[(len(timed) - 1) // 2]
        out.append({**median, "round_ns": [r["median_ns"] for r in timed]})
    return out + errors


def _child(args: list[str], timeout: float) -> list[dict]:
    """Run one measurement process; an empty Taichi offline cache, so compile is cold. A
    failure is a row of kind "error"."""
    rows, error = child_rows("scaling.throughput", args, timeout)
    return rows if error is None else [*rows, {"kind": "error", "error": error}]


def fit_exponent(rows: list[dict], family: str, precision: str = "f64", threads: int = 2,
                 n_min: int = 10_000) -> float:
    """p of log(time per step) = p log n + c over n ≥ n_min (NaN with < 2 points)."""
    pts = [(r["n"], r["median_ns"] * r["n"]) for r in rows if r.get("kind") == "engine"
           and r["family"] == family and r["precision"] == precision
           and r["threads"] == threads and r["n"] >= n_min and r.get("sub", 1) == 1]
    if len(pts) < 2:
        return float("nan")
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--engine", nargs=3, metavar=("PRECISION", "THREADS", "REPEATS"))
    p.add_argument("--passes", choices=["basic", "advanced"], default="basic",
                   help="with --engine: Taichi's IR passes of this process; it times only "
                        "the (family, n) whose 20-s run chooses them")
    p.add_argument("--baseline", nargs=2, metavar=("REPEATS", "BUDGET_S"))
    p.add_argument("--peers", nargs=2, metavar=("REPEATS", "BUDGET_S"))
    p.add_argument("--no-peers", action="store_true",
                   help="skip the numba, JAX and C peers")
    p.add_argument("--span", nargs=2, metavar=("BACKEND", "SECONDS"))
    p.add_argument("--sizes", nargs="+", type=int,
                   default=[4, 100, 1000, 10_000, 100_000, 1_000_000])
    p.add_argument("--families", nargs="+", default=["strip", "sheet", "random"])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    p.add_argument("--precisions", nargs="+", default=["f64", "f32"])
    p.add_argument("--baseline-budget", type=float, default=20.0,
                   help="seconds per baseline configuration")
    p.add_argument("--reference-span", type=float, default=20.0,
                   help="simulated seconds of the adaptive reference at n = 4 (0: skip)")
    p.add_argument("--bandwidth-mb", type=int, default=256)
    p.add_argument("--rounds", type=int, default=1,
                   help="run every measurement process this many times, in turn, and keep "
                        "each measurement's median round (the machine's drift over a pass "
                        "falls on engine and peers alike)")
    p.add_argument("--timeout", type=float, default=3600.0)
    p.add_argument("--out", default=str(OUT))
    p.add_argument("--table-only", action="store_true",
                   help="rewrite table and plot from the last run's rows (throughput.json)")
    args = p.parse_args(argv)
    if args.rounds < 1:
        p.error(f"--rounds {args.rounds}: expected at least 1")
    configs = [("paper" if n == 4 else f, n) for f in args.families for n in args.sizes]
    configs = list(dict.fromkeys(configs))
    if args.engine:
        precision, threads, repeats = args.engine[0], int(args.engine[1]), int(args.engine[2])
        t0 = time.perf_counter()
        from engine.taichi_runtime import ensure_runtime

        advanced = args.passes == "advanced"
        info = ensure_runtime(precision, threads, advanced_optimization=advanced)
        print(json.dumps({"kind": "init", "precision": precision, "threads": threads,
                          "advanced_optimization": advanced,
                          "import_init_s": time.perf_counter() - t0, "ti_init_s": info.init_s}),
              flush=True)
        if not advanced:  # the machine's bandwidth, once per (precision, threads)
            bw = stream_bandwidth(threads, args.bandwidth_mb)
            print(json.dumps({"kind": "bandwidth", "precision": precision, **bw}), flush=True)
        for fam, n in configs:
            row = engine_one(fam, n, precision, threads, repeats, only_own_passes=True)
            if row is None:
                continue
            print(json.dumps(row), flush=True)
            for sub in sorted(set(map(int, row["arm_steps_20s"])) - {1}):
                print(json.dumps(engine_one(fam, n, precision, threads, repeats, sub)),
                      flush=True)
        return 0
    if args.baseline:
        for fam, n in configs:
            print(json.dumps(baseline_one(fam, n, int(args.baseline[0]),
                                          float(args.baseline[1]))), flush=True)
        return 0
    if args.span:
        print(json.dumps(span(args.span[0], float(args.span[1]))), flush=True)
        return 0
    if args.peers:
        for fam, n in configs:
            for row in peers_one(fam, n, int(args.peers[0]), float(args.peers[1])):
                print(json.dumps(row), flush=True)
        return 0
    out = Path(args.out)
    if args.table_only:
        saved = json.loads((out / "throughput.json").read_text())
        text = table(saved["rows"], [tuple(c) for c in saved["configs"]], args, saved["machine"])
        (out / "throughput.md").write_text(text)
        plot(saved["rows"], [tuple(c) for c in saved["configs"]], out / "throughput.png",
             saved["machine"])
        return 0
    common = ["--sizes", *map(str, args.sizes), "--families", *args.families,
              "--bandwidth-mb", str(args.bandwidth_mb)]
    rounds: list[list[dict]] = []
    for _ in range(args.rounds):
        rows: list[dict] = []
        for precision in args.precisions:
            for threads in args.threads:
                for passes in ("basic", "advanced"):
                    rows += _child(["--engine", precision, str(threads), str(args.repeats),
                                    "--passes", passes, *common], args.timeout)
        rows += _child(["--baseline", str(args.repeats), str(args.baseline_budget), *common],
                       args.timeout)
        if not args.no_peers:
            rows += _child(["--peers", str(args.repeats), str(args.baseline_budget), *common],
                           args.timeout)
        rounds.append(rows)
    rows = merge_rounds(rounds)
    if args.reference_span > 0 and 4 in args.sizes:
        rows += _child(["--span", "taichi", str(args.reference_span)], args.timeout)
        rows += _child(["--span", "reference", str(args.reference_span)], args.timeout)
    out.mkdir(parents=True, exist_ok=True)
    desc = machine()
    (out / "throughput.json").write_text(json.dumps(
        {"machine": desc, "configs": configs, "repeats": args.repeats, "rounds": args.rounds,
         "rows": rows}, indent=1))
    write_rows_h5(out / "throughput.h5", rows, {"machine": desc, "argv": " ".join(
        sys.argv[1:] if argv is None else argv)})
    text = table(rows, configs, args, desc)
    (out / "throughput.md").write_text(text)
    plot(rows, configs, out / "throughput.png", desc)
    print(text)
    return 0


def _get(rows: list[dict], **want) -> dict | None:
    for r in rows:
        if all(r.get(k) == v for k, v in want.items()):
            return r
    return None


def rounds_note(rows: list[dict]) -> str:
    """What the table's times are over rounds (`merge_rounds`): nothing for one round."""
    spreads = [r["round_ns"] for r in rows if len(r.get("round_ns", ())) > 1]
    if not spreads:
        return ""
    worst = max(max(v) / min(v) for v in spreads)
    return (f" Every measurement process ran {max(map(len, spreads))} times, in turn "
            "(`--rounds`); each value is from its median round, and the rounds of one "
            f"measurement differed by up to {worst:.2f}× (`round_ns` in throughput.json).")


def table(rows: list[dict], configs: list[tuple[str, int]], args, desc: str) -> str:
    """The Markdown report of the rows."""
    L = [f"# Engine throughput ({desc})", "",
         "Made by `python -m scaling.throughput`. ns per agent-step = wall time of one RK4 "
         "step of the full closed loop / n (the cascade with one Module II step per step of "
         "Module I; the time-to-solution table below also times the substep counts its "
         "schedules use): median (min) of "
         f"{args.repeats} timed blocks of ≥ 0.2 s, each ending in ti.sync(), after compile "
         "and warm-up. Baseline: the reference's vectorised numpy RHS in the same "
         "fixed-step RK4 (same dt), measured in the same script. Memory: engine ndarrays per "
         "agent; RSS: the benchmark process after warm-up (problem build included)."
         + rounds_note(rows), "",
         "| family | n | f64 1 thr | f64 2 thr | f32 1 thr | f32 2 thr | numpy baseline | "
         "baseline / f64 2 thr | mode | engine B/agent | RSS (GB) |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    for fam, n in configs:
        def cell(prec: str, thr: int, fam: str = fam, n: int = n) -> str:
            r = _get(rows, kind="engine", family=fam, n=n, precision=prec, threads=thr)
            return f"{r['median_ns']:.0f} ({r['min_ns']:.0f})" if r else "–"

        e = _get(rows, kind="engine", family=fam, n=n, precision="f64", threads=2)
        b = _get(rows, kind="baseline", family=fam, n=n)
        ratio = f"{b['median_ns'] / e['median_ns']:.1f}×" if b and e else "–"
        base = f"{b['median_ns']:.0f}" if b else "not run"
        L.append(f"| {fam} | {n} | {cell('f64', 1)} | {cell('f64', 2)} | {cell('f32', 1)} | "
                 f"{cell('f32', 2)} | {base} | {ratio} | ")
        L[-1] += (f"{e['mode']} | {e['engine_bytes'] / e['n']:.0f} | {e['rss_gb']:.2f} |"
                  if e else "– | – | – |")
    L += ["", "## Start-up, compile and bandwidth (per process)", "",
          "Taichi's IR passes: those the engine chooses for each scenario's 20-s run "
          "(`choose_optimization`), one process per setting; a process that timed nothing "
          "is left out.", "",
          "| precision | threads | IR passes | sizes | import + ti.init (s) | "
          "compile serial kernel (s) | compile parallel kernel (s) | Taichi triad (GB/s) | "
          "numpy add, 1 thread (GB/s) |",
          "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r.get("kind") != "init":
            continue
        prec, thr, adv = r["precision"], r["threads"], r.get("advanced_optimization")
        timed = [x for x in rows if x.get("kind") == "engine" and x["precision"] == prec
                 and x["threads"] == thr and x.get("advanced_optimization") == adv]
        if not timed:
            continue
        comp = {mode: max([x["compile_s"] for x in timed if x["mode"] == mode]
                          or [float("nan")]) for mode in ("serial", "parallel")}
        bw = _get(rows, kind="bandwidth", precision=prec, threads=thr) or {}
        passes = {True: "advanced", False: "basic"}.get(adv, "–")
        sizes = ", ".join(str(n) for n in sorted({x["n"] for x in timed}))
        L.append(f"| {prec} | {thr} | {passes} | {sizes} | {r['import_init_s']:.2f} | "
                 f"{comp['serial']:.2f} | {comp['parallel']:.2f} | "
                 f"{bw.get('triad_gb_s', float('nan')):.1f} | "
                 f"{bw.get('numpy_add_gb_s', float('nan')):.1f} |")
    L += ["", "## Cost growth and the memory floor (f64, 2 threads, n ≥ 10⁴)", "",
          "| family | fitted exponent p (time/step ∝ n^p) | ns/agent-step at largest n | "
          "bytes moved / agent-step | memory floor (ns/agent-step) | measured / floor |",
          "|---|---|---|---|---|---|"]
    bw2 = _get(rows, kind="bandwidth", precision="f64", threads=2)
    for fam in dict.fromkeys(f for f, _ in configs if f != "paper"):
        big = [r for r in rows if r.get("kind") == "engine" and r["family"] == fam
               and r["precision"] == "f64" and r["threads"] == 2 and r.get("sub", 1) == 1]
        if not big:
            continue
        top = max(big, key=lambda r: r["n"])
        per = top["traffic_bytes"] / top["n"]
        floor = per / bw2["bandwidth_gb_s"] if bw2 else float("nan")
        L.append(f"| {fam} | {fit_exponent(rows, fam):.3f} | {top['median_ns']:.0f} "
                 f"(n = {top['n']}) | {per:.0f} | {floor:.0f} | "
                 f"{top['median_ns'] / floor:.2f} |")
    L += ["", f"## Time to solution: {T_SOLUTION:g} s simulated within 1e-6 (f64, 2 threads)", "",
          "Engine: the steps of its default schedule (cascade, Module I on its own steps, "
          "Module II by RK4 on substeps of each, stiffness policy; docs/model.md §7.2–7.3) "
          "for this scenario: per substep count, Module II's steps × the cost per agent-step "
          "measured at that count (ns per agent-step in the column, by substep count). Peers "
          f"and baseline: fixed-step RK4 at the largest fixed step within 1e-6 on the paper's "
          f"case, {PEER_DT:g} s (results/scaling/timetosolution.md), scaled down where the "
          "scenario is stiffer (`peer_step`) × their measured cost. On the families both "
          "step sequences give about 1e-6, not exactly equal errors: timetosolution.md's "
          "second table has them against a fine RK4. Compile time apart "
          "(engine: see above; peers: the column).", "",
          "| family | n | engine steps (Module I / II) | engine ns/agent-step by substeps | "
          "engine (s) | peer step (s) | numba (s) | JAX (s) | C (s) | "
          "numpy (s) | numba / engine | JAX / engine | C / engine | "
          "peers' compile (s, numba / JAX / C) |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for fam, n in configs:
        e = _get(rows, kind="engine", family=fam, n=n, precision="f64", threads=2, sub=1)
        if not e:
            continue
        n_ = e["n"]
        cost = {int(k): _get(rows, kind="engine", family=fam, n=n, precision="f64", threads=2,
                             sub=int(k)) for k in e["arm_steps_20s"]}
        t_e = sum(m * (cost[int(k)] or {"median_ns": float("nan")})["median_ns"] * n_ * 1e-9
                  for k, m in e["arm_steps_20s"].items())
        by_sub = ", ".join(f"{k}: {cost[int(k)]['median_ns']:.0f}" if cost[int(k)] else f"{k}: –"
                           for k in e["arm_steps_20s"])
        arm_total = sum(e["arm_steps_20s"].values())

        h = peer_step(e)

        def tts(r: dict | None, n_: int = n_, h: float = h) -> float:
            return T_SOLUTION / h * r["median_ns"] * n_ * 1e-9 if r else float("nan")

        nb = _get(rows, kind="peer", peer="numba", family=fam, n=n)
        jx = _get(rows, kind="peer", peer="jax", family=fam, n=n)
        cl = _get(rows, kind="peer", peer="c", family=fam, n=n)
        cl = cl if cl and "skipped" not in cl else None  # no C compiler: "–"
        b = _get(rows, kind="baseline", family=fam, n=n)
        comp = " / ".join(f"{r['compile_s']:.1f}" if r else "–" for r in (nb, jx, cl))

        def secs(r: dict | None) -> str:  # "–": not measured in this pass (--no-peers)
            return f"{tts(r):.3g}" if r else "–"

        def ratio(r: dict | None, t_e: float = t_e) -> str:
            return f"{tts(r) / t_e:.2f}×" if r else "–"

        L.append(f"| {fam} | {n_} | {e['steps_20s']} / {arm_total} | {by_sub} | {t_e:.3g} | "
                 f"{h:.3g} | {secs(nb)} | {secs(jx)} | {secs(cl)} | {secs(b)} | "
                 f"{ratio(nb)} | {ratio(jx)} | {ratio(cl)} | {comp} |")
    se = _get(rows, kind="span_engine")
    sr = _get(rows, kind="span_reference")
    if se or sr:
        L += ["", "## The paper's case over its whole horizon", ""]
        if se:
            L.append(f"- engine (f64, default threads): {se['t_span']:g} s simulated in "
                     f"{se['after_compile_s']:.2f} s wall after compile and init "
                     f"({se['steps']} steps: stepping {se['step_s']:.2f} s, recording "
                     f"{se['record_s']:.2f} s; compile {se['compile_s']:.2f} s, init "
                     f"{se['init_s']:.2f} s)")
        if sr:
            L.append(f"- reference ({sr['method']}, rtol 1e-10): {sr['t_span']:g} s simulated "
                     f"in {sr['wall_s']:.1f} s wall ({sr['steps']} adaptive steps, "
                     f"{sr['nfev']} RHS evaluations)")
        if se and sr:
            L.append(f"- reference / engine wall: {sr['wall_s'] / se['after_compile_s']:.0f}×")
    errors = [r["error"] for r in rows if r.get("kind") == "error"]
    if errors:
        L += ["", "Errors: " + "; ".join(errors)]
    return "\n".join(L) + "\n"


def plot(rows: list[dict], configs: list[tuple[str, int]], path: Path, desc: str) -> None:
    """ns per agent-step against n, per family and configuration (log-log)."""
    plt = pyplot()
    if plt is None:
        return
    fams = list(dict.fromkeys(f for f, _ in configs if f != "paper"))
    fig, axes = plt.subplots(1, max(1, len(fams)), figsize=(5 * max(1, len(fams)), 4.3),
                             sharey=True, squeeze=False)
    for ax, fam in zip(axes[0], fams, strict=False):
        for (prec, thr), style in {("f64", 1): "C0--", ("f64", 2): "C0-", ("f32", 1): "C1--",
                                   ("f32", 2): "C1-"}.items():
            pts = sorted((r["n"], r["median_ns"]) for r in rows if r.get("kind") == "engine"
                         and r["family"] in (fam, "paper") and r["precision"] == prec
                         and r["threads"] == thr)
            if pts:
                ax.loglog(*zip(*pts, strict=True), style, marker="o", ms=3,
                          label=f"engine {prec}, {thr} thr")
        pts = sorted((r["n"], r["median_ns"]) for r in rows if r.get("kind") == "baseline"
                     and r["family"] in (fam, "paper"))
        if pts:
            ax.loglog(*zip(*pts, strict=True), "k:", marker="s", ms=3, label="numpy baseline")
        ax.set_title(fam)
        ax.set_xlabel("agents n")
        ax.grid(alpha=0.3, which="both")
    axes[0][0].set_ylabel("ns per agent-step (RK4)")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(desc, fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
