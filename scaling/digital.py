"""The longest control period the paper's gains survive, for the paper case and a large family.

    python -m scaling.digital [--cases paper sheet:1024] [--t-end 20] [--resolution 1e-5]

A digital controller computes u and τ at every control instant and holds them
(``controller.sample_period``, docs/model.md §3.4). For each case the engine searches the
period on a grid of ``--resolution`` seconds (`engine.analysis.digital.longest_period`:
doubling, then bisection) for the longest one that keeps every funnel to ``--t-end``.
Beside it: the bound of the linearised hold, T < 2 ϱ_∞²/k. Near Λ = 0 the tracking law
is u ≈ −(k/ϱ_∞²) s, and holding it for T maps s to (1 − k T/ϱ_∞²) s per period, which
shrinks only for k T/ϱ_∞² < 2. Writes ``results/scaling/digital.md`` and ``digital.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from .common import OUT, machine


def case(spec: str) -> tuple[str, dict]:
    """``name`` or ``name:n`` → (scenario, overrides)."""
    name, _, n = spec.partition(":")
    return name, ({"graph.n": int(n)} if n else {})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["paper", "sheet:1024"])
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--resolution", type=float, default=1e-5)
    ap.add_argument("--max-period", type=float, default=0.05)
    ap.add_argument("--out", type=Path, default=OUT, help="folder for the tables")
    args = ap.parse_args(argv)
    out = args.out
    from engine import build_problem, load_scenario
    from engine.analysis.digital import longest_period
    from engine.runner import simulate

    rows = []
    for spec in args.cases:
        name, ov = case(spec)
        base = {**ov, "run.t_end": args.t_end, "run.dt": args.resolution}

        def run(period: float, name=name, base=base):
            prob = build_problem(load_scenario(name, {**base,
                                                      "controller.sample_period": period}))
            return simulate(prob, "taichi").failure

        t0 = time.perf_counter()
        found = longest_period(run, args.resolution, args.max_period)
        wall = time.perf_counter() - t0
        prob = build_problem(load_scenario(name, base))
        ctl = prob.controller
        bound = 2.0 * ctl.performance.rho_inf**2 / ctl.k
        rows.append({"case": spec, "n": prob.n, "holds_s": found.holds, "fails_s": found.fails,
                     "bound_s": bound, "failure": found.failure.describe() if found.failure
                     else "", "runs": found.runs, "wall_s": wall})
        print(f"{spec}: {found.describe()} ({found.runs} runs, {wall:.0f} s)", flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "digital.json").write_text(json.dumps({"machine": machine(), "args": vars(args),
                                                  "rows": rows}, indent=1, default=str) + "\n")
    lines = ["# The longest control period the paper's gains survive", "",
             f"Made by `python -m scaling.digital --cases {' '.join(args.cases)} --t-end "
             f"{args.t_end:g} --resolution {args.resolution:g}`. Machine: {machine()}.", "",
             "A digital controller holds u and τ between control instants "
             "(`controller.sample_period`, docs/model.md §3.4). Longest period on a "
             f"{args.resolution * 1e3:g} ms grid that keeps every funnel over "
             f"{args.t_end:g} s (engine; doubling, then bisection), the shortest that does "
             "not, and the linearised hold's bound 2 ϱ_∞²/k.", "",
             "| case | n | keeps the funnels | leaves them | bound 2ϱ_∞²/k | control rate needed "
             "| how the longer period fails | runs | wall |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['case']} | {r['n']} | {r['holds_s'] * 1e3:.4g} ms | "
                     f"{r['fails_s'] * 1e3:.4g} ms | {r['bound_s'] * 1e3:.4g} ms | "
                     f"{1.0 / r['holds_s'] / 1e3:.3g} kHz | {r['failure']} | {r['runs']} | "
                     f"{r['wall_s']:.0f} s |")
    (out / "digital.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
