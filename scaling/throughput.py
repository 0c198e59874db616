"""Engine throughput against the numpy baseline, per family, n, precision and threads.

    python -m scaling.throughput [--sizes 4 100 1000 10000 100000 1000000]
                                 [--families strip sheet random] [--repeats 5]

One RK4 step of the full closed loop is the unit. For each configuration a fresh process
(precision and thread count are fixed per process by `ti.init`) builds the problem, runs
warm-up steps (compile excluded and reported apart), then times ``repeats`` blocks of at
least 0.2 s each, every block ending in ``ti.sync()``; median and min ns per agent-step
are reported. Side by side, in the same script, the reference's numpy right-hand side
(`engine.model.rhs`) is driven by the same fixed-step RK4 with the same dt, and the
ratio engine/baseline is given per n. Writes ``results/scaling/throughput.md`` and
``results/scaling/throughput.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent.parent / "results" / "scaling"
ROOT = Path(__file__).resolve().parent.parent


def _problem(family: str, n: int, extra: dict | None = None):
    from engine import build_problem, load_scenario

    if family == "paper":
        return build_problem(load_scenario("paper", extra or {}))
    ov = {"graph.n": n, "graph.certify_limit": 0, **(extra or {})}
    return build_problem(load_scenario(family, ov))


def engine_one(family: str, n: int, precision: str, threads: int, repeats: int) -> dict:
    """Time the engine in this process (Taichi initialised with precision and threads)."""
    import taichi as ti

    from engine.kernels.executor import TaichiRun

    t0 = time.perf_counter()
    prob = _problem(family, n, {"run.precision": precision, "run.threads": threads})
    build_s = time.perf_counter() - t0
    run = TaichiRun(prob)
    run._warm_up()
    compile_s = run.stats.compile_s
    # Warm-up steps, then blocks of ≥ 0.2 s; the state keeps advancing (t stays small).
    k = 0
    run._advance(k, 2)
    ti.sync()
    k += 2
    t0 = time.perf_counter()
    run._advance(k, 1)
    ti.sync()
    k += 1
    per_step = max(time.perf_counter() - t0, 1e-7)
    block = max(1, int(0.2 / per_step) + 1)
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run._advance(k, block)
        ti.sync()
        samples.append((time.perf_counter() - t0) / (block * prob.n) * 1e9)
        k += block
    status = run.arrays.status.to_numpy()
    return {"kind": "engine", "family": family, "n": prob.n, "l": prob.l,
            "precision": precision, "threads": threads, "mode": run.stats.mode,
            "median_ns": float(np.median(samples)), "min_ns": float(np.min(samples)),
            "block_steps": block, "compile_s": compile_s, "init_s": run.stats.init_s,
            "build_s": build_s, "ok": bool(status[0] == 0),
            "peak_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6}


def baseline_one(family: str, n: int, repeats: int, budget_s: float) -> dict:
    """The numpy right-hand side of the reference, driven by the same fixed-step RK4."""
    from engine import model

    prob = _problem(family, n)
    y = model.pack(prob.phi0, prob.q0, prob.dq0, prob.xhat0)
    dt = prob.dt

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


def _child(args: list[str], timeout: float) -> list[dict]:
    cmd = [sys.executable, "-m", "scaling.throughput", *args]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return [{"error": f"timeout: {' '.join(args)}"}]
    rows = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    if proc.returncode != 0:
        rows.append({"error": proc.stderr.strip().splitlines()[-1] if proc.stderr else "?"})
    return rows


def machine() -> str:
    """CPU model, cores, versions, fast_math."""
    import importlib.metadata as md

    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo")
                if line.startswith("model name")), "unknown CPU")
    return (f"{cpu}, {len(os.sched_getaffinity(0))} cores; taichi {md.version('taichi')}, "
            f"numpy {np.__version__}; fast_math=False")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--engine", nargs=3, metavar=("PRECISION", "THREADS", "REPEATS"))
    p.add_argument("--baseline", nargs=2, metavar=("REPEATS", "BUDGET_S"))
    p.add_argument("--sizes", nargs="+", type=int,
                   default=[4, 100, 1000, 10_000, 100_000, 1_000_000])
    p.add_argument("--families", nargs="+", default=["strip", "sheet", "random"])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--baseline-budget", type=float, default=20.0,
                   help="seconds per baseline configuration")
    p.add_argument("--timeout", type=float, default=1800.0)
    args = p.parse_args(argv)
    configs = [("paper" if n == 4 else f, n) for f in args.families for n in args.sizes]
    configs = list(dict.fromkeys(configs))
    if args.engine:
        precision, threads, repeats = args.engine[0], int(args.engine[1]), int(args.engine[2])
        for fam, n in configs:
            print(json.dumps(engine_one(fam, n, precision, threads, repeats)), flush=True)
        return 0
    if args.baseline:
        for fam, n in configs:
            print(json.dumps(baseline_one(fam, n, int(args.baseline[0]),
                                          float(args.baseline[1]))), flush=True)
        return 0
    common = ["--sizes", *map(str, args.sizes), "--families", *args.families]
    rows: list[dict] = []
    for precision in ("f64", "f32"):
        for threads in (1, 2):
            rows += _child(["--engine", precision, str(threads), str(args.repeats), *common],
                           args.timeout)
    rows += _child(["--baseline", str(args.repeats), str(args.baseline_budget), *common],
                   args.timeout)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "throughput.json").write_text(json.dumps({"machine": machine(), "rows": rows},
                                                    indent=1))
    base = {(r["family"], r["n"]): r for r in rows if r.get("kind") == "baseline"}
    lines = [f"# Engine throughput ({machine()})", "",
             "Made by `python -m scaling.throughput`. ns per agent-step of one RK4 step of the "
             "full closed loop, median (min) of timed blocks of ≥ 0.2 s ending in ti.sync(); "
             "compile apart. Baseline: the reference's numpy RHS in the same fixed-step RK4.",
             "", "| family | n | f64 1 thr | f64 2 thr | f32 1 thr | f32 2 thr | numpy "
             "baseline | baseline / f64 2 thr | compile (s) | mode |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for fam, n in configs:
        cell = {}
        for r in rows:
            if r.get("kind") == "engine" and r["family"] == fam and r["n"] == n:
                cell[(r["precision"], r["threads"])] = r
        b = base.get((fam, n))
        f64_2 = cell.get(("f64", 2))

        def fmt(key: tuple, cell: dict = cell) -> str:
            r = cell.get(key)
            return f"{r['median_ns']:.0f} ({r['min_ns']:.0f})" if r else "-"

        baseline = f"{b['median_ns']:.0f}" if b else "-"
        ratio = f"{b['median_ns'] / f64_2['median_ns']:.1f}x" if b and f64_2 else "-"
        compile_s = f"{f64_2['compile_s']:.2f}" if f64_2 else "-"
        mode = f64_2["mode"] if f64_2 else "-"
        lines.append(
            f"| {fam} | {n} | {fmt(('f64', 1))} | {fmt(('f64', 2))} | {fmt(('f32', 1))} "
            f"| {fmt(('f32', 2))} | {baseline} | {ratio} | {compile_s} | {mode} |")
    errors = [r["error"] for r in rows if "error" in r]
    if errors:
        lines += ["", "Errors: " + "; ".join(errors)]
    (OUT / "throughput.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
