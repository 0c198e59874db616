"""The ``ppc-swarm`` command line.

Commands: ``run``, ``validate``, ``scenario show|list``, ``graph check|show``, ``inspect``,
``resume``, ``plot``, ``report``, ``sweep``. Every scenario
argument is a built-in name or a TOML path; ``--set section.key=value`` overrides any key
and the shorthand options (``--t-end``, ``--dt``, …) override ``run.*``. User errors exit
with status 2 and one line; a run stopped by a guard exits with status 3.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .errors import EngineError, ScenarioError

#: Shorthand options and the scenario key each sets.
RUN_OPTIONS: tuple[tuple[str, str, type], ...] = (
    ("--t-end", "run.t_end", float),
    ("--dt", "run.dt", str),
    ("--sample-dt", "run.sample_dt", float),
    ("--backend", "run.backend", str),
    ("--precision", "run.precision", str),
    ("--threads", "run.threads", int),
    ("--seed", "run.seed", int),
    ("--engine-mode", "run.engine_mode", str),
    ("--checkpoint-every", "record.checkpoint_every", float),
)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        print(f"ppc-swarm: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _add_scenario_args(p: argparse.ArgumentParser, run_options: bool = True) -> None:
    p.add_argument("scenario", help="built-in scenario name or path to a TOML file")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override any scenario key (TOML value); repeatable")
    if run_options:
        for flag, key, _tp in RUN_OPTIONS:
            p.add_argument(flag, dest=key.replace(".", "__"), default=None, metavar="VALUE",
                           help=f"sets {key}")


def _overrides(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, str]]:
    """(overrides, key → option name) from --set and the shorthand options."""
    from .scenario import parse_override

    out: dict[str, Any] = {}
    origin: dict[str, str] = {}
    for text in args.set:
        key, value = parse_override(text)
        out[key], origin[key] = value, "--set"
    for flag, key, tp in RUN_OPTIONS:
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
        out[key], origin[key] = value, flag
    return out, origin


def _load(args: argparse.Namespace):
    from .problem import build_problem
    from .scenario import load_scenario

    overrides, origin = _overrides(args)
    try:
        scenario = load_scenario(args.scenario, overrides)
        return build_problem(scenario)
    except ScenarioError as exc:
        flag = origin.get(exc.key)
        if flag and flag != "--set":
            raise ScenarioError(f"{flag} ({exc.key})", exc.value, exc.expected) from None
        raise


def _print_table(rows: list[tuple[str, ...]], header: tuple[str, ...]) -> None:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    line = "  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True))
    print(line)
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)))


def _describe_stats(result) -> str:
    st = result.stats
    if result.backend == "reference":
        return (f"reference {st.method}: {st.steps} steps, {st.nfev} RHS evaluations, "
                f"{st.wall_s:.3f} s integrating")
    return (f"taichi ({st.mode}, {st.precision}, {st.threads} threads): {st.steps} RK4 steps, "
            f"stepping {st.step_s:.3f} s ({st.ns_per_agent_step:.0f} ns/agent-step), "
            f"recording {st.record_s:.3f} s, compile {st.compile_s:.2f} s, "
            f"Taichi init {st.init_s:.2f} s")


def cmd_run(args: argparse.Namespace) -> int:
    """Run one scenario and print its metrics."""
    from .runner import simulate

    prob = _load(args)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    result = simulate(prob, out=args.out)
    return _report(prob, result, args.out)


def cmd_resume(args: argparse.Namespace) -> int:
    """Continue a stopped or killed run into the same file from its last checkpoint."""
    from .output import H5MDWriter
    from .problem import build_problem
    from .reader import RunFileError, open_run
    from .runner import simulate

    with open_run(args.file) as run:
        sc, status, backend = run.scenario, run.status, str(run.attrs.get("backend"))
        n_file, samples, ck = int(run.attrs["n"]), len(run.times), run.checkpoint
    if backend != "taichi":
        raise RunFileError(f"{args.file}: written by the {backend} backend; only taichi runs "
                           "resume bit for bit (rerun it)")
    t_end = sc.run.t_end if args.t_end is None else args.t_end
    if status == "complete" and t_end <= sc.run.t_end:
        print(f"{args.file}: complete ({samples} samples up to t = {sc.run.t_end:g} s); "
              "nothing to resume (give --t-end to extend)")
        return 0
    if status.startswith("failed"):
        raise RunFileError(f"{args.file}: the run {status}; resuming would fail the same way")
    try:
        prob = build_problem(sc.with_overrides({"run.t_end": t_end}))
    except ScenarioError as exc:
        raise ScenarioError(f"--t-end ({exc.key})", exc.value, exc.expected) from None
    if prob.n != n_file:
        raise RunFileError(f"{args.file}: n = {n_file} in the file, {prob.n} rebuilt")
    if ck is not None and ck["step"] not in set(prob.sample_steps.tolist()):
        raise RunFileError(f"{args.file}: checkpoint at step {ck['step']} is not on the sample "
                           f"grid of t_end = {t_end:g}")
    writer, point = H5MDWriter.reopen(args.file, prob, backend)
    print(f"resuming {args.file} from step {point['step']} (t = {point['time']:g} s, "
          f"{point['samples']} samples kept of {samples})")
    result = simulate(prob, backend=backend, resume=(writer, point))
    return _report(prob, result, args.file)


def _report(prob, result, out) -> int:
    sc = prob.scenario
    print(f"scenario {sc.name}: n = {prob.n}, l = {prob.l}, t_end = {sc.run.t_end} s, "
          f"dt = {prob.dt:g} s, {len(prob.sample_steps)} samples, backend {result.backend}")
    print(f"graph: {prob.certificate.summary()}")
    raised = [(int(a), int(j)) for a, j in zip(*prob.rho0_raised.nonzero(), strict=True)]
    if raised:
        print(f"[D9] tracking funnel rho_i0 raised for (agent, joint) {raised}")
    print(_describe_stats(result) + f"; run wall time {result.wall_s:.3f} s")
    print()
    _print_table(result.metrics.table(), ("SPEC 5 claim", "metric", "value"))
    if out:
        print(f"\nwrote {out}")
    if result.failure is not None:
        print(f"\nppc-swarm: run stopped: {result.failure.describe()}", file=sys.stderr)
        return 3
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    """Run both executors and compare them."""
    from dataclasses import replace

    from .runner import simulate
    from .validate import compare

    prob = _load(args)
    results = {}
    for backend in ("reference", "taichi"):
        sc = prob.scenario
        p = replace(prob, scenario=replace(sc, run=replace(sc.run, backend=backend)))
        results[backend] = simulate(p, keep_frames=True)
        print(_describe_stats(results[backend]) + f"; wall {results[backend].wall_s:.3f} s")
    ref, ti = results["reference"], results["taichi"]
    diffs = compare(ref.frames, ti.frames, rtol=args.rtol, atol=args.atol)
    print(f"\nengine vs reference, {prob.scenario.name}: t in [0, {prob.scenario.run.t_end}] s, "
          f"dt = {prob.dt:g} s, scaled error with rtol = {args.rtol:g}, atol = {args.atol:g}")
    rows = [(d.name, f"{d.max_abs:.3e}", f"{d.scaled:.3e}",
             f"<= {args.abs_tol:g}" if d.held else "-",
             "ok" if d.passes(args.abs_tol) else "FAIL") for d in diffs]
    _print_table(rows, ("quantity", "max |diff|", "scaled err", "abs tol", "verdict"))
    print()
    mrows = [(a[0], a[1], a[2], b[2]) for a, b in zip(ref.metrics.table(), ti.metrics.table(),
                                                         strict=True)]
    _print_table(mrows, ("SPEC 5 claim", "metric", "reference", "taichi"))
    ok = all(d.passes(args.abs_tol) for d in diffs) and ref.ok and ti.ok
    for name, r in results.items():
        if r.failure is not None:
            print(f"{name} stopped: {r.failure.describe()}", file=sys.stderr)
    print(f"\nvalidate: {'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


def cmd_scenario(args: argparse.Namespace) -> int:
    """Show a resolved scenario, or list the built-ins."""
    from .scenario import builtin_names, load_scenario

    if args.action == "list":
        for name in builtin_names():
            print(name)
        return 0
    if not args.name:
        raise ScenarioError("scenario show", None, "expected a scenario name or path")
    overrides, _ = _overrides(argparse.Namespace(set=args.set))
    sc = load_scenario(args.name, overrides)
    if args.check:
        from .problem import build_problem

        build_problem(sc)
    print(sc.to_toml(), end="")
    return 0


def cmd_inspect(args: argparse.Namespace) -> int:
    """Summarise a run file."""
    from .reader import open_run

    with open_run(args.file) as run:
        attrs = run.attrs
        times = run.times
        checked = 0 if args.no_verify else run.verify()
        print(f"file      {args.file}")
        print(f"scenario  {attrs.get('scenario_name')}  n = {attrs.get('n')}  l = {attrs.get('l')}")
        print(f"backend   {attrs.get('backend')}  precision = {attrs.get('precision')}  "
              f"seed = {attrs.get('seed')}")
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
            if value.size <= 3:
                shown = np.array2string(value, precision=5)
            else:
                finite = value[np.isfinite(value)]
                worst = f"max {finite.max():.4g}" if finite.size else "all NaN (never settled)"
                shown = f"[{' x '.join(map(str, value.shape))}] {worst}, {finite.size} finite"
            print(f"  {key:24s} {shown}")
    return 0


def cmd_graph(args: argparse.Namespace) -> int:
    """Certify a scenario's graph (always in full), or draw it."""
    import time
    from dataclasses import replace

    from .graphs import certify
    from .problem import build_problem
    from .scenario import load_scenario

    overrides, _ = _overrides(argparse.Namespace(set=args.set))
    sc = load_scenario(args.scenario, overrides)
    t0 = time.perf_counter()
    prob = build_problem(replace(sc, graph=replace(sc.graph, certify_limit=0)))
    build_s = time.perf_counter() - t0
    if args.action == "show":
        from .plots import draw_graph

        draw_graph(prob, args.out)
        print(f"wrote {args.out}")
        return 0
    cert = prob.certificate
    if cert.laman is None:  # built above without the full tests (a family graph)
        cert = certify(prob.target, prob.edges, prob.n, full=True,
                       construction_aspect=cert.construction_aspect)
    rows = [
        ("agents n / edges l", f"{cert.n} / {cert.l} (2n-3 = {2 * cert.n - 3})",
         "ok" if cert.edge_count_ok else "FAIL"),
        ("max degree", str(cert.max_degree), ""),
        ("Laman count (pebble game)",
         f"{cert.laman.free_pebbles} free pebbles, {cert.laman_s:.3f} s",
         "ok" if cert.laman.minimally_rigid else f"FAIL: edge {cert.laman.bad_edge}, "
         f"vertices {list(cert.laman.bad_set)[:12]}"),
    ]
    if cert.construction_aspect is not None:
        rows.append(("Henneberg construction",
                     f"min triangle aspect {cert.construction_aspect:.3g}",
                     "ok" if cert.construction_aspect > 0 else "FAIL"))
    if cert.min_eig_rrt is not None:
        rows.append(("min eig(R R^T) at target",
                     f"{cert.min_eig_rrt:.4e} (|R R^T|_1 = {cert.norm_rrt:.3g}), "
                     f"{cert.eig_s:.3f} s",
                     "ok" if cert.infinitesimally_rigid else "FAIL"))
    rows.append(("Delta in (r_ij, R_ij)",
                 f"min h_lo {prob.h_lo.min():.4g}, min h_hi {prob.h_hi.min():.4g}", "ok"))
    rows.append(("scenario build", f"{build_s:.3f} s", ""))
    print(f"graph of {sc.name} ({sc.graph.family})")
    _print_table(rows, ("test", "value", "verdict"))
    ok = cert.edge_count_ok and cert.laman.minimally_rigid and bool(cert.infinitesimally_rigid)
    return 0 if ok else 1


def cmd_plot(args: argparse.Namespace) -> int:
    """Draw Figures 2–9 of a run file into a folder."""
    from . import figures
    from .reader import open_run

    formats = ("png", "pdf") if args.pdf else ("png",)
    with open_run(args.file) as run:
        status = run.status
        figs = figures.draw(run, max_lines=args.max_lines, only=args.only)
        paths = figures.save(figs, args.out, formats)
    for path in paths:
        print(path)
    if status != "complete":
        print(f"{args.file}: {status}; figures end at the last sample, marked", file=sys.stderr)
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    """Run the paper's case (or a scenario) on both executors and write the report."""
    from .report import write_report

    overrides, _origin = _overrides(args)
    write_report(args.scenario, Path(args.out), overrides, pdf=args.pdf,
                 studies=not args.no_studies)
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run a sweep of scenario variants (locally or on a Dask cluster)."""
    from dataclasses import replace

    from .scenario import parse_override
    from .sweep import load_sweep, run_sweep, spec_from_dict

    if args.file:
        spec = load_sweep(args.file)
    else:
        if not args.scenario:
            raise ScenarioError("sweep", None, "a sweep TOML file or --scenario with --grid")
        data: dict[str, Any] = {"scenario": args.scenario, "name": args.name, "grid": {},
                                "set": {}}
        for text in args.grid:
            key, value = parse_override(text)
            data["grid"][key] = value if isinstance(value, list) else [value]
        spec = spec_from_dict(data)
    extra = dict(parse_override(text) for text in args.set)
    if extra:
        spec = replace(spec, fixed={**spec.fixed, **extra})

    def progress(done: int, total: int, row: dict) -> None:
        print(f"[{done}/{total}] variant {row['variant']}: {row['status']} "
              f"({row.get('process_s', 0):.1f} s)", flush=True)

    rows = run_sweep(spec, args.out, scheduler=args.scheduler, workers=args.workers,
                     timeout=args.timeout, progress=progress)
    bad = [r for r in rows if not str(r["status"]).startswith(("complete", "failed"))]
    print(f"{len(rows)} variants -> {Path(args.out) / 'summary.md'}")
    return 1 if bad else 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ppc-swarm``."""
    from . import __version__

    p = _Parser(prog="ppc-swarm", description=__doc__.split("\n\n")[0])
    p.add_argument("--version", action="version", version=f"ppc-swarm {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run a scenario and print its metrics")
    _add_scenario_args(r)
    r.add_argument("--out", default=None, help="HDF5 file to write (H5MD layout)")
    r.set_defaults(fn=cmd_run)
    v = sub.add_parser("validate", help="run both executors and compare them")
    _add_scenario_args(v)
    v.add_argument("--abs-tol", type=float, default=1e-6,
                   help="max |diff| allowed on phi, q, xhat, edge lengths")
    v.add_argument("--rtol", type=float, default=1e-6, help="rtol of the scaled error")
    v.add_argument("--atol", type=float, default=1e-6, help="atol of the scaled error")
    v.set_defaults(fn=cmd_validate)
    s = sub.add_parser("scenario", help="show a resolved scenario or list built-ins")
    s.add_argument("action", choices=["show", "list"])
    s.add_argument("name", nargs="?")
    s.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    s.add_argument("--check", action="store_true", help="also build the problem (all checks)")
    s.set_defaults(fn=cmd_scenario)
    g = sub.add_parser("graph", help="certify a scenario's graph, or draw it")
    g.add_argument("action", choices=["check", "show"])
    g.add_argument("scenario")
    g.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    g.add_argument("--out", default="graph.png", help="PNG to write (show)")
    g.set_defaults(fn=cmd_graph)
    i = sub.add_parser("inspect", help="summarise a run file (and verify its checksums)")
    i.add_argument("file")
    i.add_argument("--no-verify", action="store_true", help="skip reading every chunk")
    res = sub.add_parser("resume", help="continue a stopped or killed run into its file")
    res.add_argument("file")
    res.add_argument("--t-end", type=float, default=None, help="new horizon (s)")
    res.set_defaults(fn=cmd_resume)
    i.set_defaults(fn=cmd_inspect)
    pl = sub.add_parser("plot", help="draw the paper's Figures 2-9 from a run file")
    pl.add_argument("file")
    pl.add_argument("--out", required=True, help="folder for <figure>.png")
    pl.add_argument("--pdf", action="store_true", help="also write PDF")
    pl.add_argument("--max-lines", type=int, default=12,
                    help="above this many recorded agents/edges, draw percentile bands")
    pl.add_argument("--only", nargs="+", default=None, metavar="FIGURE",
                    help="draw only these figures (names as fig3_edge_errors)")
    pl.set_defaults(fn=cmd_plot)
    rp = sub.add_parser("report", help="reproduce the paper's case: figures, claims, studies")
    _add_scenario_args(rp)
    rp.add_argument("--out", required=True, help="folder for README.md, figures and runs")
    rp.add_argument("--pdf", action="store_true", help="also write PDF figures")
    rp.add_argument("--no-studies", action="store_true",
                    help="only the claims table (skip FTESO/LESO and PPC/gradient studies)")
    rp.set_defaults(fn=cmd_report)
    sw = sub.add_parser("sweep", help="run many scenario variants (locally or on Dask)")
    sw.add_argument("file", nargs="?", help="sweep TOML (scenario, [grid], [set])")
    sw.add_argument("--scenario", help="scenario of an inline sweep (with --grid)")
    sw.add_argument("--grid", action="append", default=[], metavar="SECTION.KEY=[V1, V2]",
                    help="a grid axis (TOML list); repeatable")
    sw.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="override for every variant; repeatable")
    sw.add_argument("--name", default="sweep", help="file name prefix of an inline sweep")
    sw.add_argument("--out", required=True, help="folder for the variant files and summary")
    sw.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                    help="run on this Dask scheduler instead of locally")
    sw.add_argument("--workers", type=int, default=1, help="local variants at a time")
    sw.add_argument("--timeout", type=float, default=None, help="seconds per variant")
    sw.set_defaults(fn=cmd_sweep)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.fn(args) or 0)
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except ScenarioError as exc:
        print(f"ppc-swarm: error: {exc}", file=sys.stderr)
        return 2
    except EngineError as exc:
        print(f"ppc-swarm: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:
        from .reader import RunFileError

        if isinstance(exc, RunFileError):
            print(f"ppc-swarm: error: {exc}", file=sys.stderr)
            return 2
        raise
