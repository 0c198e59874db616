"""The paper's case in space over its 20 s: the engine at several Module II steps against
one reference run (docs/model.md §8.2).

    python -m scaling.paper3d [--reference FILE] [--steps 1e-4 5e-5 2.5e-5]
                              [--out results/paper3d]

Runs the reference once into ``OUT/runs/reference.h5`` (33 min on the 2-core development
machine), unless ``--reference`` names a finished reference run file of ``paper3d``; then
the engine at each ``run.dt_max`` of ``--steps`` (the scenario's own among them), and writes
``README.md`` and ``agreement.json``: per step the largest |engine − reference| over every
sample, agent and component of φ, q and x̂, against the 1e-6 of ``ppc-swarm validate``, and
the claims table of both runs at the scenario's step.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import numpy as np

from engine.io.layout import AGENT_SERIES

from .common import ROOT, machine

OUT = ROOT / "results" / "paper3d"
#: The series compared (the Frame attributes `ppc-swarm validate` holds to 1e-6), by their
#: run-file paths from the layout's table.
SERIES = {attr: f"{path}/value" for path, attr, _, _ in AGENT_SERIES
          if attr in ("phi", "q", "xhat")}
TOLERANCE = 1e-6


def _series(path: Path) -> dict[str, np.ndarray]:
    import h5py

    with h5py.File(path, "r") as f:
        if f["parameters/status"][()].decode() != "complete":
            raise SystemExit(f"{path}: not a finished run")
        return {name: f[p][()] for name, p in SERIES.items()}


def main(argv: list[str] | None = None) -> int:
    from engine import build_problem, load_scenario
    from engine.analysis import claims
    from engine.runner import simulate

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference", type=Path, help="a finished reference run of paper3d")
    ap.add_argument("--steps", type=float, nargs="+", default=[1e-4, 5e-5, 2.5e-5])
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    runs = args.out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    base = build_problem(load_scenario("paper3d"))
    own = base.run.dt_max
    ref_path, ref_s = runs / "reference.h5", None
    if args.reference is not None:  # a finished run: kept beside the engine's
        if args.reference.resolve() != ref_path.resolve():
            shutil.copyfile(args.reference, ref_path)
    else:
        t0 = time.perf_counter()
        ref_res = simulate(base, "reference", out=ref_path, overwrite=True)
        ref_s = time.perf_counter() - t0
        ref_table = claims.evaluate(base, ref_res.metrics, ref_res.failure)
    ref = _series(ref_path)
    rows, tables = [], {}
    for h in sorted(set(args.steps) | {own}, reverse=True):
        prob = build_problem(load_scenario("paper3d", {"run.dt_max": h}))
        path = runs / f"taichi-{h:g}.h5"
        t0 = time.perf_counter()
        res = simulate(prob, "taichi", out=path, overwrite=True)
        wall = time.perf_counter() - t0
        got = _series(path)
        diff = {k: float(np.abs(got[k] - ref[k]).max()) for k in SERIES}
        rows.append({"dt_max": h, **diff, "engine_s": wall, "stats": res.stats.describe()})
        print(f"dt_max {h:g}: " + ", ".join(f"{k} {v:.2e}" for k, v in diff.items()),
              flush=True)
        if h == own:
            tables["taichi"] = claims.evaluate(prob, res.metrics, res.failure)
        else:
            path.unlink()  # only the scenario's own step is kept beside the reference
    if args.reference is None:
        tables = {"reference": ref_table, **tables}
    (args.out / "agreement.json").write_text(json.dumps(
        {"reference": "runs/reference.h5", "reference_s": ref_s, "rows": rows}, indent=1) + "\n")
    lines = ["# paper3d: the paper's case in space over 20 s, engine against reference", "",
             f"Machine: {machine()}. Made by `python -m scaling.paper3d` "
             f"({time.strftime('%Y-%m-%d')}); the reference run "
             + (f"took {ref_s / 60:.0f} min" if ref_s else "was given (`--reference`)")
             + "; it is `runs/reference.h5`, the engine's at the scenario's step beside it.",
             "",
             "Largest |engine − reference| over the 2001 samples, every agent and component; "
             f"`ppc-swarm validate paper3d` holds φ, q and x̂ to {TOLERANCE:g}. The scenario's "
             f"own step is run.dt_max = {own:g} s.", "",
             "| Module II step cap (s) | φ (m) | q (rad) | x̂ | within 1e-6 | engine wall (s) |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        ok = max(r["phi"], r["q"], r["xhat"]) <= TOLERANCE
        mark = " (the scenario's)" if r["dt_max"] == own else ""
        lines.append(f"| {r['dt_max']:g}{mark} | {r['phi']:.2e} | {r['q']:.2e} | "
                     f"{r['xhat']:.2e} | {'yes' if ok else 'no'} | {r['engine_s']:.1f} |")
    lines += ["", f"## Claims of docs/model.md §5 at run.dt_max = {own:g} s", "",
              claims.markdown_side_by_side(tables) if len(tables) > 1
              else "The engine's run (the reference's claims: run without --reference, or "
              "`ppc-swarm inspect runs/reference.h5`).\n\n" + claims.markdown(tables["taichi"]),
              ""]
    (args.out / "README.md").write_text("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
