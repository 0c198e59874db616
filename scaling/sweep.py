"""Sweep runner: ``python -m scaling.sweep FILE.toml --out DIR [--scheduler tcp://...]``.

The same as ``ppc-swarm sweep`` (see `engine.sweep`): every variant one HDF5 file and one
summary row, locally or on a Dask cluster.
"""

from __future__ import annotations

import sys

from engine.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["sweep", *sys.argv[1:]]))
