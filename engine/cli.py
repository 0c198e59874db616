"""The ``ppc-swarm`` command line: each command is one call into the Python API.

Commands: ``run`` (`engine.simulate`), ``validate`` (`engine.validate`), ``scenario
show|list`` (`engine.load_scenario`), ``graph check|show`` (`engine.check_graph`,
`engine.analysis.graph_figure.draw_graph`), ``inspect`` (`engine.open_run`), ``resume``
(`engine.resume`), ``plot`` (`engine.analysis.figures.plot_run`), ``report``
(`engine.analysis.report.write_report`) and ``sweep`` (`engine.analysis.sweep.run_sweep`).

Every scenario argument is a built-in name or a TOML path; ``--set section.key=value``
overrides any key and the shorthand options (``--t-end``, ``--dt``, …) override
``run.*``. Exit status: 0 success; 1 a comparison or check that failed; 2 bad input or an
unusable file (one line, before any compute); 3 a run stopped by a guard.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
import unicodedata
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from .errors import Note, PPCSwarmError, ScenarioError
from .progress import enabled as progress_enabled

#: Shorthand options, the scenario key each sets, its type and its help (the default is
#: the scenario's, shown with each option).
RUN_OPTIONS: tuple[tuple[str, str, type, str], ...] = (
    ("--t-end", "run.t_end", float, "horizon (s)"),
    ("--dt", "run.dt", str, "tick of the time grid on which samples and control, sensor "
     "and link instants lie (s), or 'auto' (a quarter of RK4's bound); giving it also makes "
     "the engine take fixed steps of this tick (run.step_policy = fixed)"),
    ("--engine-rtol", "run.engine_rtol", float, "the engine's stated accuracy: largest "
     "error relative to each quantity's magnitude; its steps follow (0: run.dt_max's caps)"),
    ("--sample-dt", "run.sample_dt", float, "recording interval (s)"),
    ("--backend", "run.backend", str, "executor: taichi (the engine) | reference (numpy/scipy)"),
    ("--precision", "run.precision", str, "engine float: f64 | f32"),
    ("--threads", "run.threads", int, "engine CPU threads, 0: all (at most 4 per CPU)"),
    ("--seed", "run.seed", int, "seed of every random choice"),
    ("--engine-mode", "run.engine_mode", str, "auto | serial | parallel kernels (auto: "
     "serial below 1536 agents)"),
    ("--checkpoint-every", "record.checkpoint_every", float,
     "simulated seconds between checkpoints, 0: none (resume then restarts from t = 0)"),
)

#: Exit status of ``ppc-swarm`` (also in ``--help`` and README).
EXIT_CODES: tuple[tuple[int, str], ...] = (
    (0, "success"),
    (1, "a comparison (validate) or check (graph check, sweep) that failed"),
    (2, "bad input or an unusable file: one line, before any compute"),
    (3, "a run stopped by a guard (funnel crossed, non-finite state); the file says when"),
    (4, "no space left on the run file's disk; free space, then resume"),
    (130, "interrupted by SIGINT (Ctrl-C); the file is resumable"),
    (143, "interrupted by SIGTERM; the file is resumable"),
)

EPILOG = "\n".join([
    "exit status:", *(f"  {code:3d}  {text}" for code, text in EXIT_CODES), "",
    textwrap.fill("run files: --out never replaces an existing file unless --overwrite is "
                  "given, and never one that is not a ppc-swarm run file; a file being "
                  "written is locked (RUN.h5.lock beside it). resume continues a stopped or "
                  "killed run from its last checkpoint (record.checkpoint_every > 0; without "
                  "checkpoints it reruns from t = 0).", 88),
    "docs: README.md, docs/model.md (the model, its claims), docs/output.md (the files)"])


def _default(key: str) -> str:
    """The schema default of ``section.key``, for help texts."""
    from .config.schema import Scenario

    section, name = key.split(".")
    value = getattr(getattr(Scenario(), section), name)
    return str(value)


def _number(kind: type, low: float, strict: bool):
    """An argparse type: a ``kind`` number above (``strict``) or at least ``low``."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r}: expected {'an integer' if kind is int else 'a number'}") from None
        if not (value > low if strict else value >= low) or value != value:
            raise argparse.ArgumentTypeError(
                f"{text!r}: expected a number {'>' if strict else '>='} {low:g}")
        return value
    parse.__name__ = kind.__name__
    return parse


POSITIVE_INT = _number(int, 0, strict=True)


def _cpus() -> int:
    """The CPUs this process may run on."""
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") \
        else os.cpu_count() or 1


#: The items `ppc-swarm robustness` studies (`engine.analysis.robustness.ITEM_NAMES`, kept
#: here so that the parser imports nothing heavy).
ROBUSTNESS_ITEMS = ("noise", "quantum", "saturation", "period (zero hold)",
                    "period (first-order hold)", "delay", "delay (continuous)", "loss")
POSITIVE = _number(float, 0.0, strict=True)
NON_NEGATIVE = _number(float, 0.0, strict=False)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        print(f"ppc-swarm: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _add_quiet(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar (it is drawn on stderr only when that is a terminal)")


def _add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override any scenario key (TOML value); repeatable")


def _add_scenario_args(p: argparse.ArgumentParser, run_options: bool = True,
                       default: str | None = None) -> None:
    if default is None:
        p.add_argument("scenario", help="built-in scenario name or path to a TOML file")
    else:
        p.add_argument("scenario", nargs="?", default=default,
                       help=f"built-in scenario name or path to a TOML file (default {default})")
    _add_set(p)
    if run_options:
        for flag, key, _tp, text in RUN_OPTIONS:
            p.add_argument(flag, dest=key.replace(".", "__"), default=None, metavar="VALUE",
                           help=f"{text}; sets {key} (scenario default {_default(key)})")


def _overrides(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, str]]:
    """(overrides, key → option name) from --set and the shorthand options."""
    from .config.loading import parse_override

    out: dict[str, Any] = {}
    origin: dict[str, str] = {}

    def put(key: str, value: Any, option: str) -> None:
        if key in out and out[key] != value:  # a conflict is refused, not settled by order
            raise ScenarioError(key, value, f"set twice, to {out[key]!r} by {origin[key]} and "
                                f"to {value!r} by {option}; give it once")
        out[key], origin[key] = value, option

    for text in args.set:
        key, value = parse_override(text)
        put(key, value, "--set")
    for flag, key, tp, _text in RUN_OPTIONS:
        raw = getattr(args, key.replace(".", "__"), None)
        if raw is None:
            continue
        if key == "run.dt":
            try:
                value: Any = raw if raw == "auto" else float(raw)
            except ValueError:
                raise ScenarioError(f"{flag} ({key})", raw, "expected a number or 'auto'") from None
        else:
            try:
                value = tp(raw)
            except ValueError:
                raise ScenarioError(f"{flag} ({key})", raw,
                                    f"expected {'a number' if tp is float else 'an integer'}"
                                    ) from None
        put(key, value, flag)
    if origin.get("run.dt") == "--dt" and "run.step_policy" not in out:
        out["run.step_policy"], origin["run.step_policy"] = "fixed", "--dt"
    return out, origin


@contextmanager
def _named_options(origin: dict[str, str]) -> Iterator[None]:
    """Report a bad key set by a shorthand option under that option's name."""
    try:
        yield
    except ScenarioError as exc:
        flag = origin.get(exc.key)
        if flag and flag != "--set":
            raise ScenarioError(f"{flag} ({exc.key})", exc.value, exc.expected) from None
        raise


def _scenario(args: argparse.Namespace):
    """The scenario of ``args`` with every override applied and validated."""
    from .config.loading import load_scenario

    overrides, origin = _overrides(args)
    with _named_options(origin):
        return load_scenario(args.scenario, overrides)


def _load(args: argparse.Namespace, backends: tuple[str, ...] | None = None):
    """The problem of ``args``, after every scenario and cross-field check and the checks of
    the executors that will run it (default: the scenario's ``run.backend``)."""
    from .config.loading import load_scenario
    from .executors import executor_class
    from .problem import build_problem

    overrides, origin = _overrides(args)
    with _named_options(origin):
        prob = build_problem(load_scenario(args.scenario, overrides))
        for name in (prob.run.backend,) if backends is None else backends:
            executor_class(name).check(prob)
        return prob


def _width(text: str) -> int:
    """Columns a string takes on a terminal (a combining accent, as in x̂, takes none)."""
    return sum(not unicodedata.combining(ch) for ch in text)


def _print_table(rows: list[tuple[str, ...]], header: tuple[str, ...]) -> None:
    widths = [max(_width(str(r[i])) for r in [header, *rows]) for i in range(len(header))]

    def line(cells) -> str:
        return "  ".join(str(c) + " " * (w - _width(str(c)))
                         for c, w in zip(cells, widths, strict=True)).rstrip()

    print(line(header))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print(line(r))


CLAIM_HEADER = "claim (docs/model.md §5)"


def _print_claims(prob, results: dict) -> None:
    """The claims table of one run or of several (backend → result, the same problem): the
    measured value per run and the verdict (one word where all runs agree), then when each
    guarantee first failed and the links' rows, then one line naming what does not hold."""
    from .analysis import claims

    tables = {name: claims.evaluate(prob, r.metrics, r.failure) for name, r in results.items()}
    names = list(tables)
    rows = []
    for k, c in enumerate(tables[names[0]]):
        verdicts = [tables[name][k].verdict for name in names]
        rows.append((c.section, c.label, *(tables[name][k].measured for name in names),
                     verdicts[0] if len(set(verdicts)) == 1 else " / ".join(verdicts)))
    measured = ("measured",) if len(names) == 1 else tuple(names)
    _print_table(rows, ("§", CLAIM_HEADER, *measured, "verdict"))
    timeline = {n: {what: value for what, _, value in results[n].metrics.timeline_rows()}
                for n in names}
    extra = [(what, metric, *(timeline[n].get(what, "-") for n in names))
             for what, metric, _ in results[names[0]].metrics.timeline_rows()]
    if any(r.failure is not None for r in results.values()):  # between samples, maybe
        extra.append(("run stopped", "by a guard", *(
            "no" if results[n].failure is None else results[n].failure.describe()
            for n in names)))
    print()
    _print_table(extra, ("when / links", "metric", *measured))
    failing = [f"{r[0]} {r[1]}" for r in rows if r[-1] != claims.HOLDS]
    print(f"\nclaims: {len(rows) - len(failing)} of {len(rows)} hold"
          + (f"; not holding (or not reached) in {' / '.join(names)}: " + ", ".join(failing)
             if failing else ""))


def cmd_run(args: argparse.Namespace) -> int:
    """Run one scenario and print its metrics."""
    from .runner import simulate

    prob = _load(args)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    result = simulate(prob, out=args.out, overwrite=args.overwrite,
                      progress=progress_enabled(args.quiet))
    return _report(prob, result, args.out)


def cmd_resume(args: argparse.Namespace) -> int:
    """Continue a stopped or killed run into the same file from its last checkpoint."""
    from .runner import resume

    def announce(plan, point) -> None:
        print(f"resuming {plan.path} from step {point['step']} (t = {point['time']:g} s, "
              f"{point['samples']} samples kept of {plan.samples})")

    plan, result = resume(args.file, args.t_end, announce=announce,
                          progress=progress_enabled(args.quiet))
    if result is None:
        print(f"{args.file}: complete ({plan.samples} samples up to t = {plan.t_end:g} s); "
              "nothing to resume (give --t-end to extend)")
        return 0
    return _report(result.problem, result, args.file)


def _report(prob, result, out) -> int:
    print(f"scenario {prob.name}: n = {prob.n}, l = {prob.l}, t_end = {prob.time.t_end:g} s, "
          f"time-grid tick (run.dt) {prob.time.dt:g} s, {len(prob.time.sample_steps)} samples, "
          f"backend {result.backend}")
    print(f"graph: {prob.certificate.summary()}")
    raised = [(int(a), int(j)) for a, j in zip(*prob.controller.rho0_raised.nonzero(),
                                               strict=True)]
    if raised:
        print(f"[D9] tracking funnel rho_i0 raised for (agent, "
              f"{prob.arms.plant.coordinates}) {raised}")
    print(result.stats.describe() + f"; run wall time {result.wall_s:.3f} s")
    if result.backend == "taichi" and prob.run.engine_rtol > 0:
        from .executors.accuracy import calibration_note, describe
        from .executors.schedule import scheme

        print(describe(scheme(prob), prob.run.engine_rtol))
        if (note := calibration_note(prob.run, prob.arms.plant.models)) is not None:
            print(note)
    print()
    _print_claims(prob, {result.backend: result})
    if out:
        print(f"\nwrote {out}")
    if result.failure is not None:
        print(f"\nppc-swarm: run stopped: {result.failure.describe()}", file=sys.stderr)
        return 3
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    """Run both executors and compare them."""
    from .analysis.compare import COMPARED, REPORTED, validate

    prob = _load(args, COMPARED)
    val = validate(prob, rtol=args.rtol, atol=args.atol, abs_tol=args.abs_tol,
                   progress=progress_enabled(args.quiet))
    for res in val.results.values():
        print(res.stats.describe() + f"; wall {res.wall_s:.3f} s")
    from .executors.accuracy import calibration_note, imperfect_note, reference_note

    for note in (reference_note(prob.run), calibration_note(prob.run, prob.arms.plant.models),
                 imperfect_note(prob)):
        if note is not None:
            print(note)
    print(f"\nengine vs reference, {prob.name}: t in [0, {prob.time.t_end:g}] s, "
          f"{len(prob.time.sample_steps)} samples, scaled error with rtol = {args.rtol:g}, "
          f"atol = {args.atol:g}")
    rows = [(d.name, f"{d.max_abs:.3e}", f"{d.scaled:.3e}",
             f"<= {args.abs_tol:g}" if d.held else "-",
             "reported" if d.name in REPORTED else "ok" if d.passes(args.abs_tol) else "FAIL")
            for d in val.differences]
    _print_table(rows, ("quantity", "max |diff|", "scaled err", "abs tol", "verdict"))
    print(f"  max |diff|: the largest |taichi - reference| over samples, agents, components\n"
          f"  scaled err: RMS of |diff| / (atol + rtol |reference|); ok when <= 1\n"
          f"  abs tol: also held to max |diff| <= {args.abs_tol:g} (phi, q, xhat, edge "
          f"lengths)\n"
          f"  reported: shown, not judged: u and tau amplify the error of s by du/ds ~ k/rho^2 "
          f"(s itself is judged)")
    print()
    _print_claims(prob, val.results)
    for name, r in val.results.items():
        if r.failure is not None:
            print(f"{name} stopped: {r.failure.describe()}", file=sys.stderr)
    print(f"\nvalidate: {'PASS' if val.ok else 'FAIL'}")
    return 0 if val.ok else 1


def cmd_scenario(args: argparse.Namespace) -> int:
    """Show a resolved scenario, or list the built-ins."""
    from .config.loading import builtin_names

    if args.action == "list":
        for name in builtin_names():
            print(name)
        return 0
    if not args.scenario:
        raise ScenarioError(f"scenario {args.action}", None,
                            "expected a scenario name or path" if args.action == "show"
                            else "expected the path of the TOML file to write")
    if args.action == "new":
        return _new_scenario(args)
    sc = _scenario(args)
    if args.check:
        from .executors.schedule import build_schedule
        from .problem import build_problem
        from .resources import available, estimate

        prob = build_problem(sc)
        free = available()
        print(f"# memory: {estimate(sc).describe()}"
              + (f"; {free / 2**30:.3g} GiB available" if free is not None else ""))
        print(f"# {_plan(prob, build_schedule(prob))}")
    print(sc.to_toml(), end="")
    return 0


def _new_scenario(args: argparse.Namespace) -> int:
    """Write a scenario of one's own: ``--from``'s resolved keys, each with its meaning."""
    from dataclasses import replace

    from .config.loading import load_scenario
    from .io.paths import new_output_file, staged

    out = new_output_file(Path(args.scenario), args.overwrite)
    if out.suffix != ".toml":
        raise ScenarioError("scenario new", str(out), "expected a path ending in .toml")
    overrides, origin = _overrides(args)
    with _named_options(origin):
        base = load_scenario(args.source, overrides)
    sc = replace(base, name=out.stem, description="")
    head = (f"# A ppc-swarm scenario, started from the built-in '{args.source}' by `ppc-swarm "
            f"scenario new`.\n# Every key is below with its meaning; edit any, then "
            f"`ppc-swarm run {out}`.\n# The equations each key enters are in docs/model.md.\n")
    with staged(out, args.overwrite) as tmp:
        tmp.write_text(head + sc.to_toml(documented=True), encoding="utf-8")
    load_scenario(str(out))  # what we wrote loads back
    print(f"wrote {out} (from '{args.source}'); edit it, then: ppc-swarm run {out}")
    return 0


def _plan(prob, sch) -> str:
    """One line: the engine's steps over the run and the rates that set them."""
    st = prob.stiffness
    return (f"engine steps over {prob.run.t_end:g} s: {int(sch.counts.sum())} of Module I, "
            f"{int(sch.arm_counts.sum())} of Module II (Module II's h "
            f"{float(sch.arm_h.min()):.3g}..{float(sch.arm_h.max()):.3g} s, Module I's up to "
            f"{float(sch.h.max()):.3g} s); rates "
            f"at the funnels' floors (1/s): tracking {st.tracking:.4g}, generator "
            f"{st.generator:.4g} (Gershgorin bound {st.generator_gershgorin:.4g}), observer "
            f"{st.observer:.4g}")


def cmd_inspect(args: argparse.Namespace) -> int:
    """Summarise a run file."""
    from .io.reader import open_run

    with open_run(args.file) as run:
        attrs = run.attrs
        times = run.times
        checked = 0 if args.no_verify else run.verify()
        print(f"file      {args.file}")
        print(f"scenario  {attrs.get('scenario_name')}  n = {attrs.get('n')}  l = {attrs.get('l')}")
        print(f"backend   {attrs.get('backend')}  precision = {attrs.get('precision')}  "
              f"seed = {attrs.get('seed')}  format = {run.format_version}")
        print(f"status    {run.status}")
        span = f"{times[0]:g} .. {times[-1]:g} s" if len(times) else "empty"
        print(f"samples   {len(times)}  ({span})")
        print(f"recorded  {run.agent_ids.size} agents, {run.edge_ids.size} edges")
        ck = run.checkpoint
        print("checkpoint " + ("none" if ck is None else f"step {ck['step']} "
                               f"(t = {ck['time']:g} s, {ck['samples']} samples)"))
        if not args.no_verify:
            print(f"verified  {checked} chunks (Fletcher-32)")
        for key, value in run.metrics.items():
            if value.size == 1 and np.isinf(value):
                shown = "none measured"  # a minimum over no values (metrics.Metrics)
            elif value.size <= 3:
                shown = np.array2string(value, precision=5)
            else:
                finite = value[np.isfinite(value)]
                worst = f"max {finite.max():.4g}" if finite.size else "all NaN (never settled)"
                shown = f"[{' x '.join(map(str, value.shape))}] {worst}, {finite.size} finite"
            print(f"  {key:24s} {shown}")
    return 0


def cmd_watch(args: argparse.Namespace) -> int:
    """Follow a live run file until it ends; exit 0 complete, 3 failed, 1 otherwise."""
    from .analysis.watch import watch

    status = watch(args.file, interval=args.interval, wait=args.wait)
    print(f"{args.file}: {status}")
    return 0 if status == "complete" else 3 if status.startswith("failed") else 1


def cmd_view(args: argparse.Namespace) -> int:
    """Serve a browser viewer of a run file on this machine until Ctrl-C."""
    from .analysis.view.serve import serve

    def ready(url: str) -> None:
        print(f"viewing {args.file} at {url} (Ctrl-C to stop)", flush=True)

    try:
        serve(args.file, port=args.port, show=args.open, ready=ready)
    except KeyboardInterrupt:
        print("ppc-swarm: view stopped", file=sys.stderr)
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Write a run file in a form another tool reads."""
    from .io.export import export_h5md3d, export_rechunked

    if args.to == "h5md":  # --chunks agent, the one re-chunking offered
        print(f"wrote {export_rechunked(args.file, args.out, overwrite=args.overwrite)}")
        return 0
    print(f"wrote {export_h5md3d(args.file, args.out, overwrite=args.overwrite)}")
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    """Write the formation over time as MP4 or GIF."""
    from .analysis.animate import animate
    from .progress import TaskProgress

    bar = TaskProgress("animate", enabled=progress_enabled(args.quiet), unit="frame")
    try:
        made = animate(args.file, args.out, fps=args.fps, max_frames=args.max_frames,
                       max_agents=args.max_agents, overwrite=args.overwrite,
                       progress=lambda _done, _total: bar.update(), turn=args.turn)
    finally:
        bar.close()
    print(f"wrote {made.path} ({made.frames} frames, {made.mode}, {made.agents} agents, "
          f"{made.view})")
    return 0


def cmd_graph(args: argparse.Namespace) -> int:
    """Certify a scenario's graph (always in full), or draw it."""
    if args.action == "show":
        from .analysis.graph_figure import draw_graph
        from .analysis.mpl import image_format
        from .io.paths import new_output_file

        out = args.out or "graph.png"
        new_output_file(out, args.overwrite)  # refused before the graph is built and certified
        image_format(out)
        draw_graph(_load(args, backends=()), out, overwrite=args.overwrite)
        print(f"wrote {out}")
        return 0
    for option, value in (("--out", args.out), ("--overwrite", args.overwrite or None)):
        if value is not None:
            raise ScenarioError(option, value, "applies to `graph show` only (`graph check` "
                                "writes nothing)")
    from .certify import check_graph
    from .progress import TaskProgress

    bar = TaskProgress("graph check", enabled=progress_enabled(args.quiet), unit="stage")
    try:
        check = check_graph(_scenario(args), stage=lambda name: bar.update(1, note=name))
    finally:
        bar.close()
    print(f"graph of {check.scenario.name} ({check.scenario.graph.family})")
    _print_table(check.rows(), ("test", "value", "verdict"))
    return 0 if check.ok else 1


def cmd_plot(args: argparse.Namespace) -> int:
    """Draw Figures 2–9 of a run file into a folder."""
    from .analysis.figures import plot_run

    paths, status = plot_run(args.file, args.out, pdf=args.pdf, max_lines=args.max_lines,
                             only=args.only)
    for path in paths:
        print(path)
    if status != "complete":
        print(f"{args.file}: {status}; figures end at the last sample, marked", file=sys.stderr)
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    """Run the paper's case (or a scenario) on both executors and write the report."""
    from .analysis.report import write_report
    from .progress import TaskProgress

    overrides, _origin = _overrides(args)
    bar = TaskProgress(f"report {args.scenario}", enabled=progress_enabled(args.quiet),
                       unit="run")
    try:
        write_report(args.scenario, Path(args.out), overrides, pdf=args.pdf,
                     studies=not args.no_studies, progress=lambda note: bar.update(1, note))
    finally:
        bar.close()
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run a sweep of scenario variants (locally or on a Dask cluster)."""
    from .analysis.sweep import run_sweep, sweep_from_args

    spec = sweep_from_args(args.file, args.scenario, args.name, args.grid, args.set)

    from .progress import TaskProgress

    bar = TaskProgress(f"sweep {spec.name}", enabled=progress_enabled(args.quiet),
                       unit="variant")

    def progress(done: int, total: int, row: dict) -> None:
        bar.set_total(total)
        print(f"[{done}/{total}] variant {row['variant']}: {row['status']} "
              f"({row.get('process_s', 0):.1f} s)", flush=True)
        bar.update(1, note=f"variant {row['variant']}: {row['status']}")

    try:
        rows = run_sweep(spec, args.out, scheduler=args.scheduler, workers=args.workers,
                         timeout=args.timeout, progress=progress)
    finally:
        bar.close()
    bad = [r for r in rows if not str(r["status"]).startswith(("complete", "failed"))]
    print(f"{len(rows)} variants -> {Path(args.out) / 'summary.md'}")
    return 1 if bad else 0


def cmd_robustness(args: argparse.Namespace) -> int:
    """The margins each claim keeps against each imperfection (docs/model.md §9)."""
    import time

    from .analysis.robustness import ITEM_NAMES, check_items, chosen_items, study
    from .analysis.robustness_folder import claim_outputs, earlier_study, write
    from .io.provenance import machine
    from .progress import TaskProgress

    overrides, _origin = _overrides(args)
    _load(args)  # every scenario check before any compute,
    chosen = chosen_items(args.scenario, overrides, args.items or None)
    check_items(args.scenario, overrides, chosen, not args.no_reference)  # every item's,
    earlier = (earlier_study(args.out, args.scenario, overrides, args.seeds)
               if args.merge else None)  # the study's it merges into,
    claim_outputs(args.out, args.items or list(ITEM_NAMES), earlier)  # and the folder's
    bar = TaskProgress(f"robustness {args.scenario}", enabled=progress_enabled(args.quiet),
                       unit="level")
    t0 = time.perf_counter()
    try:
        results = study(args.scenario, overrides, args.items or None, args.seeds,
                        reference=not args.no_reference, workers=args.workers,
                        scheduler=args.scheduler, progress=lambda note: bar.update(1, note))
    finally:
        bar.close()
    path = write(results, args.out, args.scenario, overrides, args.seeds, machine(),
                 time.perf_counter() - t0, args.workers, args.scheduler, earlier)
    print(f"{sum(len(r.evaluations) for r in results)} levels -> {path / 'README.md'}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ppc-swarm``."""
    from ._version import __version__

    p = _Parser(prog="ppc-swarm", formatter_class=argparse.RawDescriptionHelpFormatter,
                description="Simulate swarms of robots (two-link arms, serial chains, point "
                "masses) under the modular prescribed-performance formation controller "
                "(Shi, Han, Zhang & Zhang, Electronics 2025): the Taichi engine, the "
                "numpy/scipy reference, HDF5 run files (H5MD). Scenarios are built-in names "
                "(scenario list) or TOML files.",
                epilog=EPILOG)
    p.add_argument("--version", action="version", version=f"ppc-swarm {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser,
                           metavar="COMMAND")
    r = sub.add_parser("run", help="run a scenario and print its metrics")
    _add_scenario_args(r)
    r.add_argument("--out", default=None, help="HDF5 file to write (H5MD layout); must not "
                   "exist unless --overwrite")
    r.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    _add_quiet(r)
    r.set_defaults(fn=cmd_run)
    v = sub.add_parser("validate", help="run both executors and compare them")
    _add_scenario_args(v, default="paper")
    v.add_argument("--abs-tol", type=NON_NEGATIVE, default=1e-6,
                   help="max |diff| allowed on phi, q, xhat, edge lengths (default 1e-6)")
    v.add_argument("--rtol", type=NON_NEGATIVE, default=1e-6,
                   help="rtol of the scaled error (default 1e-6)")
    v.add_argument("--atol", type=NON_NEGATIVE, default=1e-6,
                   help="atol of the scaled error (default 1e-6)")
    _add_quiet(v)
    v.set_defaults(fn=cmd_validate)
    s = sub.add_parser("scenario", help="show a resolved scenario, list the built-ins, or "
                       "start a scenario file of your own")
    s.add_argument("action", choices=["show", "list", "new"],
                   help="show one, list the built-ins, or write a new TOML file (new FILE "
                        "[--from NAME]) with every key and its meaning")
    s.add_argument("scenario", nargs="?",
                   help="show: built-in name or TOML path; new: the TOML file to write")
    s.add_argument("--from", dest="source", default="paper", metavar="NAME",
                   help="new: the built-in (or TOML path) it starts from (default paper)")
    s.add_argument("--overwrite", action="store_true", help="new: replace an existing file")
    _add_set(s)
    s.add_argument("--check", action="store_true",
                   help="also build the problem (every check) and print its memory estimate "
                        "and the engine's step plan")
    s.set_defaults(fn=cmd_scenario)
    g = sub.add_parser("graph", help="certify a scenario's graph, or draw it")
    g.add_argument("action", choices=["check", "show"], help="certify in full, or draw")
    g.add_argument("scenario", help="built-in scenario name or path to a TOML file")
    _add_set(g)
    g.add_argument("--out", default=None,
                   help="image to write (show only; default graph.png; the suffix names the "
                   "format)")
    g.add_argument("--overwrite", action="store_true",
                   help="replace an existing --out (show only)")
    _add_quiet(g)
    g.set_defaults(fn=cmd_graph)
    i = sub.add_parser("inspect", help="summarise a run file (and verify its checksums)")
    i.add_argument("file", help="run file (HDF5) written by ppc-swarm run/resume/report")
    i.add_argument("--no-verify", action="store_true", help="skip reading every chunk")
    i.set_defaults(fn=cmd_inspect)
    wa = sub.add_parser("watch", help="follow a run file while it is written (SWMR)")
    wa.add_argument("file", help="run file (HDF5) of a live or finished run")
    wa.add_argument("--interval", type=POSITIVE, default=1.0,
                    help="seconds between refreshes (default 1)")
    wa.add_argument("--wait", type=NON_NEGATIVE, default=120.0,
                    help="seconds to wait for a run that has not created its file yet "
                    "(default 120; 0: refuse a missing file at once)")
    wa.set_defaults(fn=cmd_watch)
    vw = sub.add_parser("view", help="look at a run file, live or finished, in a browser "
                        "(the 'view' extra)")
    vw.add_argument("file", help="run file (HDF5) written by ppc-swarm; never written to")
    vw.add_argument("--port", type=_number(int, 0, strict=False), default=0,
                    help="TCP port on 127.0.0.1 (default 0: a free one)")
    vw.add_argument("--open", action="store_true", help="open the system's browser on it")
    vw.set_defaults(fn=cmd_view)
    ex = sub.add_parser("export", help="write a run file for another tool (MDAnalysis)")
    ex.add_argument("file", help="run file (HDF5) written by ppc-swarm")
    ex.add_argument("--to", choices=["h5md3d", "h5md"], default="h5md3d",
                    help="h5md3d: the virtual agents as 3-D H5MD (z = 0, nm) for MDAnalysis "
                    "(default); h5md: the whole run file, re-chunked by --chunks")
    ex.add_argument("--chunks", choices=["agent"], default="agent",
                    help="with --to h5md: chunk the per-agent and per-edge series for "
                    "per-agent reads (all samples of a block of agents per chunk)")
    ex.add_argument("out", help="file to write")
    ex.add_argument("--overwrite", action="store_true", help="replace an existing OUT")
    ex.set_defaults(fn=cmd_export)
    res = sub.add_parser("resume", help="continue a stopped or killed run into its file "
                         "(needs record.checkpoint_every > 0)")
    res.add_argument("file", help="run file (HDF5) written by the taichi backend")
    res.add_argument("--t-end", type=POSITIVE, default=None,
                     help="new horizon (s), at least the file's (default: the file's own)")
    _add_quiet(res)
    res.set_defaults(fn=cmd_resume)
    an = sub.add_parser("animate", help="the formation over time as MP4 or GIF")
    an.add_argument("file", help="run file (HDF5) written by ppc-swarm")
    an.add_argument("--out", required=True, help="swarm.mp4 or swarm.gif")
    an.add_argument("--fps", type=POSITIVE_INT, default=20, help="frames per second (default 20)")
    an.add_argument("--max-frames", type=POSITIVE_INT, default=400,
                    help="at most this many frames, evenly spaced samples (default 400)")
    an.add_argument("--max-agents", type=POSITIVE_INT, default=5000,
                    help="above this many recorded agents, a density image per frame "
                    "(default 5000)")
    an.add_argument("--turn", type=float, default=60.0,
                    help="a formation in space: degrees the 3-D view's camera turns about the "
                    "vertical over the animation, 0: fixed (default 60)")
    an.add_argument("--overwrite", action="store_true", help="replace an existing OUT")
    _add_quiet(an)
    an.set_defaults(fn=cmd_animate)
    pl = sub.add_parser("plot", help="draw the paper's Figures 2-9 from a run file")
    pl.add_argument("file", help="run file (HDF5) written by ppc-swarm run/resume/report")
    pl.add_argument("--out", required=True, help="folder for <figure>.png")
    pl.add_argument("--pdf", action="store_true", help="also write PDF")
    pl.add_argument("--max-lines", type=POSITIVE_INT, default=12,
                    help="above this many recorded agents/edges, draw percentile bands "
                    "(default 12)")
    pl.add_argument("--only", nargs="+", default=None, metavar="FIGURE",
                    help="draw only these figures (names as fig3_edge_errors)")
    pl.set_defaults(fn=cmd_plot)
    rp = sub.add_parser("report", help="reproduce the paper's case: figures, claims, studies")
    _add_scenario_args(rp)
    rp.add_argument("--out", required=True, help="folder for README.md, figures and runs")
    rp.add_argument("--pdf", action="store_true", help="also write PDF figures")
    rp.add_argument("--no-studies", action="store_true",
                    help="only the claims table (skip the readings search, the control period "
                    "and the FTESO/LESO and PPC/gradient studies)")
    _add_quiet(rp)
    rp.set_defaults(fn=cmd_report)
    sw = sub.add_parser("sweep", help="run many scenario variants (locally or on Dask)")
    sw.add_argument("file", nargs="?", help="sweep TOML (scenario, [grid], [set])")
    sw.add_argument("--scenario", help="scenario of an inline sweep (with --grid)")
    sw.add_argument("--grid", action="append", default=[], metavar="SECTION.KEY=[V1, V2]",
                    help="a grid axis (TOML list); repeatable")
    _add_set(sw)
    sw.add_argument("--name", default="sweep", help="file name prefix of an inline sweep")
    sw.add_argument("--out", required=True, help="folder for the variant files and summary")
    sw.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                    help="run on this Dask scheduler instead of locally")
    sw.add_argument("--workers", type=POSITIVE_INT, default=1,
                    help="local variants at a time (default 1)")
    sw.add_argument("--timeout", type=POSITIVE, default=None,
                    help="seconds per variant (default: none)")
    _add_quiet(sw)
    sw.set_defaults(fn=cmd_sweep)
    rb = sub.add_parser("robustness", help="the margins each claim keeps against delays, "
                        "sampling, loss, noise, rounding and saturation")
    _add_scenario_args(rb)
    rb.add_argument("--out", required=True, help="folder for README.md, robustness.json and "
                    "the plots")
    rb.add_argument("--items", nargs="+", default=[], choices=ROBUSTNESS_ITEMS,
                    metavar="ITEM", help="the items to study (default all: "
                    f"{', '.join(repr(i) for i in ROBUSTNESS_ITEMS)})")
    rb.add_argument("--seeds", type=POSITIVE_INT, default=3,
                    help="seeds of the items that draw random numbers (default 3)")
    rb.add_argument("--no-reference", action="store_true",
                    help="skip the reference's confirmation of each binding bracket")
    rb.add_argument("--merge", action="store_true",
                    help="keep the other items of the study already in --out (the same "
                    "scenario, --set keys and seeds) and replace only those of --items")
    rb.add_argument("--workers", type=POSITIVE_INT, default=_cpus(),
                    help="reference runs at a time, each in its own process (default: the "
                    f"CPUs this process may use, here {_cpus()})")
    rb.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                    help="run every run (the engine's seeds of a level, the reference's) on "
                    "this Dask scheduler instead of locally (the 'sweep' extra)")
    _add_quiet(rb)
    rb.set_defaults(fn=cmd_robustness)
    return p


def _show_note(message, category, *_args, **_kwargs) -> None:
    """Print a `Note` as one line; other warnings as Python would."""
    if issubclass(category, Note):
        print(f"ppc-swarm: note: {message}", file=sys.stderr)
    else:
        _python_showwarning(message, category, *_args, **_kwargs)


_python_showwarning = warnings.showwarning


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status (`EXIT_CODES`)."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # a usage error (one line, 2), --help or --version (0)
        return int(exc.code or 0)
    warnings.showwarning = _show_note
    try:
        return int(args.fn(args) or 0)
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except PPCSwarmError as exc:
        print(f"ppc-swarm: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:  # a second Ctrl-C, or one outside a run
        print("ppc-swarm: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # the operating system refused something (a file, the disk)
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        print(f"ppc-swarm: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    finally:
        warnings.showwarning = _python_showwarning
