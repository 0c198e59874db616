"""Time to solution: integrator × step policy on the paper's case, error against the reference.

    python -m scaling.timetosolution [--t-end 20] [--quick]

What users pay for is the horizon at a stated accuracy, not a step. For each engine
configuration (whole-loop RK4 or the cascade; Module II by RK4, ARS(4,4,3) or ARS(2,2,2);
fixed step or the stiffness schedule of docs/model.md §7.3, at several ``dt_max``) this runs
the paper's case over ``--t-end`` simulated seconds with 2001 samples and reports, side by
side in one run:
- the steps taken and the smallest and largest step;
- stepping, recording and compile time (compile apart, measured by the executor), and the
  wall time after compile;
- the largest |engine − reference| over every sample in φ, q and x̂ (the reference is
  scipy's DOP853 at rtol 1e-10, run once in this script, its time reported too), and the
  smallest tracking-funnel margin 1 − |s|/ϱ;
- whether the run completed (a guard failure is reported with its time and culprit).

Then, per family (``--families``, at ``--family-n`` agents), the error of the engine's
default schedule and of the peers' fixed RK4 step (`scaling.throughput.peer_step`) against
a whole-loop RK4 at `FINE_DT`: the paper's accuracy sets those steps, and this shows what
they give where the graph and its stiffness differ.

The configurations run in one process (one Taichi runtime; each integrator compiles once).
Writes ``results/scaling/timetosolution.{md,json,png}``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from engine.analysis.compare import compare

from .common import OUT, machine, pyplot

#: The step settings before Module I had its own step (docs/model.md §7.3).
_BEFORE = {"run.step_safety": 0.4, "run.dt_max": 4e-4}
_SHARED = {"run.generator_step": "shared"}
#: (label, overrides) of each engine configuration.
CONFIGS: list[tuple[str, dict]] = [
    ("rk4 fixed 1e-4 (before)", {"run.integrator": "rk4", "run.step_policy": "fixed"}),
    *[(f"rk4 fixed {h:g}", {"run.integrator": "rk4", "run.step_policy": "fixed", "run.dt": h})
      for h in (2e-4, 2.5e-4, 3.125e-4, 4e-4)],
    ("rk4 stiffness 0.4, dt_max 4e-4", {"run.integrator": "rk4", **_BEFORE}),
    ("cascade rk4 shared fixed 1e-4", {"run.step_policy": "fixed", **_SHARED}),
    ("cascade rk4 shared stiffness 0.4, dt_max 4e-4 (before)", {**_SHARED, **_BEFORE}),
    ("cascade rk4 shared stiffness 0.7, dt_max 3.5e-4", _SHARED),
    ("cascade rk4 own step (default)", {}),
    ("cascade rk4 own step, fixed 1e-4", {"run.step_policy": "fixed"}),
    ("cascade rk4 own step, dt_max 3e-4", {"run.dt_max": 3e-4}),
    ("cascade rk4 own step, dt_max 4e-4", {"run.dt_max": 4e-4}),
    ("cascade rk4 own step, safety 0.4", {"run.step_safety": 0.4}),
    ("cascade rk4 own step, generator safety 0.4", {"run.generator_safety": 0.4}),
    # Module I's largest step: at 1e-3 smaller Module II steps grow its steps, and x̂'s error
    ("cascade rk4 own step, fixed 1e-4, generator dt_max 1e-3",
     {"run.step_policy": "fixed", "run.generator_dt_max": 1e-3}),
    ("cascade rk4 own step, safety 0.4, generator dt_max 1e-3",
     {"run.step_safety": 0.4, "run.generator_dt_max": 1e-3}),
    ("cascade rk4 own step, generator dt_max 2e-3", {"run.generator_dt_max": 2e-3}),
    *[(f"cascade ars443 dt_max {h:g}", {"run.arm_scheme": "ars443", "run.dt_max": h})
      for h in (1e-3, 5e-4, 3e-4, 2e-4)],
    *[(f"cascade ars222 dt_max {h:g}", {"run.arm_scheme": "ars222", "run.dt_max": h})
      for h in (1e-3, 5e-4, 2.5e-4)],
    # the largest safety at which the paper's 20 s completes (at 0.95 Module I's explicit
    # RK4 crosses the generator funnel at 3.2 s)
    ("cascade ars443 safety 0.9, dt_max 1e-2",
     {"run.arm_scheme": "ars443", "run.step_safety": 0.9, "run.dt_max": 1e-2}),
]


#: The yardstick of the families' rows: whole-loop RK4 at this fixed step (s). On the
#: paper's case it is within 2.4e-7 of the adaptive reference in x̂ (1e-4: 1.8e-7): the two
#: agree no closer, so the families' errors carry about that uncertainty.
FINE_DT = 5e-5


#: The configurations of ``--quick``.
QUICK = ("rk4 fixed 1e-4 (before)", "rk4 fixed 0.00025", "cascade rk4 own step (default)",
         "cascade ars443 dt_max 0.001")


def _errors(frames, ref) -> dict:
    diffs = {d.name: d for d in compare(ref, frames)}
    if diffs["phi"].samples != len(frames):
        raise AssertionError(f"{len(frames) - diffs['phi'].samples} samples not on the "
                             "reference's grid")
    out = {f"err_{name}": diffs[name].max_abs for name in ("phi", "q", "xhat")}
    out["min_margin"] = min(float(np.min(1.0 - np.abs(f.s) / f.rho)) for f in frames)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--quick", action="store_true", help="the four configurations of QUICK")
    ap.add_argument("--families", nargs="*", default=["strip", "sheet", "random"],
                    help="families whose default schedule and peer step are checked")
    ap.add_argument("--family-n", type=int, default=300)
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    out = Path(args.out)
    from engine import build_problem, load_scenario
    from engine.runner import simulate

    base = {"run.t_end": args.t_end}
    t0 = time.perf_counter()
    ref_run = simulate(build_problem(load_scenario("paper", base)), backend="reference",
                       keep_frames=True)
    ref_s = time.perf_counter() - t0
    ref = ref_run.frames
    rows = [{"config": "reference DOP853 rtol 1e-10", "steps": ref_run.stats.steps,
             "wall_s": ref_s, "ok": ref_run.ok}]
    configs = [c for c in CONFIGS if c[0] in QUICK] if args.quick else CONFIGS
    for label, ov in configs:
        prob = build_problem(load_scenario("paper", {**base, **ov}))
        res = simulate(prob, keep_frames=True)
        st = res.stats
        row = {"config": label, "integrator": st.integrator, "arm_scheme": prob.run.arm_scheme,
               "step_policy": prob.run.step_policy, "step_safety": prob.run.step_safety,
               "dt_max": prob.run.dt_max, "steps": st.steps, "arm_steps": st.arm_steps,
               "h_min": st.h_min,
               "h_max": st.h_max, "step_s": st.step_s, "record_s": st.record_s,
               "compile_s": st.compile_s, "wall_s": res.wall_s,
               "after_compile_s": res.wall_s - st.compile_s,
               "ns_per_agent_step": st.ns_per_agent_step, "ok": res.ok,
               "failure": res.failure.describe() if res.failure else "",
               **_errors(res.frames, ref)}
        rows.append(row)
        print(json.dumps(row), flush=True)
    families = [family_row(f, args.family_n, args.t_end) for f in args.families]
    out.mkdir(parents=True, exist_ok=True)
    (out / "timetosolution.json").write_text(json.dumps(
        {"machine": machine(), "rows": rows, "families": families}, indent=1))
    _table(rows, families, args.t_end, out)
    _plot(rows, out)


def family_row(family: str, n: int, t_end: float) -> dict:
    """One family at n agents over t_end: the engine's default schedule and whole-loop RK4
    at the peers' step, each against whole-loop RK4 at `FINE_DT`."""
    from engine.runner import simulate

    from .throughput import family_problem, peer_step, schedule_20s

    def run(ov: dict):
        prob = family_problem(family, n, {"run.t_end": t_end, **ov})
        return prob, simulate(prob, keep_frames=True)

    _, fine = run({"run.integrator": "rk4", "run.step_policy": "fixed", "run.dt": FINE_DT})
    prob, eng = run({})
    sample_dt = prob.run.sample_dt  # the fixed step must divide it: the largest that does
    peer = sample_dt / math.ceil(sample_dt / peer_step(schedule_20s(prob)) - 1e-9)
    _, rk4 = run({"run.integrator": "rk4", "run.step_policy": "fixed", "run.dt": peer})
    row = {"family": family, "n": prob.n, "fine_ok": fine.ok, "peer_dt": peer}
    for name, res in (("engine", eng), ("peer", rk4)):
        row[f"{name}_ok"] = res.ok
        row[f"{name}_steps"] = res.stats.steps
        row[f"{name}_arm_steps"] = res.stats.arm_steps
        row.update({f"{name}_{k}": v for k, v in _errors(res.frames, fine.frames).items()})
    print(json.dumps(row), flush=True)
    return row


def _table(rows: list[dict], families: list[dict], t_end: float, out: Path) -> None:
    lines = [
        "# Time to solution: the paper's case", "",
        f"Machine: {machine()}; f64, all threads, one process. Horizon {t_end:g} s, 2001 "
        "samples. Error: largest |engine − reference| over every sample (reference: scipy "
        "DOP853, rtol 1e-10, atol 1e-12; its own time in the "
        "first row). Compile time apart; `after compile` is the run's wall time minus it.", "",
        "Steps: Module I's and Module II's (they differ where Module I has its own step); "
        "h: Module I's step.", "",
        "| configuration | steps (I / II) | h (s) | stepping (s) | recording (s) "
        "| after compile (s) | compile (s) | err φ | err q | err x̂ | min 1−|s|/ϱ | completed |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "step_s" not in r:
            lines.append(f"| {r['config']} | {r['steps']} | adaptive | | | {r['wall_s']:.2f} "
                         "| | | | | | yes |")
            continue
        ok = "yes" if r["ok"] else f"no: {r['failure']}"
        lines.append(
            f"| {r['config']} | {r['steps']} / {r.get('arm_steps', r['steps'])} "
            f"| {r['h_min']:.2g}–{r['h_max']:.2g} "
            f"| {r['step_s']:.3f} | {r['record_s']:.3f} | {r['after_compile_s']:.3f} "
            f"| {r['compile_s']:.2f} | {r['err_phi']:.1e} | {r['err_q']:.1e} "
            f"| {r['err_xhat']:.1e} | {r['min_margin']:.3f} | {ok} |")
    if families:
        lines += [
            "", f"## The families: error against whole-loop RK4 at {FINE_DT:g} s", "",
            "The steps that 1e-6 needs on the paper's case, on the built-in families (every "
            f"sample over {t_end:g} s): the engine's default schedule, and whole-loop RK4 at "
            "the peers' fixed step of throughput.md (`peer_step`; the peers' RK4 is the "
            "engine's, so their error at a step is this).", "",
            "| family | n | engine steps (I / II) | engine err φ | q | x̂ | peer step (s) "
            "| peer steps | peer err φ | q | x̂ | completed |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for f in families:
            ok = all(f[k] for k in ("fine_ok", "engine_ok", "peer_ok"))
            lines.append(
                f"| {f['family']} | {f['n']} | {f['engine_steps']} / {f['engine_arm_steps']} "
                f"| {f['engine_err_phi']:.1e} | {f['engine_err_q']:.1e} "
                f"| {f['engine_err_xhat']:.1e} | {f['peer_dt']:.3g} | {f['peer_steps']} "
                f"| {f['peer_err_phi']:.1e} | {f['peer_err_q']:.1e} "
                f"| {f['peer_err_xhat']:.1e} | {'yes' if ok else 'no'} |")
    (out / "timetosolution.md").write_text("\n".join(lines) + "\n")


def _plot(rows: list[dict], out: Path) -> None:
    plt = pyplot()
    if plt is None:
        return
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for r in rows:
        if "step_s" not in r or not r["ok"]:
            continue
        ax.loglog(r["step_s"], r["err_xhat"], "o")
        ax.annotate(r["config"], (r["step_s"], r["err_xhat"]), fontsize=6)
    ax.axhline(1e-6, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel("stepping time (s), paper case, 20 s simulated")
    ax.set_ylabel("max |x̂ − x̂_ref|")
    ax.set_title("time to solution against accuracy")
    fig.tight_layout()
    fig.savefig(out / "timetosolution.png", dpi=120)


if __name__ == "__main__":
    main()
