"""What each imperfection of docs/model.md §9 costs, and how well the executors agree on it.

    python -m scaling.imperfect [--n 100000] [--repeats 5] [--agreement-t-end 20]
                                [--skip-cost] [--skip-agreement]
    python -m scaling.imperfect --steps [--steps-n 10000] [--steps-t-end 1]

Cost: the engine's ns per agent-step on the sheet at n agents (broadcast velocity mode),
one process, the same fixed step of 1e-4 s, with every item of `ITEMS` on alone beside the
run with it off, both alive at once and their ``--repeats`` blocks of at least 0.2 s
interleaved (`scaling.throughput.engine_pair`): the ratio is the median of on / off over
neighbouring blocks. Sampling anything (a sensor, links)
makes Module I share Module II's step: "off, shared step" is the like-for-like baseline of
those rows, "off" the default. Compile times are reported apart.

Agreement: the paper's case with each item on alone and with all on together, engine
against reference over ``--agreement-t-end`` s (Module II's step capped at 1e-4 s, as in
tests/test_imperfect.py and tests/test_links.py): the largest difference in φ, q and x̂ over
the samples both have, and how each run ended.

Steps (``--steps``): what a user's run pays, on the default schedule rather than the fixed
step: the sheet at ``--steps-n`` agents over ``--steps-t-end`` s, every item of `STEPS` on
alone, one run each (a thread per CPU): the steps the schedule takes and their wall time beside
the run with nothing on. Instants end steps (`schedule.segment_grid`: the steps between
two instants are chosen there alone): the rows with another recording interval show that
the sample grid no longer sets them.

Writes ``results/imperfect/{cost,agreement,steps}.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from engine.model.plants import PAPER_THETA
from engine.model.plants.serial import planar_two_link_row

from .common import ROOT, long_run_optimization, machine

OUT = ROOT / "results" / "imperfect"
#: The items, each a set of scenario keys (cost rows and agreement rows).
ITEMS: dict[str, dict] = {
    "off": {},
    "off, shared step": {"run.generator_step": "shared"},
    "sensor noise (1 ms)": {"sensing.noise": 1e-3},
    "sensor rounding (1 ms)": {"sensing.quantum": 1e-3},
    "saturation": {"actuation.tau_max": 2.0, "observer.input": "commanded"},
    "links 1 ms, zero hold": {"comms.period": 1e-3},
    "links 1 ms, first-order hold": {"comms.period": 1e-3, "comms.hold": "first"},
    "links 1 ms + 5 ms delay": {"comms.period": 1e-3, "comms.delay": 5e-3},
    "links 1 ms + 20 % loss": {"comms.period": 1e-3, "comms.loss": 0.2},
    "links 1 ms + bursts": {"comms.period": 1e-3, "comms.loss": 0.2, "comms.burst": 3.0},
    "links 1 ms + range cut": {"comms.period": 1e-3, "comms.range_cut": True},
    "links 1 ms, send phases": {"comms.period": 1e-3, "comms.phase": True},
    "continuous 5 ms delay": {"comms.delay": 5e-3},
    # not of §9, but latched at instants as the links are: u and τ held 1 ms (§3.4)
    "digital controller (1 ms)": {"controller.sample_period": 1e-3},
    "three plants in groups": {"arms.model": ["point_mass", "serial", "two_link"],
                               "arms.group": [2, 0, 1, 2],
                               "arms.theta": [[1.5], list(planar_two_link_row(PAPER_THETA[1])),
                                              list(PAPER_THETA[2])]},
    # what the groups' own plants cost, apart from mixing them: every agent a planar serial
    # chain; half the agents point masses (the cheapest plant) beside two-link arms
    "serial chains, every agent": {"arms.model": "serial",
                                   "arms.theta": [list(planar_two_link_row(PAPER_THETA[1]))]},
    "two plants in groups": {"arms.model": ["two_link", "point_mass"],
                             "arms.theta": [list(PAPER_THETA[2]), [1.5]]},
}
#: The agreement rows: each item alone on the paper's case, then all together.
AGREEMENT: dict[str, dict] = {
    **{k: v for k, v in ITEMS.items()
       if k not in ("off", "off, shared step", "digital controller (1 ms)",
                    "serial chains, every agent", "two plants in groups")},
    # the cost row's 2 N·m cannot hold the arms against gravity (a4 g is 6–16 N·m): they
    # swing as saturated double pendulums, where any two integrators part; 20 N·m holds
    "saturation 20 N·m, applied input": {"actuation.tau_max": 20.0},
    "all together": {"controller.sample_period": 1e-3, "sensing.noise": 1e-3,
                     "sensing.quantum": 5e-4, "actuation.tau_max": 20.0,
                     "observer.input": "commanded", "comms.period": 1e-3,
                     "comms.hold": "first", "comms.delay": 2e-3, "comms.loss": 0.1},
}


#: The rows of ``--steps``: (scenario keys, recording interval or None for the sheet's).
STEPS: dict[str, tuple[dict, float | None]] = {
    "off": ({}, None),
    "sensor noise (1 ms)": ({"sensing.noise": 0.1}, None),
    "links 1 ms, zero hold": ({"comms.period": 1e-3}, None),
    "links 1 ms, first-order hold": ({"comms.period": 1e-3, "comms.hold": "first"}, None),
    "links 4.2 ms, zero hold": ({"comms.period": 4.2e-3}, None),
    "links 4.2 ms, zero hold, samples every 84 ms": ({"comms.period": 4.2e-3}, 0.084),
    "continuous 5 ms delay": ({"comms.delay": 5e-3}, None),
    "continuous 13.3 ms delay": ({"comms.delay": 13.3e-3}, None),
    "continuous 13.3 ms delay, samples every 70 ms": ({"comms.delay": 13.3e-3}, 0.07),
}


def steps(n: int, t_end: float) -> list[dict]:
    """The default schedule's steps and their wall time for every item of `STEPS` on the
    sheet at ``n`` agents over ``t_end`` s (broadcast velocity mode, a thread per CPU,
    f64)."""
    from engine.runner import simulate
    from engine.taichi_runtime import ensure_runtime

    from .throughput import family_problem

    ensure_runtime("f64", 0, advanced_optimization=long_run_optimization(n))
    rows = []
    for name, (keys, sample_dt) in STEPS.items():
        over = {"generator.velocity_mode": "broadcast", "run.t_end": t_end, **keys,
                **({"run.sample_dt": sample_dt} if sample_dt else {})}
        st = simulate(family_problem("sheet", n, over), "taichi").stats
        rows.append({"item": name, "n": n, "t_end": t_end, "threads": st.threads,
                     "steps": st.steps, "arm_steps": st.arm_steps, "h_min": st.h_min,
                     "h_max": st.h_max, "step_s": st.step_s,
                     "ns_per_agent_step": st.ns_per_agent_step})
        print(f"{name:48s} {st.steps:6d} steps ({st.arm_steps} of Module II), "
              f"{st.step_s:7.1f} s", flush=True)
    return rows


def steps_table(rows: list[dict], desc: str) -> str:
    """Markdown of `steps`'s rows, each beside the first ('off')."""
    off = rows[0]
    out = [f"# What each imperfection costs a run: the sheet at n = {off['n']}, "
           f"{off['t_end']:g} s, on the default schedule", "", desc, "",
           "| item | steps (Module I) | Module II steps | h (s) | stepping (s) | × off "
           "| ns per agent-step |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lo, hi = f"{r['h_min']:.3g}", f"{r['h_max']:.3g}"
        h = lo if lo == hi else f"{lo} … {hi}"
        out.append(f"| {r['item']} | {r['steps']} | {r['arm_steps']} | {h} | "
                   f"{r['step_s']:.1f} | {r['step_s'] / off['step_s']:.1f} | "
                   f"{r['ns_per_agent_step']:.0f} |")
    return "\n".join(out) + "\n"


def cost(n: int, repeats: int, only: list[str] | None = None) -> list[dict]:
    """ns per agent-step of every item (or of those in ``only``) beside 'off', the two runs
    alive at once and their blocks interleaved (`engine_pair`; one process, 2 threads)."""
    from engine.taichi_runtime import ensure_runtime

    from .throughput import engine_pair

    ensure_runtime("f64", 0, advanced_optimization=long_run_optimization(n))
    broadcast = {"generator.velocity_mode": "broadcast"}
    rows = []
    for name, keys in ITEMS.items():
        if name == "off" or (only and name not in only):
            continue
        off, on = engine_pair("sheet", n, "f64", 0, repeats, broadcast, {**broadcast, **keys})
        rows += [{"item": "off", "pair": name, **off}, {"item": name, "pair": name, **on}]
        print(f"{name:32s} {on['median_ns']:8.1f} against {off['median_ns']:8.1f} ns/agent-step"
              f", paired ratio {on['paired_ratio']:.2f} (compile {on['compile_s']:.1f} s)",
              flush=True)
    return rows


def agreement(t_end: float, only: list[str] | None = None) -> list[dict]:
    """Engine against reference on the paper's case for every row of `AGREEMENT` (or for
    those in ``only``)."""
    from engine import build_problem, load_scenario
    from engine.runner import simulate

    rows = []
    for name, keys in AGREEMENT.items():
        if only and name not in only:
            continue
        prob = build_problem(load_scenario("paper", {**keys, "run.dt_max": 1e-4,
                                                     "run.t_end": t_end,
                                                     "run.sample_dt": 0.01}))
        runs = {}
        for backend in ("taichi", "reference"):
            t0 = time.perf_counter()
            runs[backend] = (simulate(prob, backend, keep_frames=True), time.perf_counter() - t0)
        eng, ref = runs["taichi"][0], runs["reference"][0]
        by_time = {round(f.time * 1e6): f for f in eng.frames}
        pairs = [(a, by_time[round(a.time * 1e6)]) for a in ref.frames
                 if round(a.time * 1e6) in by_time]
        diff = {q: max(float(np.abs(getattr(a, q) - getattr(b, q)).max()) for a, b in pairs)
                for q in ("phi", "q", "xhat")}
        row = {"item": name, "keys": keys, "t_end": t_end, "samples": len(pairs), **diff,
               "engine_end": eng.failure.describe() if eng.failure else "reached t_end",
               "reference_end": ref.failure.describe() if ref.failure else "reached t_end",
               "engine_s": runs["taichi"][1], "reference_s": runs["reference"][1]}
        rows.append(row)
        print(f"{name:32s} φ {diff['phi']:.1e} q {diff['q']:.1e} x̂ {diff['xhat']:.1e}; "
              f"{row['engine_end']} / {row['reference_end']}", flush=True)
    return rows


def cost_table(rows: list[dict], n: int, desc: str) -> str:
    """The cost rows as Markdown."""
    by = {(r["pair"], r["item"]): r for r in rows}
    offs = [r["median_ns"] for r in rows if r["item"] == "off"]
    off_median = float(np.median(offs))
    lines = [f"# What each imperfection costs: the sheet at n = {n}", "", desc, "",
             "Each item beside its own 'off' run, both alive in one process and their timed "
             "blocks interleaved (`scaling.throughput.engine_pair`): the ratio is the median "
             "over the blocks of on / off next to each other, so the machine's drift over "
             f"the pass falls on both alike. The {len(offs)} 'off' runs ranged "
             f"{min(offs):.0f}–{max(offs):.0f} ns per agent-step (median {off_median:.0f}).", "",
             "| item | ns per agent-step, on | off (beside it) | ratio (interleaved) | ratio "
             "to the median off | on: compile (s) |", "|---|---|---|---|---|---|"]
    for name in ITEMS:
        if name == "off" or (name, name) not in by:
            continue
        on, off = by[(name, name)], by[(name, "off")]
        ratio = on.get("paired_ratio", on["median_ns"] / off["median_ns"])
        lines.append(f"| {name} | {on['median_ns']:.1f} | {off['median_ns']:.1f} | "
                     f"{ratio:.2f} | {on['median_ns'] / off_median:.2f} | "
                     f"{on['compile_s']:.1f} |")
    return "\n".join(lines) + "\n"


def agreement_table(rows: list[dict], desc: str) -> str:
    """The agreement rows as Markdown."""
    lines = ["# Engine against reference with each imperfection", "", desc, "",
             "| item | max abs Δφ | Δq | Δx̂ | samples | engine | reference | engine s | "
             "reference s |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['item']} | {r['phi']:.1e} | {r['q']:.1e} | {r['xhat']:.1e} | "
                     f"{r['samples']} | {r['engine_end']} | {r['reference_end']} | "
                     f"{r['engine_s']:.1f} | {r['reference_s']:.1f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--agreement-t-end", type=float, default=20.0)
    ap.add_argument("--skip-cost", action="store_true")
    ap.add_argument("--skip-agreement", action="store_true")
    ap.add_argument("--steps", action="store_true",
                    help="only the default schedule's steps and their time (steps.md)")
    ap.add_argument("--steps-n", type=int, default=10_000)
    ap.add_argument("--steps-t-end", type=float, default=1.0)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--table-only", action="store_true",
                    help="rewrite cost.md from the last pass's cost.json")
    ap.add_argument("--only", nargs="+", choices=list({**ITEMS, **AGREEMENT}), metavar="ITEM",
                    help="measure these items' pairs only and replace their rows in cost.json "
                         "(and these agreement rows in agreement.json)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    command = "python -m scaling.imperfect" + (" --steps" if args.steps else "")
    desc = f"Machine: {machine()}. Made by `{command}` ({time.strftime('%Y-%m-%d')})."
    if args.steps:
        rows = steps(args.steps_n, args.steps_t_end)
        (args.out / "steps.json").write_text(json.dumps(rows, indent=1) + "\n")
        (args.out / "steps.md").write_text(steps_table(rows, desc + (
            f" {rows[0]['threads']} threads, f64, broadcast velocity mode, one run each.")))
        return 0
    if args.table_only:
        rows = json.loads((args.out / "cost.json").read_text())
        head = (args.out / "cost.md").read_text().splitlines()[2]  # the pass's machine line
        (args.out / "cost.md").write_text(cost_table(rows, rows[0]["n"], head))
        return 0
    if not args.skip_cost:
        rows = cost(args.n, args.repeats, args.only)
        head = desc + " Fixed step 1e-4 s, 2 threads, f64, broadcast velocity mode."
        if args.only and (args.out / "cost.md").exists():  # replace theirs in the last pass
            rows = _merged(args.out / "cost.json", rows, "pair")
            head = (args.out / "cost.md").read_text().splitlines()[2] + (
                f" The rows of {', '.join(args.only)} from a later pass: {desc}")
        (args.out / "cost.json").write_text(json.dumps(rows, indent=1) + "\n")
        (args.out / "cost.md").write_text(cost_table(rows, rows[0]["n"], head))
    if not args.skip_agreement:
        rows = agreement(args.agreement_t_end, args.only)
        if args.only:
            rows = _merged(args.out / "agreement.json", rows, "item")
        (args.out / "agreement.json").write_text(json.dumps(rows, indent=1, default=str)
                                                 + "\n")
        (args.out / "agreement.md").write_text(agreement_table(rows, desc))
    return 0


def _merged(path: Path, rows: list[dict], key: str) -> list[dict]:
    """The rows kept in ``path`` with those whose ``key`` this pass measured replaced by its
    rows, in the order of `ITEMS` / `AGREEMENT`."""
    new = {r[key] for r in rows}
    old = json.loads(path.read_text()) if path.exists() else []
    order = list(ITEMS if key == "pair" else AGREEMENT)
    out = [r for r in old if r[key] not in new] + rows
    return sorted(out, key=lambda r: order.index(r[key]) if r[key] in order else len(order))


if __name__ == "__main__":
    raise SystemExit(main())
