"""The fixed cost of one engine step, apart from its cost per agent: where mid n goes.

    python -m scaling.overhead [--family sheet] [--sizes 1600 3200 6400 12800 25600 51200]
                               [--repeats 5] [--fit-below 12800] [--basic]

Times one cascade step of the parallel kernel (fixed step 1e-4 s, one Module II step per
step of Module I, 2 threads, f64; `scaling.throughput.TimedRun`) at each n, all in one
process, launched one step at a time and `STEPS_PER_LAUNCH` steps at a time
(`steps_parallel`, the engine's choice for long runs), and fits time per step = a + b n by
least squares over the sizes up to ``--fit-below`` for each: a is what a step costs
whatever n (its launch, in Python and in the thread pool, about nine parallel loops, and
the serial work between them), b the cost per agent. The two a's differ by what a launch
costs apart from its loops. Above the fitted range b falls further (cache and vector
effects), so a is the number to read, and a / (a + b n) the share of a step it takes at n.
Each n is also timed with the serial kernel (`run.engine_mode = "serial"`: one loop, one
thread), which pays no launches.

Writes ``results/scaling/overhead.{md,json}``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from .common import OUT, long_run_optimization, machine


def measure(family: str, sizes: list[int], repeats: int, extra: dict | None = None,
            basic: bool = False) -> list[dict]:
    """One row per n: the second-fastest of ``repeats`` timed blocks (ns per agent-step)
    of the parallel kernel one step per launch, `STEPS_PER_LAUNCH` per launch, and the
    serial kernel, with the time per step they make (µs), with the scenario keys ``extra``;
    ``basic``: Taichi's basic IR passes whatever the sizes (else those of a long run at the
    largest, `long_run_optimization`)."""
    from engine.executors.taichi.executor import STEPS_PER_LAUNCH
    from engine.taichi_runtime import ensure_runtime

    from .throughput import TimedRun

    ensure_runtime("f64", 2, advanced_optimization=not basic
                   and long_run_optimization(max(sizes)))

    def timed_ns(n: int, mode: str, unroll: int = 1) -> float:
        timed = TimedRun(family, n, "f64", 2, 1, {**(extra or {}), "run.engine_mode": mode},
                         unroll=unroll)
        blocks = sorted(timed.block() for _ in range(repeats))
        return blocks[min(1, len(blocks) - 1)]

    rows = []
    for n in sizes:
        ns, many = timed_ns(n, "parallel"), timed_ns(n, "parallel", STEPS_PER_LAUNCH)
        serial = timed_ns(n, "serial")
        rows.append({"family": family, "n": n, "ns_per_agent_step": ns,
                     "us_per_step": ns * n * 1e-3, "unroll": STEPS_PER_LAUNCH,
                     "unrolled_ns_per_agent_step": many, "unrolled_us_per_step": many * n * 1e-3,
                     "serial_ns_per_agent_step": serial, "repeats": repeats})
        print(f"{family} n = {n:7d}: {ns:7.1f} ns per agent-step, "
              f"{ns * n * 1e-3:9.1f} µs per step; {STEPS_PER_LAUNCH} per launch {many:7.1f} ns; "
              f"serial kernel {serial:7.1f} ns", flush=True)
    return rows


def fit(rows: list[dict], below: int, key: str = "us_per_step") -> tuple[float, float]:
    """(a µs per step, b ns per agent) of time per step = a + b n over rows with n ≤ below
    (``key``: the rows' µs per step, one step per launch or unrolled)."""
    used = [r for r in rows if r["n"] <= below]
    if len(used) < 2:
        raise ValueError(f"--fit-below {below}: fewer than two sizes to fit")
    n = np.array([r["n"] for r in used], float)
    us = np.array([r[key] for r in used])
    b, a = np.polyfit(n, us, 1)
    return float(a), float(b * 1e3)


def table(rows: list[dict], fits: dict[str, tuple[float, float]], below: int, desc: str,
          command: str = "python -m scaling.overhead") -> str:
    """The markdown table of the rows and the fits (``fits``: `fit` of each key;
    ``command``: the line that made them)."""
    (a, b), (a_u, b_u) = fits["us_per_step"], fits["unrolled_us_per_step"]
    u = rows[0]["unroll"]
    lines = [f"# The fixed cost of an engine step ({rows[0]['family']})", "",
             f"Machine: {desc}. Made by `{command}`. One cascade step of the "
             "parallel kernel, fixed step 1e-4 s, one Module II step per step of Module I, "
             "2 threads, f64, all sizes in one process; the second-fastest of "
             f"{rows[0]['repeats']} blocks of at least 0.2 s each.", "",
             f"Fit over n ≤ {below}, one step per launch: time per step = **{a:.0f} µs** + "
             f"{b:.0f} ns × n; {u} steps per launch (`steps_parallel`, what the engine "
             f"launches in a long run): **{a_u:.0f} µs** + {b_u:.0f} ns × n. The ratio of "
             "the two at each n needs no fit.",
             "",
             "Beside them, the serial kernel (`run.engine_mode = \"serial\"`: the whole step in "
             "one loop on one thread, no launches between its parts) on the same problem: "
             "where it is faster, the launches cost more than the second thread gains.", "",
             f"| n | ns per agent-step | µs per step | fixed part's share of the step | "
             f"{u} per launch: ns per agent-step | µs per step | fixed part's share | "
             f"one per launch / {u} per launch | "
             f"serial kernel, ns per agent-step | serial / parallel ({u} per launch) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        serial, many = r["serial_ns_per_agent_step"], r["unrolled_ns_per_agent_step"]
        lines.append(f"| {r['n']} | {r['ns_per_agent_step']:.1f} | {r['us_per_step']:.0f} | "
                     f"{min(1.0, a / r['us_per_step']):.0%} | {many:.1f} | "
                     f"{r['unrolled_us_per_step']:.0f} | "
                     f"{min(1.0, a_u / r['unrolled_us_per_step']):.0%} | "
                     f"{r['ns_per_agent_step'] / many:.2f} | {serial:.1f} | "
                     f"{serial / many:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="sheet")
    ap.add_argument("--sizes", type=int, nargs="+",
                    default=[1600, 3200, 6400, 12800, 25600, 51200])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fit-below", type=int, default=12800)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario key for every run (repeatable), as ppc-swarm's --set")
    ap.add_argument("--basic", action="store_true",
                    help="Taichi's basic IR passes at every size (the engine's choice for runs "
                         "under 1e9 agent-steps, and the only one that unrolls steps)")
    ap.add_argument("--name", default=None, help="the files' name (default: overhead for "
                    "the sheet, overhead_FAMILY otherwise)")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    from engine.config.loading import parse_override

    extra = dict(parse_override(text) for text in args.set)
    name = args.name or ("overhead" if args.family == "sheet" else f"overhead_{args.family}")
    if sum(n <= args.fit_below for n in args.sizes) < 2:  # before any compute, not after
        ap.error(f"--fit-below {args.fit_below}: fewer than two of --sizes "
                 f"{' '.join(map(str, args.sizes))} to fit; expected at least two at or below")
    rows = measure(args.family, args.sizes, args.repeats, extra, args.basic)
    fits = {key: fit(rows, args.fit_below, key) for key in ("us_per_step",
                                                            "unrolled_us_per_step")}
    (a, b), (a_u, b_u) = fits["us_per_step"], fits["unrolled_us_per_step"]
    args.out.mkdir(parents=True, exist_ok=True)
    desc = machine()
    (args.out / f"{name}.json").write_text(json.dumps(
        {"machine": desc, "fixed_us": a, "per_agent_ns": b, "unrolled_fixed_us": a_u,
         "unrolled_per_agent_ns": b_u, "fit_below": args.fit_below, "keys": extra,
         "rows": rows}, indent=1) + "\n")
    sets = "".join(f" --set '{text}'" for text in args.set)
    command = (f"python -m scaling.overhead --family {args.family}{sets} --sizes "
               f"{' '.join(map(str, args.sizes))} --repeats {args.repeats} "
               f"--fit-below {args.fit_below}" + (" --basic" if args.basic else "")
               + (f" --name {args.name}" if args.name else ""))
    (args.out / f"{name}.md").write_text(table(rows, fits, args.fit_below, desc, command))
    print(f"fixed {a:.0f} µs per step + {b:.0f} ns per agent (n ≤ {args.fit_below}); "
          f"{rows[0]['unroll']} per launch: {a_u:.0f} µs + {b_u:.0f} ns")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
