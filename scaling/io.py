"""HDF5 write throughput of the streaming writer (issue: HDF5 at scale).

    python -m scaling.io [--sizes 100000 1000000] [--frames 12 4]

For each n and compression (none, lzf, gzip-1): writes frames of the sheet scenario (the
closed loop evaluated at its initial state, then shifted a little per frame so that frames
differ) through `H5MDWriter` with every agent and edge recorded, and reports MB/s of raw
frame data, ns per agent-frame, file size and compression ratio. Writes
``results/scaling/io.md``, ``io.json`` and ``io.h5`` (raw rows).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from engine import build_problem, load_scenario
from engine.config import with_overrides
from engine.executors.reference import frame_at
from engine.frames import Frame
from engine.io.writer import H5MDWriter
from engine.metrics import MetricsAccumulator

OUT = Path(__file__).resolve().parent.parent / "results" / "scaling"


def frames_for(prob, count: int) -> list[Frame]:
    """``count`` distinct frames: the initial closed loop, shifted by k·1e-3 per frame."""
    y0 = prob.initial.flat()
    base = frame_at(prob, 0, 0.0, y0)
    out = []
    for k in range(count):
        shift = 1e-3 * k
        fields = {name: getattr(base, name) + shift for name in
                  ("phi", "sigma", "q", "dq", "xhat", "x3", "s", "rho", "u", "tau",
                   "edge_dist", "edge_varpi")}
        out.append(replace(base, step=k, time=k * prob.time.dt, **fields))
    return out


def raw_bytes(prob) -> int:
    """Bytes of one frame's recorded data (agents 24 values, edges 4, float64)."""
    return 8 * (prob.n * 24 + prob.l * 4)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", nargs="+", type=int, default=[100_000, 1_000_000])
    p.add_argument("--frames", nargs="+", type=int, default=[12, 4])
    p.add_argument("--out", type=Path, default=OUT, help="folder for io.md and io.json")
    args = p.parse_args(argv)
    rows = []
    for n, count in zip(args.sizes, args.frames, strict=True):
        base = load_scenario("sheet", {"graph.n": n, "graph.certify_limit": 0})
        for comp in ("none", "lzf", "gzip"):
            sc = with_overrides(base, {"record.compression": comp, "record.gzip_level": 1,
                                      "record.buffer_mb": 64.0})
            prob = build_problem(sc)
            frames = frames_for(prob, count)
            acc = MetricsAccumulator(prob)
            summaries = [acc.add(f) for f in frames]
            with tempfile.TemporaryDirectory(dir=os.environ.get("TMPDIR")) as tmp:
                path = Path(tmp) / "io.h5"
                writer = H5MDWriter(path, prob, "taichi")
                t0 = time.perf_counter()
                for f, s in zip(frames, summaries, strict=True):
                    writer.append(f, s)
                writer.flush()
                wall = time.perf_counter() - t0
                writer.close("complete")
                size = path.stat().st_size
            data = raw_bytes(prob) * count
            rows.append({"n": n, "l": prob.l, "frames": count, "compression": comp,
                         "wall_s": wall, "MB_per_s": data / wall / 1e6,
                         "ns_per_agent_frame": wall / (n * count) * 1e9,
                         "file_MB": size / 1e6, "ratio": data / size})
            print(rows[-1], flush=True)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo")
                if line.startswith("model name")), "unknown CPU")
    lines = [f"# HDF5 write throughput ({cpu}, {len(os.sched_getaffinity(0))} cores, local disk)",
             "", "Made by `python -m scaling.io`: frames of the `sheet` scenario, every agent and "
             "edge recorded, shuffle + Fletcher-32 always, one flush per 64 MiB batch.", "",
             "| n | l | frames | compression | MB/s (raw) | ns / agent-frame | file (MB) | "
             "ratio |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['n']} | {r['l']} | {r['frames']} | {r['compression']} "
                     f"| {r['MB_per_s']:.0f} | {r['ns_per_agent_frame']:.0f} "
                     f"| {r['file_MB']:.1f} | {r['ratio']:.2f} |")
    (out / "io.md").write_text("\n".join(lines) + "\n")
    (out / "io.json").write_text(json.dumps(rows, indent=1))
    from .common import machine, write_rows_h5

    write_rows_h5(out / "io.h5", rows, {"machine": machine()})
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
