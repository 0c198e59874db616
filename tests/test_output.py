"""HDF5 output: the H5MD layout of the foundation issue, scenario round trip, status."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from engine import open_run
from engine.cli import main
from engine.io.reader import RunFileError
from engine.runner import simulate

from .conftest import paper_problem, run_cli

PER_AGENT = {
    "particles/virtual/position": (4, 2), "particles/virtual/velocity": (4, 2),
    "particles/arms/joint_angle": (4, 2), "particles/arms/joint_rate": (4, 2),
    "particles/arms/torque": (4, 2), "particles/arms/observer": (4, 3, 2),
    "particles/arms/surface": (4, 2), "particles/arms/funnel": (4, 2),
    "particles/arms/control": (4, 2), "particles/arms/disturbance": (4, 2),
    "observables/edges/distance": (5,), "observables/edges/squared_error": (5,),
    "observables/edges/lower_bound": (5,), "observables/edges/upper_bound": (5,),
    "observables/generator_funnel": (),
}


@pytest.fixture(scope="module")
def paper_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("out") / "paper.h5"
    prob = paper_problem(t_end=1.0, sample_dt=0.05)
    result = simulate(prob, backend="taichi", out=path, keep_frames=True)
    return path, prob, result


@pytest.mark.parametrize("plant, units", [
    ({"arms.model": "point_mass", "arms.theta": [[1.0]]},
     {"joint_angle": b"m", "joint_rate": b"m s-1", "torque": b"N", "control": b"m s-2",
      "observer": b"m, m s-1, m s-2"}),
    ({"arms.model": ["point_mass", "two_link"], "arms.theta": []}, {}),  # none is true of all
])
def test_arm_series_carry_the_plants_units(tmp_path, plant, units):
    path = tmp_path / "plant.h5"
    simulate(paper_problem(plant, t_end=0.02, sample_dt=0.01), backend="reference", out=path)
    with h5py.File(path, "r") as f:
        for name in ("joint_angle", "joint_rate", "torque", "control", "observer"):
            assert f[f"particles/arms/{name}/value"].attrs.get("unit") == units.get(name), name
        assert f["particles/virtual/position/value"].attrs["unit"] == b"m"
        tracking = f["observables/summary/tracking_error_max/value"].attrs.get("unit")
        assert tracking == units.get("joint_angle")


def test_h5md_layout(paper_file):
    path, prob, _ = paper_file
    with h5py.File(path, "r") as f:
        assert list(f["h5md"].attrs["version"]) == [1, 1]
        # H5MD 1.1: fixed-length strings in a scalar dataspace
        for group, key in (("creator", "name"), ("creator", "version"), ("author", "name")):
            attr = f[f"h5md/{group}"].attrs.get_id(key)
            assert attr.shape == () and not attr.get_type().is_variable_str(), (group, key)
        assert f["h5md/creator"].attrs["name"] == b"ppc-swarm"
        assert f["h5md/modules/units"].attrs["system"] == b"SI"
        assert f["particles/virtual/position/value"].attrs["unit"] == b"m"
        assert f["particles/arms/joint_angle/value"].attrs["unit"] == b"rad"
        assert f["particles/arms/torque/time"].attrs["unit"] == b"s"
        ref = f["connectivity/edges"].attrs["particles_group"]
        assert isinstance(ref, h5py.Reference) and f[ref].name == "/particles/virtual"
        for group in ("particles/virtual", "particles/arms"):
            assert f[f"{group}/box"].attrs["dimension"] == 2
        for element, item in PER_AGENT.items():
            grp = f[element]
            assert grp["value"].shape == (21, *item), element
            assert grp["step"].shape == grp["time"].shape == (21,)
            assert np.all(np.diff(grp["step"][()]) > 0)
            assert grp["value"].chunks is not None and grp["value"].fletcher32
        np.testing.assert_allclose(f["particles/arms/joint_angle/time"][()],
                                   np.linspace(0, 1, 21), atol=1e-12)
        assert f["particles/arms/joint_angle/step"][-1] == 10000
        np.testing.assert_array_equal(f["connectivity/edges"][()],
                                      [[0, 1], [0, 2], [0, 3], [1, 2], [2, 3]])
        np.testing.assert_array_equal(f["connectivity/distances"][()], prob.edges.delta)
        par = f["parameters"]
        assert par.attrs["status"] == "complete" and par.attrs["backend"] == "taichi"
        assert par.attrs["seed"] == 0 and "version_taichi" in par.attrs
        assert "generator_margin" in par["metrics"].attrs


def test_recorded_values_are_the_frames(paper_file):
    path, prob, result = paper_file
    with open_run(path) as run:
        q = run.position("arms")[()]
        np.testing.assert_array_equal(q, np.stack([f.q for f in result.frames]))
        xhat = run.value("particles/arms/observer")[5:8, 2]
        np.testing.assert_array_equal(xhat, np.stack([f.xhat[2] for f in result.frames[5:8]]))
        lo = run.value("observables/edges/lower_bound")[()]
        np.testing.assert_allclose(lo[0], -prob.edges.h_lo)  # rho_ij(0) = 1


def test_every_series_round_trips_through_open_run(paper_file):
    path, prob, result = paper_file
    frames = result.frames
    expect = {
        "particles/virtual/position": "phi", "particles/virtual/velocity": "sigma",
        "particles/arms/joint_angle": "q", "particles/arms/joint_rate": "dq",
        "particles/arms/torque": "tau", "particles/arms/observer": "xhat",
        "particles/arms/surface": "s", "particles/arms/funnel": "rho",
        "particles/arms/control": "u", "particles/arms/disturbance": "x3",
        "observables/edges/distance": "edge_dist",
        "observables/edges/squared_error": "edge_varpi",
        "observables/generator_funnel": "rho_gen",
    }
    with open_run(path) as run:
        elements = run.elements()
        assert len(elements) == 21 and set(expect) <= set(elements)
        for element, attr in expect.items():
            np.testing.assert_array_equal(run.value(element)[()],
                                          np.stack([getattr(f, attr) for f in frames]),
                                          err_msg=element)
        np.testing.assert_allclose(run.value("observables/edges/upper_bound")[()],
                                   np.stack([prob.edges.h_hi * f.rho_gen for f in frames]))
        assert np.array_equal(run.steps, [f.step for f in frames])
        margin = run.value("observables/summary/tracking_margin_min")[()]
        np.testing.assert_allclose(margin.min(), result.metrics.tracking_margin)
        assert run.checkpoint is None and np.array_equal(run.agent_ids, np.arange(4))


def test_to_xarray(paper_file):
    pytest.importorskip("xarray")
    path, _, _ = paper_file
    with open_run(path) as run:
        ds = run.to_xarray()
        assert ds["arms_observer"].dims == ("time", "agent", "state", "axis")
        assert ds.sizes["time"] == 21
        eager = run.to_xarray(lazy=False)
        angle = ds["arms_joint_angle"]
        assert angle.chunks is not None  # dask-backed: nothing read yet
        np.testing.assert_array_equal(angle.isel(agent=slice(0, 2)).mean("time").values,
                                      eager["arms_joint_angle"].isel(agent=slice(0, 2))
                                      .mean("time").values)


def test_scenario_round_trips_through_the_file(paper_file):
    path, prob, _ = paper_file
    with open_run(path) as run:
        assert run.scenario == prob.scenario
        assert run.status == "complete"
        assert run.metrics["tracking_margin"] > 0


def test_a_failed_run_leaves_a_readable_file_with_the_reason(tmp_path):
    path = tmp_path / "fail.h5"
    result = simulate(paper_problem({"controller.k": 0.01}, t_end=1.0), backend="taichi",
                      out=path)
    assert result.failure is not None
    with open_run(path) as run:
        assert run.status.startswith("failed: tracking funnel at agent 3, joint 0")
        assert len(run.times) == result.metrics.samples
        assert run.times[-1] < result.failure.time


def test_bad_files_give_one_line_errors(tmp_path, capsys):
    text = tmp_path / "notes.txt"
    text.write_text("not hdf5")
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    for path, fragment in ((text, "not an HDF5 file"), (other, "not a ppc-swarm run file")):
        with pytest.raises(RunFileError, match=fragment):
            open_run(path)
        assert main(["inspect", str(path)]) == 2
        assert fragment in capsys.readouterr().err


def test_inspect_prints_the_summary(paper_file, capsys):
    path, _, _ = paper_file
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "status    complete" in out and "samples   21" in out
    # the paper's links are exact: no own view was measured, and that is what it says
    view = next(line for line in out.splitlines() if line.split()[:1] == ["view_margin"])
    assert view.split()[1:] == ["none", "measured"] and " inf" not in out


def test_an_existing_run_file_is_never_overwritten_unasked(tmp_path):
    path = tmp_path / "keep.h5"
    simulate(paper_problem(t_end=0.02, sample_dt=0.01), backend="taichi", out=path)
    before = path.read_bytes()
    proc = run_cli("run", "paper", "--t-end", "0.02", "--sample-dt", "0.01", "--out", str(path))
    assert proc.returncode == 2 and "exists" in proc.stderr and "--overwrite" in proc.stderr
    assert "Traceback" not in proc.stderr and path.read_bytes() == before
    run_cli("run", "paper", "--t-end", "0.04", "--sample-dt", "0.01", "--out", str(path),
            "--overwrite", check=True)
    with open_run(path) as run:
        assert run.status == "complete" and len(run.times) == 5


def test_a_version_1_file_answers_to_the_current_names(paper_file, tmp_path):
    import shutil

    path, _, result = paper_file
    old = tmp_path / "v1.h5"
    shutil.copy(path, old)
    with h5py.File(old, "r+") as f:  # the names and version of format 1
        f.move("particles/arms/joint_angle", "particles/arms/position")
        f.move("particles/arms/joint_rate", "particles/arms/velocity")
        f["parameters"].attrs["format_version"] = 1
    with open_run(old) as run:
        assert "particles/arms/joint_angle" in run.elements()
        np.testing.assert_array_equal(run.position("arms")[()],
                                      np.stack([f.q for f in result.frames]))
        np.testing.assert_array_equal(run.select("particles/arms/joint_rate", agents=[2]),
                                      np.stack([f.dq[[2]] for f in result.frames]))
