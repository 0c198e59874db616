"""Graph construction and certification cost per family and size (issue: rigid graphs).

    python -m scaling.graphs [--sizes 1000 100000 1000000] [--timeout 1200]

Each (family, n) runs in a fresh process (so peak memory is its own) and reports:
construction time, pebble-game time, smallest eigenvalue of R Rᵀ and its time, max degree,
Henneberg min aspect, peak RSS. A second table gives λ_min against n and its fitted slope.
Writes ``results/scaling/graphs.md``, ``graphs.json`` and ``graphs.h5`` (raw rows).
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

FAMILIES = ("strip", "sheet", "random")
OUT = Path(__file__).resolve().parent.parent / "results" / "scaling"


def measure(family: str, n: int, eigen: bool, pebble: bool) -> dict:
    """Build and certify one graph in this process."""
    from engine.graph.families import build_family
    from engine.graph.pebble import pebble_game
    from engine.graph.rigidity import smallest_eigenvalue_rrt

    row: dict = {"family": family, "n": n}
    t0 = time.perf_counter()
    cons = build_family(family, n, seed=0)
    row["construct_s"] = time.perf_counter() - t0
    row["l"] = int(cons.edges.shape[0])
    row["max_degree"] = int(np.bincount(cons.edges.ravel(), minlength=n).max())
    row["min_aspect"] = cons.min_aspect
    if pebble:
        t0 = time.perf_counter()
        res = pebble_game(n, cons.edges)
        row["pebble_s"] = time.perf_counter() - t0
        row["laman"] = res.minimally_rigid
    if eigen:
        t0 = time.perf_counter()
        lam, norm = smallest_eigenvalue_rrt(cons.target, cons.edges)
        row["eig_s"] = time.perf_counter() - t0
        row["min_eig"], row["norm"] = lam, norm
    row["peak_rss_gb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    return row


def _child(family: str, n: int, eigen: bool, pebble: bool, timeout: float) -> dict:
    cmd = [sys.executable, "-m", "scaling.graphs", "--one", family, str(n)]
    cmd += [] if eigen else ["--no-eigen"]
    cmd += [] if pebble else ["--no-pebble"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                              cwd=Path(__file__).resolve().parent.parent)
    except subprocess.TimeoutExpired:
        return {"family": family, "n": n, "error": f"timeout after {timeout:.0f} s"}
    if proc.returncode != 0:
        return {"family": family, "n": n, "error": proc.stderr.strip().splitlines()[-1]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _fmt(row: dict, key: str, spec: str) -> str:
    return format(row[key], spec) if key in row else row.get("error", "-")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--one", nargs=2, metavar=("FAMILY", "N"))
    p.add_argument("--no-eigen", action="store_true")
    p.add_argument("--no-pebble", action="store_true")
    p.add_argument("--sizes", nargs="+", type=int, default=[1000, 100_000, 1_000_000])
    p.add_argument("--eig-sizes", nargs="+", type=int, default=[100, 1000, 10_000, 100_000])
    p.add_argument("--timeout", type=float, default=1200.0)
    p.add_argument("--rewrite", action="store_true",
                   help="rewrite graphs.md and graphs.h5 from the raw rows in graphs.json")
    p.add_argument("--update", nargs=2, metavar=("FAMILY", "N"),
                   help="re-measure one row of results/scaling/graphs.json (with --no-pebble "
                        "to skip the pebble game) and rewrite the tables")
    args = p.parse_args(argv)
    if args.one:
        row = measure(args.one[0], int(args.one[1]), not args.no_eigen, not args.no_pebble)
        print(json.dumps(row))
        return 0
    if args.rewrite:
        saved = json.loads((OUT / "graphs.json").read_text())
        return _write(saved["rows"], saved["eig"], sorted({r["n"] for r in saved["eig"]}))
    if args.update:
        saved = json.loads((OUT / "graphs.json").read_text())
        fam, n = args.update[0], int(args.update[1])
        new = _child(fam, n, not args.no_eigen, not args.no_pebble, args.timeout)
        if args.no_pebble:
            new["pebble"] = f"not run (over {args.timeout:.0f} s in the full run)"
        rows = [new if (r["family"], r["n"]) == (fam, n) else r for r in saved["rows"]]
        return _write(rows, saved["eig"], sorted({r["n"] for r in saved["eig"]}))
    rows = [_child(f, n, True, True, args.timeout) for f in FAMILIES for n in args.sizes]
    eig_rows = [_child(f, n, True, False, args.timeout) for f in FAMILIES for n in args.eig_sizes]
    return _write(rows, eig_rows, args.eig_sizes)


def _write(rows: list[dict], eig_rows: list[dict], eig_sizes: list[int]) -> int:
    """Write graphs.md and graphs.json from measured rows."""
    OUT.mkdir(parents=True, exist_ok=True)
    machine = f"{platform.processor() or platform.machine()}, {platform.python_version()}"
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo")
                   if line.startswith("model name"))
        machine = f"{cpu}, {len(__import__('os').sched_getaffinity(0))} cores, Python " \
                  f"{platform.python_version()}, numpy {np.__version__}"
    except (OSError, StopIteration):
        pass
    lines = [f"# Graph construction and certification ({machine})", "",
             "Made by `python -m scaling.graphs`; one process per row (peak RSS is its own).",
             "", "| family | n | l | construct (s) | pebble game (s) | Laman | "
             "λ_min(R Rᵀ) | eig (s) | max degree | min aspect | peak RSS (GB) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['family']} | {r['n']} | {r.get('l', '-')} | {_fmt(r, 'construct_s', '.3f')} "
            f"| {_fmt(r, 'pebble_s', '.2f') if 'pebble' not in r else r['pebble']} "
            f"| {r.get('laman', '-')} "
            f"| {_fmt(r, 'min_eig', '.3e')} | {_fmt(r, 'eig_s', '.2f')} "
            f"| {r.get('max_degree', '-')} | {_fmt(r, 'min_aspect', '.3f')} "
            f"| {_fmt(r, 'peak_rss_gb', '.2f')} |")
    lines += ["", "Values of λ_min at or below ~1e-16 ‖R Rᵀ‖₁ (negative ones included) are at "
              "the float64 floor: the eigenvalue no longer resolves the rigidity there, "
              "and the Henneberg construction is the certificate.",
              "", "## λ_min(R Rᵀ) against n (fitted slope of log λ vs log n, over the "
              "values above the floor)", "",
              "| family | " + " | ".join(f"n = {n}" for n in eig_sizes) + " | slope |",
              "|---|" + "---|" * (len(eig_sizes) + 1)]
    for fam in FAMILIES:
        sub = [r for r in eig_rows if r["family"] == fam]
        ok = [(r["n"], r["min_eig"]) for r in sub
              if "min_eig" in r and r["min_eig"] > 1e-15 * r["norm"]]
        slope = np.polyfit(np.log([a for a, _ in ok]), np.log([b for _, b in ok]), 1)[0] \
            if len(ok) >= 2 else float("nan")
        lines.append(f"| {fam} | " + " | ".join(_fmt(r, "min_eig", ".3e") for r in sub)
                     + f" | {slope:.2f} |")
    (OUT / "graphs.md").write_text("\n".join(lines) + "\n")
    (OUT / "graphs.json").write_text(json.dumps({"rows": rows, "eig": eig_rows}, indent=1))
    from .common import machine as machine_line
    from .common import write_rows_h5

    write_rows_h5(OUT / "graphs.h5", rows, {"machine": machine_line()})
    write_rows_h5(OUT / "graphs.h5", eig_rows, {}, group="eig", mode="a")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
