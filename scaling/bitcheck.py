"""Bit-for-bit check of a refactor: dump the frames of a fixed set of runs, then compare
two dumps (say, of the landed tree and of a working tree) array by array.

    (cd /path/to/landed && python -m scaling.bitcheck dump /tmp/before.npz)
    python -m scaling.bitcheck dump /tmp/after.npz
    python -m scaling.bitcheck compare /tmp/before.npz /tmp/after.npz

The runs cover every integrator path of the engine and the reference: the paper's default
cascade over 20 s, the whole-loop RK4, ARS(4,4,3), the shared step, a digital controller,
the model feedforward with a nominal θ̂ and a step disturbance, parallel mode, the strip at
n = 300, and the reference. Bits are compared on one machine; across processors they may
differ in the last place.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

#: name → (scenario, overrides)
CASES: dict[str, tuple[str, dict]] = {
    "paper": ("paper", {}),
    "paper_rk4": ("paper", {"run.integrator": "rk4", "run.t_end": 5.0}),
    "paper_ars": ("paper", {"run.arm_scheme": "ars443", "run.t_end": 5.0}),
    "paper_shared": ("paper", {"run.generator_step": "shared", "run.t_end": 5.0}),
    "paper_digital": ("paper", {"controller.sample_period": 0.002, "run.t_end": 5.0}),
    "paper_ff": ("paper", {"controller.feedforward": "model", "run.t_end": 5.0,
                           "arms.nominal": [[0.7, 1.2, 0.1, 0.7, 0.3]],
                           "disturbance.model": "step"}),
    "paper_gradient": ("paper", {"generator.law": "gradient", "run.t_end": 5.0,
                                 "generator.velocity_mode": "broadcast"}),
    "paper_par": ("paper", {"run.engine_mode": "parallel", "run.t_end": 2.0}),
    "strip": ("strip", {"graph.n": 300, "run.t_end": 2.0,
                        "generator.velocity_mode": "broadcast"}),
    "ref": ("paper", {"run.backend": "reference", "run.t_end": 2.0}),
}
FIELDS = ("phi", "q", "dq", "xhat", "s", "u", "tau", "sigma", "x3", "rho", "edge_varpi")


def dump(path: str) -> None:
    from engine import build_problem, load_scenario
    from engine.executors import executor_class

    out = {}
    for key, (name, overrides) in CASES.items():
        prob = build_problem(load_scenario(name, overrides))
        frames = list(executor_class(prob.run.backend)(prob).frames())
        for f in FIELDS:
            out[f"{key}/{f}"] = np.stack([getattr(fr, f) for fr in frames])
        print(f"{key}: {len(frames)} frames", flush=True)
    np.savez(path, **out)


def compare(a_path: str, b_path: str) -> int:
    a, b = np.load(a_path), np.load(b_path)
    bad = 0
    for k in a.files:
        x = a[k]
        y = b[k] if k in b.files else None
        if y is None or x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
            bad += 1
            diff = np.nanmax(np.abs(x - y)) if y is not None and x.shape == y.shape else "shape"
            print(f"differs: {k} ({diff})")
    print(f"compared {len(a.files)} arrays: {bad} differ")
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("dump").add_argument("out")
    c = sub.add_parser("compare")
    c.add_argument("before")
    c.add_argument("after")
    args = p.parse_args(argv)
    if args.cmd == "dump":
        dump(args.out)
        return 0
    return compare(args.before, args.after)


if __name__ == "__main__":
    sys.exit(main())
