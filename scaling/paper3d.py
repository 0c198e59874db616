"""The paper's case in space over its 20 s: the engine at several Module II steps against
one reference run, and both against a truth (docs/model.md §8.2).

    python -m scaling.paper3d [--reference FILE] [--truth FILE] [--steps 1e-4 5e-5 2.5e-5 1.25e-5]
                              [--t-end T] [--out results/paper3d]

Runs the reference once into ``OUT/runs/reference.h5`` (33 min on the 2-core development
machine), unless ``--reference`` names a finished reference run file of ``paper3d``; then
the engine at each ``run.dt_max`` of ``--steps`` (the scenario's own among them), and writes
``README.md`` and ``agreement.json``: per step the largest |engine − reference| over every
sample, agent and component of φ, q and x̂, against the 1e-6 of ``ppc-swarm validate``, and
the claims table of both runs at the scenario's step.

``--truth`` names a finished run of ``paper3d`` by a far tighter reference (for example
``ppc-swarm run paper3d --backend reference --set 'run.method="LSODA"' --set
run.rtol=1e-12 --set run.atol=1e-14``, the truth of the paper's case, `TRUTH`); it is kept
as ``OUT/runs/truth.h5``, and the table gains each run's distance from it, the
reference's own included: what separates engine and reference is then told apart from
what the reference itself errs by.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import numpy as np

from .common import ROOT, SERIES, finished_series, machine, solver_label

OUT = ROOT / "results" / "paper3d"
TOLERANCE = 1e-6


def _given(src: Path, dst: Path) -> Path:
    """``src`` copied to ``dst`` (kept beside the engine's runs), unless it is ``dst``."""
    if src.resolve() != dst.resolve():
        shutil.copyfile(src, dst)
    return dst


def _largest(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, float]:
    """Largest |a − b| per series over every sample, agent and component."""
    return {k: float(np.abs(a[k] - b[k]).max()) for k in SERIES}


def main(argv: list[str] | None = None) -> int:
    from engine import build_problem, load_scenario
    from engine.analysis import claims
    from engine.runner import simulate

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference", type=Path, help="a finished reference run of paper3d")
    ap.add_argument("--truth", type=Path, help="a finished run of paper3d by a tighter "
                    "reference, to measure both executors against")
    ap.add_argument("--steps", type=float, nargs="+", default=[1e-4, 5e-5, 2.5e-5, 1.25e-5])
    ap.add_argument("--t-end", type=float, help="horizon (s); the scenario's own (20 s) "
                    "unless given")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    runs = args.out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    horizon = {"run.t_end": args.t_end} if args.t_end else {}
    base = build_problem(load_scenario("paper3d", horizon))
    own, t_end = base.run.dt_max, base.run.t_end
    given = {name: finished_series(path, t_end) for name, path in  # refused before anything runs
             (("reference", args.reference), ("truth", args.truth)) if path is not None}
    ref_path, ref_s = runs / "reference.h5", None
    if args.reference is not None:  # a finished run: kept beside the engine's
        _given(args.reference, ref_path)
        ref, ref_run = given["reference"]
    else:
        t0 = time.perf_counter()
        ref_res = simulate(base, "reference", out=ref_path, overwrite=True)
        ref_s = time.perf_counter() - t0
        ref_table = claims.evaluate(base, ref_res.metrics, ref_res.failure)
        ref, ref_run = finished_series(ref_path, t_end)
    truth, truth_run = given.get("truth", (None, None))
    if args.truth is not None:
        _given(args.truth, runs / "truth.h5")
    rows, tables = [], {}
    for h in sorted(set(args.steps) | {own}, reverse=True):
        prob = build_problem(load_scenario("paper3d", {**horizon, "run.dt_max": h}))
        path = runs / f"taichi-{h:g}.h5"
        t0 = time.perf_counter()
        res = simulate(prob, "taichi", out=path, overwrite=True)
        wall = time.perf_counter() - t0
        got, _ = finished_series(path)
        row = {"dt_max": h, **_largest(got, ref), "engine_s": wall,
               "stats": res.stats.describe()}
        if truth is not None:
            row["truth"] = _largest(got, truth)
        rows.append(row)
        print(f"dt_max {h:g}: " + ", ".join(f"{k} {row[k]:.2e}" for k in SERIES), flush=True)
        if h == own:
            tables["taichi"] = claims.evaluate(prob, res.metrics, res.failure)
        else:
            path.unlink()  # only the scenario's own step is kept beside the reference
    if args.reference is None:
        tables = {"reference": ref_table, **tables}
    record = {"reference": "runs/reference.h5", "reference_solver": solver_label(ref_run),
              "reference_s": ref_s, "t_end": t_end, "samples": len(ref["phi"]), "rows": rows}
    if truth is not None:
        record.update(truth="runs/truth.h5", truth_solver=solver_label(truth_run),
                      reference_against_truth=_largest(ref, truth))
    (args.out / "agreement.json").write_text(json.dumps(record, indent=1) + "\n")
    (args.out / "README.md").write_text(readme(record, own, tables))
    return 0


def _cells(d: dict[str, float]) -> str:
    return " | ".join(f"{d[k]:.2e}" for k in SERIES)


def readme(record: dict, own: float, tables: dict) -> str:
    """results/paper3d/README.md from ``agreement.json``'s ``record`` and the claims tables
    (`claims.evaluate`'s, by executor) at the scenario's own step ``own`` (s)."""
    from engine.analysis import claims

    ref_s, rows = record["reference_s"], record["rows"]
    truth = record.get("truth")
    lines = [f"# paper3d: the paper's case in space over {record['t_end']:g} s, engine against "
             "reference", "",
             f"Machine: {machine()}. Made by `python -m scaling.paper3d` "
             f"({time.strftime('%Y-%m-%d')}); the reference ({record['reference_solver']}) "
             + (f"took {ref_s / 60:.0f} min" if ref_s else "was given (`--reference`)")
             + "; it is `runs/reference.h5`, the engine's at the scenario's step beside it.",
             "",
             f"Largest |engine − reference| over the {record['samples']} samples, every agent "
             "and component; "
             f"`ppc-swarm validate paper3d` holds φ, q and x̂ to {TOLERANCE:g}. The scenario's "
             f"own step is run.dt_max = {own:g} s."]
    head = "| Module II step cap (s) | φ (m) | q (rad) | x̂ | within 1e-6 |"
    if truth:
        lines[-1] += (f" The truth (`runs/truth.h5`, given by `--truth`) is the reference "
                      f"at {record['truth_solver']}; each run's largest distance from it "
                      "is beside.")
        head += " φ from the truth | q from the truth | x̂ from the truth |"
    lines += ["", head + " engine wall (s) |", "|---" * head.count("|") + "|"]
    if truth:
        lines.append(f"| the reference | | | | | {_cells(record['reference_against_truth'])} | |")
    for r in rows:
        ok = max(r[k] for k in SERIES) <= TOLERANCE
        mark = " (the scenario's)" if r["dt_max"] == own else ""
        extra = f" {_cells(r['truth'])} |" if truth else ""
        lines.append(f"| {r['dt_max']:g}{mark} | {_cells(r)} | {'yes' if ok else 'no'} |"
                     f"{extra} {r['engine_s']:.1f} |")
    lines += ["", f"## Claims of docs/model.md §5 at run.dt_max = {own:g} s", "",
              claims.markdown_side_by_side(tables) if len(tables) > 1
              else "The engine's run (the reference's claims: run without --reference, or "
              "`ppc-swarm inspect runs/reference.h5`).\n\n" + claims.markdown(tables["taichi"]),
              ""]
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
