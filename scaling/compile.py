"""What Taichi's advanced IR optimisations cost in compile time and gain in step time.

    python -m scaling.compile [--cases paper paper-parallel paper-rk4 paper3d imperfect
                               sheet-2e3 sheet-1e5] [--repeats 2]

`engine.taichi_runtime` starts Taichi with ``advanced_optimization=False``: this is the
measurement behind that choice. For each case and each setting (the engine's, off, and
Taichi's default, on), ``repeats`` pairs of fresh processes share one empty Taichi offline
cache: the first process compiles from nothing (cold: what a new machine, a CI run or a
new kind of run pays), the second loads what the first cached (warm: what every later
process pays; Taichi still parses and lowers the kernels to find them in the cache). Each
process runs the case once on the engine (`engine.runner.simulate`, 2 threads, f64) and
reports its compile time (`EngineStats.compile_s`, first launch minus a second), its
stepping cost (ns per agent and Module II step) and a SHA-256 of every recorded frame's
arrays, so the table shows whether the two settings give the same bits. The settings
alternate within each repeat, so a drift of the machine's speed falls on both.

Writes ``results/scaling/compile.{md,json}``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from dataclasses import fields
from pathlib import Path

import numpy as np

from .common import OUT, ROOT, machine

#: label → (scenario, keys, what it stands for): the engine's kernel shapes a user meets
CASES: dict[str, tuple[str, dict, str]] = {
    "paper": ("paper", {"run.t_end": 5.0},
              "the paper's case, n = 4: the serial cascade kernel"),
    "paper-parallel": ("paper", {"run.t_end": 5.0, "run.engine_mode": "parallel"},
                       "the same, the parallel kernels"),
    "paper-rk4": ("paper", {"run.t_end": 5.0, "run.integrator": "rk4"},
                  "the same, the whole-loop RK4 kernel"),
    "paper3d": ("paper3d", {"run.t_end": 5.0}, "the paper's arms in space, n = 4"),
    "imperfect": ("paper", {"run.t_end": 2.0, "run.dt_max": 1e-4,
                            "controller.sample_period": 1e-3, "sensing.noise": 1e-3,
                            "sensing.quantum": 5e-4, "actuation.tau_max": 20.0,
                            "observer.input": "commanded", "comms.period": 1e-3,
                            "comms.hold": "first", "comms.loss": 0.2},
                  "the paper's case with a digital controller, noise, quantum, clip and "
                  "lossy first-order-hold links"),
    "sheet-2e3": ("sheet", {"graph.n": 2000, "run.t_end": 0.2, "run.sample_dt": 0.1},
                  "the sheet at n = 2000, broadcast: the serial cascade kernel at mid n"),
    "sheet-1e5": ("sheet", {"graph.n": 100_000, "run.t_end": 0.04, "run.sample_dt": 0.02},
                  "the sheet at n = 10⁵, broadcast: the parallel cascade at scale"),
}
SETTINGS = (False, True)  #: advanced_optimization: the engine's choice first


def frames_digest(frames) -> str:
    """SHA-256 of every array of every frame, in field order (the run's bits)."""
    h = hashlib.sha256()
    for frame in frames:
        for f in fields(frame):
            value = getattr(frame, f.name)
            if value is not None:
                h.update(np.ascontiguousarray(value).tobytes())
    return h.hexdigest()


def run_case(label: str, advanced: bool) -> dict:
    """One run of case ``label`` in this process, Taichi started with ``advanced``."""
    from engine import build_problem, load_scenario
    from engine.runner import simulate
    from engine.taichi_runtime import ensure_runtime

    ensure_runtime("f64", 2, advanced_optimization=advanced)
    scenario, keys, _ = CASES[label]
    result = simulate(build_problem(load_scenario(scenario, {"run.threads": 2, **keys})),
                      backend="taichi", keep_frames=True)
    if result.failure is not None:
        raise RuntimeError(f"{label}: {result.failure}")
    st = result.stats
    return {"case": label, "advanced_optimization": advanced, "n": st.n, "mode": st.mode,
            "compile_s": st.compile_s, "ns_per_agent_step": st.ns_per_agent_step,
            "step_s": st.step_s, "digest": frames_digest(result.frames)}


def _child(label: str, advanced: bool, cache: str, timeout: float = 900) -> dict:
    """`run_case` in a fresh process with the Taichi offline cache at ``cache``."""
    cmd = [sys.executable, "-m", "scaling.compile", "--child", label,
           "--advanced", str(int(advanced))]
    env = {**os.environ, "TI_OFFLINE_CACHE_FILE_PATH": cache}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          env=env)
    rows = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    if proc.returncode != 0 or not rows:
        tail = proc.stderr.strip().splitlines()[-1:] or ["no output"]
        raise RuntimeError(f"{label}, advanced_optimization={advanced}: {tail[0]}")
    return rows[0]


def measure(cases: list[str], repeats: int) -> list[dict]:
    """Per case, setting and repeat: a cold process and a warm one (rows in that order)."""
    rows = []
    for label in cases:
        for rep in range(repeats):
            for advanced in SETTINGS:
                with tempfile.TemporaryDirectory(prefix="ticache-") as cache:
                    for cache_state in ("cold", "warm"):
                        row = {**_child(label, advanced, cache), "cache": cache_state,
                               "repeat": rep}
                        rows.append(row)
                        print(f"{label:15s} advanced={advanced!s:5s} {cache_state}: compile "
                              f"{row['compile_s']:6.2f} s, {row['ns_per_agent_step']:8.1f} "
                              "ns/agent-step", flush=True)
    return rows


def summary(rows: list[dict], cases: list[str]) -> list[dict]:
    """Per case: the median of each setting's cold and warm compile times and step costs,
    the ratios on / off, and whether every run of the case gave the same bits."""
    def med(mine: list[dict], advanced: bool, key: str, cache: str | None = None) -> float:
        return float(np.median([r[key] for r in mine if r["advanced_optimization"] ==
                                advanced and (cache is None or r["cache"] == cache)]))

    out = []
    for label in cases:
        mine = [r for r in rows if r["case"] == label]
        row = {"case": label, "n": mine[0]["n"], "mode": mine[0]["mode"],
               "same_bits": len({r["digest"] for r in mine}) == 1}
        for advanced, tag in ((False, "off"), (True, "on")):
            row[f"cold_s_{tag}"] = med(mine, advanced, "compile_s", "cold")
            row[f"warm_s_{tag}"] = med(mine, advanced, "compile_s", "warm")
            row[f"ns_{tag}"] = med(mine, advanced, "ns_per_agent_step")
        row["cold_ratio"] = row["cold_s_on"] / row["cold_s_off"]
        row["step_ratio"] = row["ns_on"] / row["ns_off"]
        out.append(row)
    return out


def table(summ: list[dict], desc: str, command: str, repeats: int) -> str:
    """The markdown table of the per-case summary."""
    lines = ["# Taichi's advanced IR optimisations: compile time against step time", "",
             f"Machine: {desc}. Made by `{command}`. Each case on the engine (2 threads, "
             f"f64) in fresh processes, {repeats} repeat(s) per setting, the settings "
             "alternating; cold: an empty Taichi offline cache, warm: the cache the cold "
             "process left. Medians. Off is the engine's setting "
             "(`engine.taichi_runtime.ADVANCED_OPTIMIZATION`), on is Taichi's default.", "",
             "| case | n | mode | cold compile off (s) | cold compile on (s) | on / off | "
             "warm compile off (s) | warm compile on (s) | ns per agent-step off | "
             "ns per agent-step on | on / off | same bits |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in summ:
        lines.append(
            f"| {r['case']} | {r['n']} | {r['mode']} | {r['cold_s_off']:.2f} | "
            f"{r['cold_s_on']:.2f} | {r['cold_ratio']:.2f} | {r['warm_s_off']:.2f} | "
            f"{r['warm_s_on']:.2f} | {r['ns_off']:.1f} | {r['ns_on']:.1f} | "
            f"{r['step_ratio']:.2f} | {'yes' if r['same_bits'] else '**no**'} |")
    lines += ["", "Cases:", ""]
    lines += [f"- **{label}**: {CASES[label][2]}." for label in (r["case"] for r in summ)]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", choices=list(CASES), default=list(CASES))
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--child", choices=list(CASES), help=argparse.SUPPRESS)
    ap.add_argument("--advanced", type=int, choices=(0, 1), default=0, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(run_case(args.child, bool(args.advanced))), flush=True)
        return 0
    if args.repeats < 1:
        ap.error(f"--repeats {args.repeats}: expected at least 1")
    rows = measure(args.cases, args.repeats)
    summ = summary(rows, args.cases)
    desc = machine()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "compile.json").write_text(json.dumps(
        {"machine": desc, "summary": summ, "rows": rows}, indent=1) + "\n")
    command = (f"python -m scaling.compile --cases {' '.join(args.cases)} "
               f"--repeats {args.repeats}")
    (args.out / "compile.md").write_text(table(summ, desc, command, args.repeats))
    for r in summ:
        print(f"{r['case']}: cold compile {r['cold_s_off']:.2f} s off, {r['cold_s_on']:.2f} s "
              f"on; step {r['ns_off']:.1f} / {r['ns_on']:.1f} ns; same bits: {r['same_bits']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
