"""Per-agent reads before and after ``ppc-swarm export --to h5md --chunks agent``.

    python -m scaling.rechunk [--n 2000] [--t-end 2] [--sample-dt 0.002] [--agents 10]

Runs the sheet at ``--n`` agents (the engine, every series recorded), exports the file
re-chunked by agent, and times reading ``--agents`` agents' whole joint-angle series
from each (h5py, a fresh open each, the OS cache warm from the export), with the export's
own time and peak memory. Writes ``results/scaling/rechunk.md`` and ``rechunk.json``.
"""

from __future__ import annotations

import argparse
import json
import resource
import tempfile
import time
from pathlib import Path

from .common import OUT, machine


def per_agent_read(path: Path, agents: int) -> tuple[float, tuple[int, ...], tuple[int, ...]]:
    """Seconds to read ``agents`` evenly spaced agents' whole joint-angle series, the
    dataset's shape and its chunks."""
    import h5py

    with h5py.File(path, "r") as f:
        ds = f["particles/arms/joint_angle/value"]
        picks = range(0, ds.shape[1], max(1, ds.shape[1] // agents))
        t0 = time.perf_counter()
        for a in list(picks)[:agents]:
            ds[:, a]
        return time.perf_counter() - t0, ds.shape, ds.chunks


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--t-end", type=float, default=2.0)
    ap.add_argument("--sample-dt", type=float, default=0.002)
    ap.add_argument("--agents", type=int, default=10)
    ap.add_argument("--out", type=Path, default=OUT, help="folder for the tables")
    args = ap.parse_args(argv)
    out = args.out
    from engine import build_problem, load_scenario
    from engine.io.export import export_rechunked
    from engine.runner import simulate

    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "sheet.h5", Path(tmp) / "by_agent.h5"
        prob = build_problem(load_scenario("sheet", {
            "graph.n": args.n, "run.t_end": args.t_end, "run.sample_dt": args.sample_dt}))
        simulate(prob, "taichi", out=src)
        rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        t0 = time.perf_counter()
        export_rechunked(src, dst)
        export_s = time.perf_counter() - t0
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        rows = []
        for name, path in (("as written", src), ("re-chunked by agent", dst)):
            seconds, shape, chunks = per_agent_read(path, args.agents)
            rows.append({"file": name, "bytes": path.stat().st_size, "shape": list(shape),
                         "chunks": list(chunks), "read_s": seconds,
                         "per_agent_ms": seconds / args.agents * 1e3})
    out.mkdir(parents=True, exist_ok=True)
    info = {"machine": machine(), "args": vars(args), "export_s": export_s,
            "peak_rss_mib": max(rss0, rss) / 1024, "rows": rows}
    (out / "rechunk.json").write_text(json.dumps(info, indent=1, default=str) + "\n")
    lines = ["# Per-agent reads before and after the re-chunking export", "",
             f"Made by `python -m scaling.rechunk --n {args.n} --t-end {args.t_end:g} "
             f"--sample-dt {args.sample_dt:g} --agents {args.agents}`. Machine: {machine()}.",
             "", f"The sheet at n = {args.n}, every series recorded; the whole joint-angle "
             f"series of {args.agents} agents read with h5py from each file. The export "
             f"(`ppc-swarm export … --to h5md --chunks agent`) took {export_s:.1f} s; the "
             f"process's peak RSS, the run before it included, was "
             f"{max(rss0, rss) / 1024:.0f} MiB (the copy holds at most 256 MiB of one "
             "series).", "",
             "| file | size | dataset | chunks | per agent |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['file']} | {r['bytes'] / 2**20:.0f} MiB | {tuple(r['shape'])} | "
                     f"{tuple(r['chunks'])} | {r['per_agent_ms']:.1f} ms |")
    (out / "rechunk.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
