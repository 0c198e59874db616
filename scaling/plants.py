"""The engine's stated tolerance (``run.engine_rtol``) on other plants than the paper's arms,
in the plane and in space: each tolerance against a truth, per case (docs/model.md §7.4).

    python -m scaling.plants [--cases paper_point_mass lattice3d_point_mass paper3d]
                             [--rtols 1e-3 1e-6 1e-8] [--schemes rk4]
                             [--truth CASE=FILE ...] [--t-end T] [--merge] [--out results/scaling]

The step policy's error models were fitted on the paper's two-link arms
(`engine.executors.accuracy`); this measures where else they hold. Per case (`CASES`: a
built-in scenario and the keys that size it) the truth is the reference with `TRUTH`'s
keys (LSODA, rtol 1e-12, atol 1e-14; timed), kept as ``OUT/plants/CASE-truth.h5``, unless
``--truth CASE=FILE`` names a finished run of it (such a kept file, or paper3d's
``results/paper3d/runs/truth.h5``, 25 min); then the engine at each tolerance and scheme.
Each row has the largest error over every sample relative to the quantity's largest
|truth| (as in accuracy.md), for φ, q and x̂, and whether it meets the tolerance, or where
the run stopped. Writes ``plants.json`` and ``plants.md``;
``accuracy.MEASURED_PLANTS`` names the plants whose rows all meet it.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from engine.executors.accuracy import MEASURED_PLANTS, TRUTH

from .common import OUT, ROOT, SERIES, finished_series, machine, merged_rows, solver_label

#: case → (built-in scenario, the keys that size it). Point masses in the plane (the
#: paper's formation) and in space (a 12-agent layered lattice over 10 s), and the paper's
#: case in space on three-joint serial arms.
CASES: dict[str, tuple[str, dict]] = {
    "paper_point_mass": ("paper_point_mass", {}),
    "lattice3d_point_mass": ("lattice3d_point_mass", {"graph.n": 12, "run.sample_dt": 0.01}),
    "paper3d": ("paper3d", {}),
}
RTOLS = (1e-3, 1e-6, 1e-8)


def relative(got: dict[str, np.ndarray], truth: dict[str, np.ndarray]) -> dict[str, float]:
    """Largest |got − truth| over every sample, agent and component, over the largest
    |truth|, per series (``err_phi``, ``err_q``, ``err_xhat``) and their largest (``err``);
    the two runs must share their sample grid."""
    out = {}
    for name in SERIES:
        if got[name].shape != truth[name].shape:
            raise SystemExit(f"{name}: {got[name].shape} samples against the truth's "
                             f"{truth[name].shape}")
        out[f"err_{name}"] = float(np.abs(got[name] - truth[name]).max()
                                   / np.abs(truth[name]).max())
    out["err"] = max(out[f"err_{name}"] for name in SERIES)
    return out


def _problem(case: str, keys: dict):
    from engine import build_problem, load_scenario

    scenario, sizing = CASES[case]
    return build_problem(load_scenario(scenario, {**sizing, **keys}))


def given_truth(case: str, horizon: dict, path: Path) -> tuple[dict, dict]:
    """A finished truth run of ``case`` (refused: unfinished, or over another horizon):
    its series and its row (solver, file)."""
    series, run = finished_series(path, _problem(case, horizon).run.t_end)
    return series, {"solver": solver_label(run), "file": _shown(path)}


def _shown(path: Path) -> str:
    """A file's name as a row keeps it: from the repository's root when inside it."""
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def _truth(case: str, horizon: dict, kept: Path) -> tuple[dict, dict]:
    """The truth's series and its row (solver, steps, wall time, file), made on the
    reference into the folder ``kept``."""
    from engine.runner import simulate

    prob = _problem(case, {**horizon, **TRUTH})
    kept.mkdir(parents=True, exist_ok=True)
    path = kept / f"{case}-truth.h5"
    t0 = time.perf_counter()
    res = simulate(prob, "reference", out=path, overwrite=True)
    wall = time.perf_counter() - t0
    if not res.ok:
        raise SystemExit(f"{case}: the truth stopped: {res.failure.describe()}")
    series, run = finished_series(path)
    return series, {"solver": solver_label(run), "steps": res.stats.steps, "wall_s": wall,
                    "file": _shown(path)}


def case_rows(case: str, rtols, schemes, horizon: dict, given: tuple[dict, dict] | None,
              runs: Path, kept: Path) -> list[dict]:
    """The rows of one case: the engine at each tolerance and scheme (its runs in ``runs``,
    removed once measured) against its truth (``given``: `given_truth`'s; else made into
    ``kept``)."""
    from engine.runner import simulate

    truth, truth_row = given if given is not None else _truth(case, horizon, kept)
    print(json.dumps({"case": case, "truth": truth_row}), flush=True)
    rows = []
    for scheme in schemes:
        for rtol in rtols:
            prob = _problem(case, {**horizon, "run.engine_rtol": rtol, "run.arm_scheme": scheme})
            path = runs / f"{case}-{scheme}-{rtol:g}.h5"
            res = simulate(prob, "taichi", out=path, overwrite=True)
            row = {"case": case, "plant": prob.arms.plant.name, "d": prob.dims.d,
                   "n": prob.n, "t_end": prob.run.t_end, "engine_rtol": rtol,
                   "arm_scheme": scheme, "steps": res.stats.steps,
                   "arm_steps": res.stats.arm_steps, "truth": truth_row,
                   "made": time.strftime("%Y-%m-%d"), "machine": machine()}
            if res.ok:
                row.update(relative(finished_series(path)[0], truth), failure="")
                row["meets"] = bool(row["err"] <= rtol)
            else:
                row.update(err=float("nan"), meets=False, failure=res.failure.describe())
            path.unlink()
            rows.append(row)
            print(json.dumps(row), flush=True)
    return rows


def _cell(row: dict, name: str) -> str:
    value = row.get(name, float("nan"))
    return f"{value:.1e}" if np.isfinite(value) else "–"


def _met(row: dict) -> str:
    if not row["failure"]:
        return "yes" if row["meets"] else "**no**"
    return f"**no**: stopped, {row['failure'].split(' (')[0]}"


def table(rows: list[dict]) -> str:
    """plants.md: one row per case, scheme and tolerance, then each case's truth."""
    lines = [
        "# The stated tolerance on other plants and in space",
        "",
        "Made by `python -m scaling.plants` (`scaling/plants.py`): each case's engine run at "
        "`run.engine_rtol` against a truth, the largest error over every sample relative to "
        "the quantity's largest |truth| (as in accuracy.md). The error models were fitted on "
        "the paper's two-link arms (docs/model.md §7.4); `run` and `validate` print a note "
        f"for a tolerance on agents outside `accuracy.MEASURED_PLANTS` = "
        f"{', '.join(MEASURED_PLANTS)}.",
        "",
        "| case | plant | d | n | horizon (s) | scheme | tolerance | steps (II / I) "
        "| φ | q | x̂ | err / tol | met | made |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    rows = merged_rows([], rows, CASES)
    for r in rows:
        ratio = f"{r['err'] / r['engine_rtol']:.2g}" if np.isfinite(r["err"]) else "–"
        lines.append(
            f"| {r['case']} | {r['plant']} | {r['d']} | {r['n']} | {r['t_end']:g} "
            f"| {r['arm_scheme']} | {r['engine_rtol']:g} | {r['arm_steps']} / {r['steps']} "
            f"| {_cell(r, 'err_phi')} | {_cell(r, 'err_q')} | {_cell(r, 'err_xhat')} "
            f"| {ratio} | {_met(r)} | {r['made']} |")
    lines += ["", "Each case's truth (the reference; steps and wall time where this command "
              "made it):", ""]
    for case in dict.fromkeys(r["case"] for r in rows):
        made = [r["truth"] for r in rows if r["case"] == case and "wall_s" in r["truth"]]
        truth = (made or [next(r["truth"] for r in rows if r["case"] == case)])[0]
        cost = f", {truth['steps']} steps, {truth['wall_s']:.0f} s" if made else ""
        lines.append(f"- {case}: {truth['solver']}{cost}, `{truth.get('file', '')}`")
    machines = sorted({r["machine"] for r in rows})
    lines += ["", "Machine: " + "; ".join(machines) + ".", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", choices=tuple(CASES), default=list(CASES))
    ap.add_argument("--rtols", type=float, nargs="+", default=list(RTOLS))
    ap.add_argument("--schemes", nargs="+", default=["rk4"])
    ap.add_argument("--truth", action="append", default=[], metavar="CASE=FILE",
                    help="a finished truth run of a case, instead of making it")
    ap.add_argument("--t-end", type=float, help="horizon of every case (s); each case's "
                    "own unless given")
    ap.add_argument("--merge", action="store_true", help="keep the rows of plants.json in "
                    "--out that this run does not replace (same case, scheme, tolerance)")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    horizon = {"run.t_end": args.t_end} if args.t_end else {}
    given = {}  # every given truth read and checked before anything runs
    for item in args.truth:
        case, sep, file = item.partition("=")
        if not sep or case not in CASES:
            ap.error(f"--truth {item!r}: expected CASE=FILE, CASE one of {', '.join(CASES)}")
        given[case] = given_truth(case, horizon, Path(file))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for case in args.cases:
            rows += case_rows(case, args.rtols, args.schemes, horizon, given.get(case),
                              Path(tmp), args.out / "plants")
    store = args.out / "plants.json"
    old = json.loads(store.read_text()) if args.merge and store.exists() else []
    rows = merged_rows(old, rows, CASES)
    args.out.mkdir(parents=True, exist_ok=True)
    store.write_text(json.dumps(rows, indent=1) + "\n")
    (args.out / "plants.md").write_text(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
