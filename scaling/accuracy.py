"""Accuracy against cost: the engine at a stated tolerance ``run.engine_rtol``.

    python -m scaling.accuracy [--rtols 1e-3 ... 1e-9] [--tts-n 10000] [--quick]
    python -m scaling.accuracy --calibrate

The error is the largest over every sample, relative to each quantity's largest magnitude
over the run (φ, q, x̂; docs/model.md §7.4), the same measure the tolerance states. In one
run, side by side:

1. **The paper's case** over ``--t-end`` (20) s against a truth (the reference by scipy
   LSODA at rtol 1e-12, atol 1e-14, `TRUTH`; run once here, its time reported), beside the
   reference at its defaults (DOP853, rtol 1e-10) measured against the same truth: for
   each tolerance and each Module II scheme (RK4, the default; ARS(4,4,3)), the steps, the
   wall time after compile, the relative error per quantity, whether it meets the
   tolerance, and whether every claim of docs/model.md §5 has the verdict of the default
   run.
2. **The three families at n = 300** (``--family-n``) over the same horizon against
   whole-loop RK4 at `FAMILY_TRUTH_DT` (the reference is too slow there): the same columns,
   RK4.
3. **Time to solution at n = ``--tts-n``** (strip, sheet, random; the same horizon;
   recording every sample into memory, no file): wall time after compile and ns per
   agent-step at the tolerances of ``--tts-rtols``, beside the default caps.

``--calibrate`` instead runs the measurements the error models of
`engine.executors.accuracy` were fitted to (each module's step swept with the other small)
and writes them to ``accuracy_calibration.md``. Writes
``results/scaling/accuracy.{md,json,png}``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from engine.executors.accuracy import TRUTH  # the paper's case's truth (scenario keys)

from .common import OUT, machine, merged_rows, pyplot, solver_label

RTOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9)
#: The families' truth: whole-loop RK4 at this step (s). Measured on the sheet at n = 300
#: against RK4 at 1.25e-5 s: 5e-5 s errs by 1.8e-9 relative in x̂ (the step the families'
#: rows had until 2026-12-24, `FAMILY_TRUTH_DT_BEFORE`, which could not judge 1e-9) and
#: 2.5e-5 s by 5.1e-10, so 1.25e-5 s by about 1.5e-10 (the h² law of `MODULE_II`).
FAMILY_TRUTH_DT = 1.25e-5
FAMILY_TRUTH_DT_BEFORE = 5e-5
TTS_RTOLS = (1e-3, 1e-6, 1e-8)
#: The parts of a run (``--parts``).
PARTS = ("paper", "families", "tts")
QUANTITIES = ("phi", "q", "xhat")


def relative_errors(frames, truth) -> dict[str, float]:
    """Largest |y − y_truth| over the samples both share, over the largest |y_truth|, for
    φ, q and x̂ (``err_<name>``) and their largest (``err``)."""
    from engine.analysis.compare import compare

    diffs = {d.name: d for d in compare(truth, frames)}
    if diffs["phi"].samples != len(truth):
        raise AssertionError(f"{len(truth) - diffs['phi'].samples} samples not shared")
    out = {}
    for name in QUANTITIES:
        scale = max(float(np.max(np.abs(getattr(f, name)))) for f in truth)
        out[f"err_{name}"] = diffs[name].max_abs / scale
    out["err"] = max(out[f"err_{name}"] for name in QUANTITIES)
    return out


def _verdicts(res) -> list[str]:
    from engine.analysis.claims import evaluate

    return [c.verdict for c in evaluate(res.problem, res.metrics, res.failure)]


def _run(prob, truth=None) -> tuple[dict, object]:
    from engine.runner import simulate

    res = simulate(prob, keep_frames=truth is not None)
    st = res.stats
    row = {"engine_rtol": prob.run.engine_rtol, "arm_scheme": prob.run.arm_scheme,
           "steps": st.steps, "arm_steps": st.arm_steps, "h_min": st.h_min, "h_max": st.h_max,
           "after_compile_s": res.wall_s - st.compile_s, "compile_s": st.compile_s,
           "ns_per_agent_step": st.ns_per_agent_step, "ok": res.ok,
           "failure": res.failure.describe() if res.failure else "",
           "made": time.strftime("%Y-%m-%d"), "machine": machine()}
    if truth is not None and res.ok:
        row.update(relative_errors(res.frames, truth))
        tol = prob.run.engine_rtol
        row["meets"] = bool(tol == 0 or row["err"] <= tol)
    return row, res


def _reference(keys: dict) -> tuple[dict, object]:
    """The paper's case on the reference with ``keys``: its row (solver, tolerances, steps,
    wall time) and its result, frames kept."""
    from engine import build_problem, load_scenario
    from engine.runner import simulate

    prob = build_problem(load_scenario("paper", keys))
    t0 = time.perf_counter()
    res = simulate(prob, backend="reference", keep_frames=True)
    run = prob.run
    return ({"method": run.method, "rtol": run.rtol, "atol": run.atol, "steps": res.stats.steps,
             "wall_s": time.perf_counter() - t0, "ok": res.ok}, res)


def paper_truth(t_end: float, default_reference: bool = True) -> tuple[dict, list]:
    """The truth of the paper's case over ``t_end`` (`TRUTH`): its row and frames; with
    ``default_reference`` the row also holds the reference at its defaults measured
    against it (``default``: that run's row and its errors)."""
    row, truth = _reference({"run.t_end": t_end, **TRUTH})
    print(json.dumps({"truth": row}), flush=True)
    if default_reference:
        ref_row, ref = _reference({"run.t_end": t_end})
        row["default"] = {**ref_row, **relative_errors(ref.frames, truth.frames)}
        print(json.dumps({"default reference": row["default"]}), flush=True)
    return row, truth.frames


def paper_rows(rtols, schemes, t_end: float) -> tuple[dict, list[dict]]:
    """The truth's row (`paper_truth`, the default reference measured against it) and one
    row per (scheme, tolerance) on the paper's case."""
    from engine import build_problem, load_scenario

    truth_row, truth = paper_truth(t_end)
    rows = []
    default = None
    for scheme in schemes:
        for tol in (0.0, *rtols):
            prob = build_problem(load_scenario("paper", {
                "run.t_end": t_end, "run.engine_rtol": tol, "run.arm_scheme": scheme}))
            row, res = _run(prob, truth)
            verdicts = _verdicts(res)
            default = default or verdicts
            row["verdicts_unchanged"] = verdicts == default
            row["case"] = "paper"
            rows.append(row)
            print(json.dumps(row), flush=True)
    return truth_row, rows


def _tolerances(scheme: str, rtols) -> tuple[float, ...]:
    """The tolerances a family row runs: the default caps too for the default scheme."""
    return (0.0, *rtols) if scheme == "rk4" else tuple(rtols)


def family_rows(families, n: int, rtols, t_end: float, schemes=("rk4",),
                truth: bool = True) -> list[dict]:
    """Per family at n agents and Module II scheme, each tolerance (and, for RK4, the default
    caps): against whole-loop RK4 at `FAMILY_TRUTH_DT` (``truth``), or timed only (the time to
    solution at a size whose truth is not affordable; the smaller families' rows give its
    error)."""
    from engine.runner import simulate

    from .throughput import family_problem

    rows = []
    for family in families:
        frames = None
        if truth:
            fine = simulate(family_problem(family, n, {
                "run.t_end": t_end, "run.integrator": "rk4", "run.step_policy": "fixed",
                "run.dt": FAMILY_TRUTH_DT}), keep_frames=True)
            if not fine.ok:
                raise AssertionError(f"{family}: the truth run failed: "
                                     f"{fine.failure.describe()}")
            frames = fine.frames
        for scheme in schemes:
            for tol in _tolerances(scheme, rtols):
                row, _ = _run(family_problem(family, n, {
                    "run.t_end": t_end, "run.engine_rtol": tol, "run.arm_scheme": scheme}),
                    frames)
                row.update(case=family, n=n, truth_dt=FAMILY_TRUTH_DT if truth else None)
                rows.append(row)
                print(json.dumps(row), flush=True)
    return rows


def scheduled_steps(row: dict, t_end: float) -> tuple[int, int]:
    """(Module I, Module II) steps that today's step policy gives a family row's scenario
    over ``t_end``, without running it: a committed row whose own counts differ was made
    with other error models or caps."""
    from engine.executors.schedule import build_schedule

    from .throughput import family_problem

    sch = build_schedule(family_problem(row["case"], row["n"], {
        "run.t_end": t_end, "run.engine_rtol": row["engine_rtol"],
        "run.arm_scheme": row["arm_scheme"]}))
    return int(sch.counts.sum()), int(sch.arm_counts.sum())


#: The calibration sweeps: (label, scenario keys) on the paper's case.
CALIBRATION: list[tuple[str, dict]] = [
    *[(f"Module II rk4 h = {h:g}", {"run.generator_step": "shared", "run.step_safety": 0.95,
                                     "run.dt_max": h})
      for h in (5e-5, 7e-5, 1e-4, 1.5e-4, 2e-4, 2.5e-4, 3e-4, 3.5e-4, 4.5e-4)],
    *[(f"Module II {s} h = {h:g}", {"run.arm_scheme": s, "run.step_safety": 0.95,
                                     "run.dt_max": h})
      for s in ("ars443", "ars222") for h in (1e-4, 2e-4, 3e-4, 5e-4, 1e-3, 2e-3, 5e-3)],
    *[(f"Module I h = {h:g}", {"run.dt_max": 1e-4, "run.generator_safety": 0.95,
                                "run.generator_dt_max": h})
      for h in (4e-4, 5e-4, 7e-4, 1e-3, 1.25e-3, 1.5e-3, 2e-3)],
]


def calibrate(out: Path) -> list[dict]:
    """The measurements behind `engine.executors.accuracy`'s constants: printed, and
    written to ``out/accuracy_calibration.md`` with each point's e / h^p."""
    from engine import build_problem, load_scenario
    from engine.executors.accuracy import MODULE_I, MODULE_II

    truth_row, truth = paper_truth(20.0, default_reference=False)
    rows = []
    lines = ["# The error models' calibration (`python -m scaling.accuracy --calibrate`)", "",
             f"Machine: {machine()}. The paper's case over 20 s against the truth "
             f"({solver_label(truth_row)}, as in accuracy.md); relative errors as in accuracy.md; "
             "each module's step swept with the other small. c = e_x̂ / h^p with the p of the "
             "model's power law that gives the error at h, the larger of its laws there "
             "(engine/executors/accuracy.py takes the largest c on each power law; RK4 near "
             "its stability bound, λh ≈ 2.4 at 4.35e-4 s, which step_safety keeps it from, "
             "and Module I's steps under 7e-4 s, where Module II's error is all there is, "
             "are off it).", "",
             "| sweep | h (s) | err φ | err q | err x̂ | p | c = e_x̂ / h^p | model's c |",
             "|---|---|---|---|---|---|---|---|"]
    for label, ov in CALIBRATION:
        row, _ = _run(build_problem(load_scenario("paper", ov)), truth)
        row["config"] = label
        rows.append(row)
        model = MODULE_I if label.startswith("Module I ") else \
            MODULE_II[ov.get("run.arm_scheme", "rk4")]
        h = row["h_max"] if label.startswith("Module I ") else row["h_max"] / (
            row["arm_steps"] / row["steps"])
        law = model.binding(h)  # the power law the model gives this step's error by
        line = (f"| {label} | {h:.3g} | {row.get('err_phi', np.nan):.2e} "
                f"| {row.get('err_q', np.nan):.2e} | {row.get('err_xhat', np.nan):.2e} "
                f"| {law.order} | {row.get('err_xhat', np.nan) / h**law.order:.3g} "
                f"| {law.constant:.3g} |")
        lines.append(line)
        print(line, flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "accuracy_calibration.md").write_text("\n".join(lines) + "\n")
    return rows


def _tol(t: float) -> str:
    return "default caps" if t == 0 else f"{t:.0e}"


def _err_row(r: dict) -> str:
    if not r["ok"]:
        return f"| {_tol(r['engine_rtol'])} | {r['steps']} / {r['arm_steps']} | | | | | no: " \
               f"{r['failure']} |"
    return (f"| {_tol(r['engine_rtol'])} | {r['steps']} / {r['arm_steps']} "
            f"| {r['after_compile_s']:.3f} | {r['err_phi']:.1e} | {r['err_q']:.1e} "
            f"| {r['err_xhat']:.1e} | {'yes' if r['meets'] else '**no**'}"
            + (f" | {'yes' if r['verdicts_unchanged'] else '**no**'} |"
               if "verdicts_unchanged" in r else " |"))


def _made(rows: list[dict], here: str) -> str:
    """When (and, where not on ``here``, the machine on which) ``rows`` were run: a table
    merged from several runs (``--merge``) keeps each row's own."""
    when = dict.fromkeys(
        (r["made"] + ("" if r["machine"] == here else f" on {r['machine']}")) if "made" in r
        else "undated (before dates were recorded)" for r in rows)
    return "Rows run " + "; ".join(when) + "."


def _table(truth: dict, paper: list[dict], families: list[dict], tts: list[dict],
           t_end: float, out: Path) -> None:
    head = ("| engine_rtol | steps (I / II) | after compile (s) | err φ | err q | err x̂ "
            "| meets |")
    here = machine()
    lines = [
        "# Accuracy against cost: `run.engine_rtol`", "",
        f"Machine: {here}; f64, all threads, one process. Made by "
        "`python -m scaling.accuracy`. Error: the largest |engine − truth| over every "
        f"sample of {t_end:g} s, relative to the quantity's largest |truth| (docs/model.md "
        "§7.4); *meets*: at most engine_rtol. *default caps*: engine_rtol = 0, run.dt_max and "
        "run.generator_dt_max as they are. Compile time apart.", "",
    ]
    if paper:
        lines += ["## The paper's case against the truth", "",
                  f"Truth: {solver_label(truth)}, {truth['steps']} steps, {truth['wall_s']:.1f} s. "
                  "*claims*: every claim of docs/model.md §5 has the default run's verdict. "
                  + _made(paper, here), ""]
    if paper and "default" in truth:
        d = truth["default"]
        lines += [f"The reference at its defaults ({solver_label(d)}, {d['steps']} steps, "
                  f"{d['wall_s']:.1f} s) is itself {d['err_phi']:.1e} in φ, {d['err_q']:.1e} "
                  f"in q and {d['err_xhat']:.1e} in x̂ from the truth: under a tolerance of "
                  "that size it cannot judge the engine.", ""]
    for scheme in dict.fromkeys(r["arm_scheme"] for r in paper):
        lines += [f"### Module II by {scheme}", "", head + " claims |",
                  "|---|---|---|---|---|---|---|---|"]
        lines += [_err_row(r) for r in paper if r["arm_scheme"] == scheme]
        lines.append("")
    if families:
        lines += ["## The families against whole-loop RK4 at a fine fixed step", "",
                  _made(families, here) + " Each table names its yardstick's step (merged "
                  "rows keep theirs).", ""]
        for fam, scheme in dict.fromkeys((r["case"], r["arm_scheme"]) for r in families):
            rows = [r for r in families if (r["case"], r["arm_scheme"]) == (fam, scheme)]
            steps = ", ".join(f"{dt:g}" for dt in dict.fromkeys(
                r.get("truth_dt", FAMILY_TRUTH_DT_BEFORE) for r in rows))
            lines += [f"### {fam}, n = {rows[0]['n']}, Module II by {scheme} "
                      f"(against RK4 at {steps} s)", "", head, "|---|---|---|---|---|---|---|"]
            lines += [_err_row(r) for r in rows]
            lines.append("")
    if tts:
        lines += [f"## Time to solution at n = {tts[0]['n']}, {t_end:g} s", "",
                  "The error at each tolerance is that of the "
                  f"n = {families[0]['n'] if families else '—'} rows above (the truth is not "
                  "affordable at this n). " + _made(tts, here), "",
                  "| family | Module II | engine_rtol | steps (I / II) | after compile (s) "
                  "| ns per agent-step (Module II) | completed |",
                  "|---|---|---|---|---|---|---|"]
        for r in tts:
            ok = "yes" if r["ok"] else f"no: {r['failure']}"
            now = scheduled_steps(r, t_end)
            if now != (r["steps"], r["arm_steps"]):  # merged from a run under other models
                ok += (f" (**made with earlier caps**: today's schedule takes {now[0]} / "
                       f"{now[1]} steps)")
            lines.append(f"| {r['case']} | {r['arm_scheme']} | {_tol(r['engine_rtol'])} "
                         f"| {r['steps']} / "
                         f"{r['arm_steps']} | {r['after_compile_s']:.1f} "
                         f"| {r['ns_per_agent_step']:.0f} | {ok} |")
    (out / "accuracy.md").write_text("\n".join(lines) + "\n")


def _plot(paper: list[dict], families: list[dict], t_end: float, out: Path) -> None:
    plt = pyplot()
    if plt is None:
        return
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    groups: dict[str, list[dict]] = {}
    for r in paper + families:
        if r["ok"] and r["engine_rtol"] > 0:
            label = f"paper, {r['arm_scheme']}" if r["case"] == "paper" else \
                f"{r['case']} n = {r['n']}, {r['arm_scheme']}"
            groups.setdefault(label, []).append(r)
    for label, rows in groups.items():
        x = [r["after_compile_s"] for r in rows]
        y = [r["err"] for r in rows]
        line, = ax.loglog(x, y, "o-", label=label)
        for r, xi, yi in zip(rows, x, y, strict=True):
            ax.annotate(f"{r['engine_rtol']:.0e}", (xi, yi), fontsize=6, color=line.get_color())
    ax.set_xlabel(f"wall time after compile (s), {t_end:g} s simulated")
    ax.set_ylabel("largest relative error (φ, q, x̂)")
    ax.set_title("run.engine_rtol: error against cost (labels: the tolerance asked)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "accuracy.png", dpi=120)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=20.0, help="horizon of every row (s)")
    ap.add_argument("--rtols", type=float, nargs="*", default=list(RTOLS))
    ap.add_argument("--schemes", nargs="*", default=["rk4", "ars443"],
                    help="Module II's schemes on the paper's case")
    ap.add_argument("--family-schemes", nargs="*", default=["rk4"],
                    help="Module II's schemes on the families and at --tts-n")
    ap.add_argument("--parts", nargs="*", choices=PARTS, default=list(PARTS))
    ap.add_argument("--merge", action="store_true",
                    help="keep the rows of the accuracy.json in --out that this run does not "
                    "replace (same case, n, scheme, tolerance)")
    ap.add_argument("--families", nargs="*", default=["strip", "sheet", "random"])
    ap.add_argument("--family-n", type=int, default=300)
    ap.add_argument("--tts-n", type=int, default=10_000, help="0: no time-to-solution rows")
    ap.add_argument("--tts-rtols", type=float, nargs="*", default=list(TTS_RTOLS))
    ap.add_argument("--calibrate", action="store_true",
                    help="the error models' measurements instead (printed)")
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    if args.calibrate:
        calibrate(Path(args.out))
        return
    out = Path(args.out)
    old = json.loads((out / "accuracy.json").read_text()) if args.merge else {}
    truth, paper = old.get("truth", {}), []
    families, tts = [], []
    if "paper" in args.parts:
        truth, paper = paper_rows(args.rtols, args.schemes, args.t_end)
    if "families" in args.parts:
        families = family_rows(args.families, args.family_n, args.rtols, args.t_end,
                               args.family_schemes)
    if "tts" in args.parts and args.tts_n:
        tts = family_rows(args.families, args.tts_n, args.tts_rtols, args.t_end,
                          args.family_schemes, truth=False)
    paper = merged_rows(old.get("paper", []), paper)
    families = merged_rows(old.get("families", []), families)
    tts = merged_rows(old.get("tts", []), tts)
    out.mkdir(parents=True, exist_ok=True)
    (out / "accuracy.json").write_text(json.dumps(
        {"machine": machine(), "truth": truth, "paper": paper, "families": families,
         "tts": tts}, indent=1))
    _table(truth, paper, families, tts, args.t_end, out)
    _plot(paper, families, args.t_end, out)


if __name__ == "__main__":
    main()
