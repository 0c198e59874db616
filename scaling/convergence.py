"""Convergence against n: how fast the formation and the arms settle as the swarm grows.

    python -m scaling.convergence [--families strip sheet random]
                                  [--sizes 100 1000 10000 100000] [--t-end 4] [--dt 2.5e-4]

For each family and n the engine runs the family's scenario (broadcast mode, the paper's
gains) from its seeded perturbation of the target, and every sample is reduced on the fly
(no per-agent output): max edge error max_e |‖φ_i − φ_j‖ − Δ_e|, max surface |s|, max
tracking error |q − φ|, and both funnel margins. Reported per run:

- ``formation_settle``: time after which every edge error stays below ``--formation-tol``;
- ``surface_settle``: time after which every |s_i| stays below ``--surface-tol``;
- ``tracking_settle``: the same for |q_i − φ_i| and ``--tracking-tol``;
- the conditioning σ_{2n−3}/σ_max of R at the target (where the rank is computed);
- the smallest generator and tracking funnel margins over the run.

"never" means the quantity had not settled by ``--t-end``; the table says so. The engine
steps by its default schedule (docs/model.md §7.3); ``--dt`` is the sample grid's tick
(2.5e-4 s by default). The time series go to ``results/scaling/convergence.h5`` and the
table and plot to ``convergence.md`` / ``convergence.png``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from .common import OUT, machine, pyplot, read_rows_h5, write_rows_h5


def one(family: str, n: int, t_end: float, dt: float, sample_dt: float, tols: dict) -> dict:
    """Run one family at size n and reduce every sample; returns the row and series."""
    from engine import build_problem, load_scenario
    from engine.errors import SimulationError
    from engine.executors.taichi.executor import TaichiExecutor
    from engine.metrics import settle_time
    from engine.model.generator import generator_margin

    ov = {"graph.n": n, "run.t_end": t_end, "run.dt": dt, "run.sample_dt": sample_dt,
          "graph.certify_limit": 200_000}
    t0 = time.perf_counter()
    prob = build_problem(load_scenario(family, ov))
    build_s = time.perf_counter() - t0
    run = TaichiExecutor(prob)
    series = {k: [] for k in ("t", "edge_err", "surface", "tracking", "gen_margin",
                              "trk_margin")}
    status = "complete"
    t0 = time.perf_counter()
    try:
        for f in run.frames():
            series["t"].append(f.time)
            series["edge_err"].append(float(np.abs(f.edge_dist - prob.edges.delta).max()))
            series["surface"].append(float(np.abs(f.s).max()))
            series["tracking"].append(float(np.abs(f.q - f.phi).max()))
            margin = generator_margin(f.edge_varpi / f.rho_gen, prob.edges)
            series["gen_margin"].append(float(margin.min()))
            series["trk_margin"].append(float((1 - np.abs(f.s) / f.rho).min()))
    except SimulationError as exc:
        status = f"failed: {exc.failure.describe()}"
    wall = time.perf_counter() - t0
    s = {k: np.asarray(v) for k, v in series.items()}
    cert = prob.certificate
    row = {"family": family, "n": prob.n, "l": prob.l, "t_end": t_end, "dt": prob.time.dt,
           "status": status, "build_s": build_s, "wall_s": wall,
           "ns_per_agent_step": run.stats.ns_per_agent_step,
           "conditioning": float(cert.conditioning) if cert is not None and
           cert.conditioning is not None else float("nan"),
           "formation_settle": settle_time(s["t"], s["edge_err"], tols["formation"]),
           "surface_settle": settle_time(s["t"], s["surface"], tols["surface"]),
           "tracking_settle": settle_time(s["t"], s["tracking"], tols["tracking"]),
           "edge_err_final": float(s["edge_err"][-1]),
           "surface_final": float(s["surface"][-1]),
           "tracking_final": float(s["tracking"][-1]),
           "gen_margin_min": float(s["gen_margin"].min()),
           "trk_margin_min": float(s["trk_margin"].min())}
    return row, s


def _fmt_t(x: float) -> str:
    return "never" if not np.isfinite(x) else f"{x:.3g} s"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--families", nargs="+", default=["strip", "sheet", "random"])
    p.add_argument("--sizes", nargs="+", type=int, default=[100, 1000, 10_000, 100_000])
    p.add_argument("--t-end", type=float, default=4.0)
    p.add_argument("--dt", type=float, default=2.5e-4)
    p.add_argument("--sample-dt", type=float, default=0.05)
    p.add_argument("--formation-tol", type=float, default=1e-2, help="m")
    p.add_argument("--surface-tol", type=float, default=0.1, help="rad/s")
    p.add_argument("--tracking-tol", type=float, default=0.05, help="rad")
    p.add_argument("--out", default=str(OUT))
    p.add_argument("--merge", action="store_true",
                   help="keep the rows of OUT/convergence.h5 that this run does not redo")
    args = p.parse_args(argv)
    from pathlib import Path

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tols = {"formation": args.formation_tol, "surface": args.surface_tol,
            "tracking": args.tracking_tol}
    rows, series = read_rows_h5(out / "convergence.h5") if args.merge else ([], {})
    for fam in args.families:
        for n in args.sizes:
            row, s = one(fam, n, args.t_end, args.dt, args.sample_dt, tols)
            rows = [r for r in rows if (r["family"], r["n"]) != (fam, row["n"])] + [row]
            series[f"{fam}/{row['n']}"] = s
            print(json.dumps(row), flush=True)
    order = ["strip", "sheet", "random"]
    rows.sort(key=lambda r: (order.index(r["family"]) if r["family"] in order else 3,
                             r["family"], r["n"]))
    desc = machine()
    write_rows_h5(out / "convergence.h5", rows, {"machine": desc, **{f"tol_{k}": v for k, v
                                                                     in tols.items()}},
                  series=series)
    lines = [f"# Convergence against n ({desc})", "",
             f"Made by `python -m scaling.convergence`. Engine, f64, broadcast mode, the "
             f"paper's gains, dt = {args.dt:g} s, t ∈ [0, {args.t_end:g}] s, samples every "
             f"{args.sample_dt:g} s. Settle: time after which the worst agent/edge stays "
             f"below the tolerance to the end (edge error {args.formation_tol:g} m, surface "
             f"|s| {args.surface_tol:g} rad/s, |q − φ| {args.tracking_tol:g} rad); "
             "'never': not settled by the end of the run.", "",
             "| family | n | l | conditioning σ_rank/σ_max (rank 2n−3; in space 3n−6) "
             "| formation settles | final max edge "
             "error (m) | surfaces settle | final max \\|s\\| | tracking settles | final max "
             "\\|q − φ\\| (rad) | min generator margin | min tracking margin | wall (s) | run |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lam = "not computed" if not np.isfinite(r.get("conditioning", np.nan)) else \
            f"{r['conditioning']:.3g}"
        lines.append(
            f"| {r['family']} | {r['n']} | {r['l']} | {lam} | {_fmt_t(r['formation_settle'])} "
            f"| {r['edge_err_final']:.3g} | {_fmt_t(r['surface_settle'])} | "
            f"{r['surface_final']:.3g} | {_fmt_t(r['tracking_settle'])} | "
            f"{r['tracking_final']:.3g} | {r['gen_margin_min']:.3g} | "
            f"{r['trk_margin_min']:.3g} | {r['wall_s']:.0f} | {r['status']} |")
    (out / "convergence.md").write_text("\n".join(lines) + "\n")
    _plot(series, rows, out / "convergence.png", tols)
    print("\n".join(lines))
    return 0


def _plot(series: dict, rows: list[dict], path, tols: dict) -> None:
    plt = pyplot()
    if plt is None:
        return
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), sharex=True)
    keys = (("edge_err", "max edge error |d − Δ| (m)", "formation"),
            ("surface", "max |s| (rad/s)", "surface"), ("tracking", "max |q − φ| (rad)",
                                                        "tracking"))
    fams = sorted({r["family"] for r in rows})
    sizes = sorted({r["n"] for r in rows})
    styles = ["-", "--", "-.", ":"]
    for ax, (key, label, tol) in zip(axes, keys, strict=True):
        for name, s in series.items():
            fam, n = name.split("/")
            ax.semilogy(s["t"], np.maximum(s[key], 1e-16), color=f"C{fams.index(fam)}",
                        ls=styles[sizes.index(int(n)) % 4], lw=1.0, label=f"{fam} n={n}")
        ax.axhline(tols[tol], color="k", lw=0.8, ls=":")
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6, ncol=2)
    fig.suptitle("Convergence against n (engine, f64; dotted: tolerance)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
