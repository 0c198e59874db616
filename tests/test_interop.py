"""Run files in readers no one here wrote: pyh5md, and h5py on an HDF5 1.x library.

Every layout the writer produces (all agents, a decimated subset, summaries only, a
checkpointed run resumed into the same file) and a run in space (dimension 3) are read
by pyh5md through its own element API, and every dataset of each layout is read by h5py
3.14 (HDF5 1.14) in a side environment, which must see the same bytes as this
environment's h5py. The side environment is built once per machine (pip, a few seconds);
without a package index the test is skipped.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np
import pytest

from engine.cli import main
from engine.io.layout import AGENT_SERIES

#: The HDF5 1.x reader: h5py 3.14 wheels bundle HDF5 1.14.6.
OLD_H5PY = "h5py==3.14.0"

LAYOUTS = {
    "all": [],
    "decimated": ["--set", "record.agents=2", "--set", "record.edges=2"],
    "summaries": ["--set", 'record.agents="none"', "--set", 'record.edges="none"'],
    "resumed": ["--checkpoint-every", "0.2"],
}

DIGEST = """
import hashlib, json, sys, h5py
out = {}
with h5py.File(sys.argv[1], "r") as f:
    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            data = obj[()]
            out[name] = hashlib.sha256(data.tobytes() if hasattr(data, "tobytes")
                                       else repr(data).encode()).hexdigest()
    f.visititems(visit)
    out["__hdf5__"] = h5py.version.hdf5_version
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("interop")
    paths = {}
    for name, extra in LAYOUTS.items():
        path = folder / f"{name}.h5"
        t_end = "0.3" if name == "resumed" else "0.5"
        assert main(["run", "paper", "--t-end", t_end, *extra, "--out", str(path)]) == 0
        if name == "resumed":
            assert main(["resume", str(path), "--t-end", "0.5"]) == 0
        paths[name] = path
    return paths


@pytest.mark.parametrize("layout", LAYOUTS)
def test_pyh5md_reads_every_layout(layout, files):
    pyh5md = pytest.importorskip("pyh5md")
    path = files[layout]
    f = pyh5md.File(str(path), "r")
    try:
        with h5py.File(path, "r") as raw:
            seen = 0
            for group in ("virtual", "arms"):
                particles = f.particles_group(group)
                for name in particles:
                    if name in ("box", "id"):
                        continue
                    element = pyh5md.element(particles, name)
                    np.testing.assert_array_equal(
                        element.value[()], raw[f"particles/{group}/{name}/value"][()])
                    np.testing.assert_allclose(element.time[()], np.linspace(0, 0.5, 51),
                                               atol=1e-12)
                    seen += 1
            for name in f["observables/summary"]:
                element = pyh5md.element(f["observables/summary"], name)
                assert element.value.shape[0] == 51
            assert seen == (0 if layout == "summaries" else len(AGENT_SERIES))
            edges = raw["connectivity/edges"][()]
            ids = raw["particles/virtual/id"][()]
            assert np.all(np.isin(edges[edges >= 0], ids))
            if layout == "decimated":
                assert (edges == -1).any() and raw["connectivity/edges"].fillvalue == -1
    finally:
        f.close()


@pytest.fixture(scope="module")
def old_hdf5_python():
    env = Path(tempfile.gettempdir()) / "ppc-swarm-hdf5-1x"
    python = env / "bin" / "python"
    if not python.exists():
        made = subprocess.run([sys.executable, "-m", "venv", str(env)], capture_output=True)
        got = made.returncode == 0 and subprocess.run(
            [str(python), "-m", "pip", "install", "-q", OLD_H5PY], capture_output=True,
            timeout=600).returncode == 0
        if not got:
            pytest.skip(f"cannot build a side environment with {OLD_H5PY} (no package index?)")
    return python


@pytest.mark.parametrize("layout", LAYOUTS)
def test_an_hdf5_1x_reader_reads_every_dataset(layout, files, old_hdf5_python):
    path = files[layout]
    old = json.loads(subprocess.run([str(old_hdf5_python), "-c", DIGEST, str(path)],
                                    capture_output=True, text=True, check=True).stdout)
    assert old.pop("__hdf5__").startswith("1.")
    new = json.loads(subprocess.run([sys.executable, "-c", DIGEST, str(path)],
                                    capture_output=True, text=True, check=True).stdout)
    new.pop("__hdf5__")  # this environment's library
    assert old.keys() == new.keys()
    differ = [k for k in new if old[k] != new[k]]
    assert not differ, differ


def test_mdanalysis_reads_the_h5md3d_export(files, tmp_path):
    mda = pytest.importorskip("MDAnalysis")
    out = tmp_path / "swarm_md.h5"
    assert main(["export", str(files["all"]), "--to", "h5md3d", str(out)]) == 0
    assert main(["export", str(files["all"]), str(out)]) == 2  # never overwritten unasked
    with h5py.File(files["all"], "r") as raw:
        phi = raw["particles/virtual/position/value"][()]
        sigma = raw["particles/virtual/velocity/value"][()]
        times = raw["particles/virtual/position/time"][()]
    u = mda.Universe.empty(phi.shape[1], trajectory=True)
    u.load_new(str(out), format="H5MD")
    assert u.trajectory.n_frames == phi.shape[0]
    ts = u.trajectory[7]
    assert ts.time == pytest.approx(times[7] * 1e12)  # MDAnalysis works in ps
    np.testing.assert_allclose(ts.positions[:, :2], phi[7] * 1e10, rtol=1e-6)  # in Å
    np.testing.assert_array_equal(ts.positions[:, 2], 0.0)
    np.testing.assert_allclose(ts.velocities[:, :2], sigma[7] * 1e-2, rtol=1e-6)  # Å/ps


def test_a_run_in_space_reads_in_pyh5md_and_its_export_in_mdanalysis(tmp_path):
    """paper3d's run file: pyh5md reads its boxes (dimension 3) and every series of three
    coordinates as written; MDAnalysis reads the `h5md3d` export with all three coordinates
    (not padded) in its units, Å and ps."""
    pyh5md = pytest.importorskip("pyh5md")
    mda = pytest.importorskip("MDAnalysis")
    run, out = tmp_path / "space.h5", tmp_path / "space_md.h5"
    assert main(["run", "paper3d", "--t-end", "0.2", "--sample-dt", "0.02", "--out", str(run),
                 "--quiet"]) == 0
    with h5py.File(run, "r") as raw:
        phi = raw["particles/virtual/position/value"][()]
        times = raw["particles/virtual/position/time"][()]
        q = raw["particles/arms/joint_angle/value"][()]
    assert phi.shape == (11, 5, 3) and q.shape == (11, 5, 3)
    f = pyh5md.File(str(run), "r")
    try:
        for group, name, values in (("virtual", "position", phi), ("arms", "joint_angle", q)):
            particles = f.particles_group(group)
            assert particles["box"].attrs["dimension"] == 3
            element = pyh5md.element(particles, name)
            np.testing.assert_array_equal(element.value[()], values)
            np.testing.assert_array_equal(element.time[()], times)
    finally:
        f.close()
    assert main(["export", str(run), "--to", "h5md3d", str(out)]) == 0
    u = mda.Universe.empty(phi.shape[1], trajectory=True)
    u.load_new(str(out), format="H5MD")
    assert u.trajectory.n_frames == phi.shape[0]
    ts = u.trajectory[-1]
    assert ts.time == pytest.approx(times[-1] * 1e12)
    np.testing.assert_allclose(ts.positions, phi[-1] * 1e10, rtol=1e-6)
