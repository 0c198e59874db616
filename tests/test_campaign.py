"""The generated fault campaign: property-based cases over the scenario schema, CLI option
combinations and damaged run files, each asserting the invariants a user relies on.

- exit status in {0, 1, 2, 3, 4, 130, 143}; no traceback; no warning text; at most one
  ``ppc-swarm: error`` line, and that line is the whole of what an error prints;
- a refused scenario is refused by name (`ScenarioError` naming a key or option);
- no file that existed before a command changes unless the command was asked to change it.

The list in `scaling.faults` holds the classes we thought of; these cases are drawn by
hypothesis, so they reach the ones we did not. ``PPC_CAMPAIGN=deep`` draws 20 times more
(about 20 minutes on the 2-core development machine); the default is bounded for CI
(measured in results/faults.md).
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import warnings

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from engine import PPCSwarmError, ScenarioError, build_problem, load_scenario
from engine.cli import main
from engine.config.schema import SECTIONS

from .conftest import run_cli

DEEP = os.environ.get("PPC_CAMPAIGN") == "deep"
#: Exit statuses a command may end with (docs: `ppc-swarm --help`).
EXIT = {0, 1, 2, 3, 4, 130, 143}
CAMPAIGN = settings(max_examples=2000 if DEEP else 100, deadline=None, derandomize=not DEEP,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture])

#: Every key of the schema, as ``section.key`` (and the top-level ones).
KEYS = sorted([f"{section}.{name}" for section, cls in SECTIONS.items()
               for name in cls.__dataclass_fields__] + ["name", "description"])

#: Numbers across magnitudes and the edges of float64 and of 64-bit integers.
NUMBERS = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, 1, -1, 2, 3, 4, 2**31, 2**63, 10**6, 10**12]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e-320, 5e-324, 1e-300, 1e-61, 1e-60, 1e60, 1e61, 1e300, 1.7e308,
                     -0.0, 0.5, 1e-3, 0.25, 20.0]),
)
TEXT = st.one_of(st.text(max_size=12), st.sampled_from(["", "a\x00b", "\x1b[31m", "strip",
                                                        "rk4", "auto", "f32", "serial"]))
LEAF = st.one_of(NUMBERS, TEXT, st.booleans())
VALUES = st.one_of(LEAF, st.lists(LEAF, max_size=5),
                   st.lists(st.lists(NUMBERS, min_size=1, max_size=4), max_size=5))


def _check_refusal(exc: PPCSwarmError) -> None:
    text = str(exc)
    assert "\n" not in text, text  # one line
    if isinstance(exc, ScenarioError):
        assert exc.key, text  # refused by name


#: The scenarios the overrides are drawn onto: the paper's case, in the plane and in space
#: (serial arms on an explicit graph), and a family of point masses in space.
BASES = ("paper", "paper3d", "lattice3d_point_mass")


@CAMPAIGN
@example(base="paper", overrides={"comms.period": 922337203685478.0})  # overflowed the ticks
@example(base="paper", overrides={"comms.delay": 922337203685478.0})
@example(base="paper", overrides={"comms.delay": 0.1, "comms.delay_max": 922337203685478.0})
@example(base="paper", overrides={"arms.model": []})  # read before the build's own check
@example(base="lattice3d_point_mass", overrides={"graph.perturbation": -0.0})  # numpy refused
@example(base="paper", overrides={"arms.dq0": [[0], [0, 0]]})  # ragged rows: numpy's error
@given(base=st.sampled_from(BASES),
       overrides=st.dictionaries(st.sampled_from(KEYS), VALUES, min_size=1, max_size=3))
def test_any_override_is_accepted_or_refused_by_name_before_compute(base, overrides):
    """Any values, of any type and magnitude, under any keys, on a scenario in the plane or
    in space: the problem is built, its executor's checks and schedule pass, or one line
    names what is wrong. No other exception and no warning (warnings are errors here)."""
    from engine.executors.schedule import build_schedule
    from engine.executors.taichi.executor import TaichiExecutor

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            with np.errstate(divide="raise", over="raise", invalid="raise"):
                sc = load_scenario(base, dict(overrides))
                if sc.graph.n > 5000:  # a large accepted graph: its build is a benchmark
                    return
                prob = build_problem(sc)
                TaichiExecutor.check(prob)
                build_schedule(prob)
        except PPCSwarmError as exc:
            _check_refusal(exc)


def _cli(argv: list[str], capsys) -> tuple[int, str]:
    """``main(argv)`` in this process: its exit status and stderr, checked against the
    invariants (status, no traceback, no warning text, at most one error line)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code = main(argv)
    err = capsys.readouterr().err
    assert code in EXIT, (argv, code, err)
    assert "Traceback" not in err and "Warning" not in err, (argv, err)
    assert sum(line.startswith("ppc-swarm: error") for line in err.splitlines()) <= 1, err
    return code, err


#: Options of the commands that need no compute, with values across their kinds.
OPTION_VALUES = st.one_of(st.sampled_from(["-1", "0", "1", "0.5", "nan", "inf", "1e400",
                                           "abc", "", "all", "auto", "fig3_edge_errors"]),
                          st.integers(-5, 10**12).map(str))


@CAMPAIGN
@given(data=st.data())
def test_option_combinations_of_every_reading_command(data, small_run, tmp_path_factory,
                                                      capsys, monkeypatch):
    """`inspect`, `export`, `plot`, `animate`, `graph`, `scenario` and `watch` with any
    combination of their options (valid, out of range, conflicting, repeated, unknown):
    the invariants hold and the run file they read is never changed."""
    work = tmp_path_factory.mktemp("cli")
    monkeypatch.chdir(work)  # what a command writes by default (graph.png, …) lands here
    run = str(small_run)
    before = _digest(small_run)
    command = data.draw(st.sampled_from([
        ["inspect", run], ["inspect", run, "--no-verify"], ["export", run, str(work / "x.h5")],
        ["plot", run], ["animate", run], ["graph", "show", "paper"],
        ["graph", "check", "paper"], ["graph", "show", "paper3d"], ["graph", "check", "paper3d"],
        ["scenario", "show", "paper"], ["scenario", "show", "paper3d"], ["watch", run],
    ]))
    options = {
        "export": ["--to", "--chunks", "--overwrite"],
        "plot": ["--out", "--pdf", "--max-lines", "--only"],
        "animate": ["--out", "--fps", "--max-frames", "--max-agents", "--dpi", "--overwrite"],
        "graph": ["--out", "--overwrite", "--set"], "scenario": ["--set"],
        "watch": ["--interval", "--wait"], "inspect": ["--extra"],
    }[command[0]]
    argv = list(command)
    for _ in range(data.draw(st.integers(0, 3))):
        option = data.draw(st.sampled_from([*options, "--bogus"]))
        argv.append(option)
        if option in ("--overwrite", "--pdf", "--no-verify"):
            continue
        value = data.draw(OPTION_VALUES)
        if option == "--out":
            value = str(work / data.draw(st.sampled_from(["o.h5", "o.gif", "o.png", "o.xyz",
                                                          "figs", "figs/", "o.mp4"])))
        elif option == "--set":
            value = data.draw(st.sampled_from(KEYS)) + "=" + value
        argv.append(value)
    if command[0] == "watch" and "--wait" not in argv:
        argv += ["--wait", "0"]
    _cli(argv, capsys)
    assert _digest(small_run) == before, argv


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A finished, checkpointed run of the paper's case (0.2 s), written once."""
    path = tmp_path_factory.mktemp("campaign") / "small.h5"
    run_cli("run", "paper", "--t-end", "0.2", "--sample-dt", "0.01", "--checkpoint-every",
            "0.1", "--out", str(path), "--quiet", check=True)
    return path


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _objects(path) -> tuple[list[str], list[tuple[str, str]]]:
    """Every dataset path and every (object, attribute) of run file ``path``."""
    names: list[str] = []
    attrs: list[tuple[str, str]] = []
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            names.append(name)
            attrs.extend((name, key) for key in obj.attrs)
        f.visititems(visit)
        attrs.extend(("/", key) for key in f.attrs)
    return names, attrs


def _mutate(path, kind: str, pick: int) -> str:
    """Damage ``path`` in place: delete, retype or truncate an object, or delete or retype
    an attribute (the ``pick``-th one, modulo their count). Returns what was done."""
    names, attrs = _objects(path)
    with h5py.File(path, "r+") as f:
        if kind.endswith("attribute"):
            obj, key = attrs[pick % len(attrs)]
            if kind == "delete attribute":
                del f[obj].attrs[key]
            else:
                f[obj].attrs[key] = np.bytes_("?")
            return f"{kind} {obj}@{key}"
        name = names[pick % len(names)]
        if kind == "delete":
            del f[name]
        elif kind == "retype":
            del f[name]
            f[name] = np.bytes_("?")
        elif isinstance(f[name], h5py.Dataset) and f[name].maxshape and \
                f[name].maxshape[0] is None and f[name].shape[0] > 1:
            f[name].resize(f[name].shape[0] // 2, axis=0)  # a series cut short
        return f"{kind} {name}"


@CAMPAIGN
@example(damage=[("retype attribute", 44)], command="inspect")  # a metric as text
@example(damage=[("retype attribute", 5385)], command="inspect")  # the format version
@example(damage=[("retype", 16), ("retype attribute", 126)], command="resume")  # a metric
@example(damage=[("retype", 3), ("retype attribute", 126)], command="resume")  # its group
@example(damage=[("retype attribute", 126)], command="resume")  # taichi's first import warned
@example(damage=[("delete", 0), ("truncate", 0), ("retype attribute", 126)],
         command="resume")  # /checkpoint deleted: the first checkpoint's KeyError
@given(damage=st.lists(st.tuples(st.sampled_from(["delete", "retype", "truncate",
                                                 "delete attribute", "retype attribute"]),
                                 st.integers(0, 10**6)), min_size=1, max_size=3),
       command=st.sampled_from(["inspect", "inspect --no-verify", "export", "plot", "resume",
                                "watch"]))
def test_a_damaged_run_file_gives_one_line_and_stays_as_it_was(damage, command, small_run,
                                                               tmp_path_factory, capsys):
    """Run files with datasets and attributes deleted, retyped or cut short, read by each
    command: the invariants hold; the file changes only when `resume` accepts it."""
    work = tmp_path_factory.mktemp("damaged")
    path = work / "run.h5"
    shutil.copyfile(small_run, path)
    done = [_mutate(path, kind, pick) for kind, pick in damage]
    before = _digest(path)
    argv = [*command.split(), str(path)]
    argv += {"export": [str(work / "x.h5")], "plot": ["--out", str(work / "figs"),
                                                              "--only", "fig3_edge_errors"],
             "watch": ["--wait", "0", "--interval", "0.01"]}.get(command.split()[0], [])
    code, err = _cli(argv, capsys)
    if not (command == "resume" and code == 0):
        assert _digest(path) == before, (done, argv, code, err)
    assert not any(p.name.startswith(".") and "partial" in p.name for p in work.iterdir())


def test_the_magnitude_rule_names_the_key():
    """The rule the schema campaign found: numbers whose squares or reciprocals leave
    float64 are refused by name, and 0 stays allowed where the key allows it."""
    for value in (1e-300, 1e300, -1e-61):
        with pytest.raises(ScenarioError, match=r"controller\.rho_inf"):
            load_scenario("paper", {"controller.rho_inf": value})
    assert load_scenario("paper", {"disturbance.amplitude": 0.0}).disturbance.amplitude == 0.0
    assert math.isclose(load_scenario("paper", {"controller.rho_inf": 1e-60}).controller.rho_inf,
                        1e-60)


@CAMPAIGN
@given(contents=st.one_of(st.binary(max_size=64), st.sampled_from([
    b"[1, 2]", b'{"pid": "x", "started": "y"}', b'{"started": 1e300}', b"null", b'"text"',
    b'{"pid": 1, "host": {"a": 1}, "started": -1e20}'])))
def test_a_lock_file_with_any_contents_is_taken_over_with_one_note(contents, tmp_path_factory):
    """A stale lock file (no process holds it) with anything in it: the writer takes it
    over with one note naming it, whatever the contents, and describes its holder."""
    from engine.errors import Note
    from engine.io.lock import RunLock, busy, lock_path

    path = tmp_path_factory.mktemp("lock") / "run.h5"
    lock_path(path).write_bytes(contents)
    assert "\n" not in str(busy(path, "advice"))
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        lock = RunLock(path).acquire()
        lock.release()
    notes = [w for w in seen if issubclass(w.category, Note)]
    assert len(seen) == len(notes) <= 1
    if contents.strip():
        assert len(notes) == 1 and "stale lock" in str(notes[0].message)


def test_a_metric_stored_as_text_is_refused_by_name(small_run, tmp_path, capsys):
    """The case the campaign found: a metric retyped to text stopped `inspect` with numpy's
    TypeError; the reader now names it in one line."""
    path = tmp_path / "run.h5"
    shutil.copyfile(small_run, path)
    with h5py.File(path, "r+") as f:
        key = sorted(f["parameters/metrics"].attrs)[0]
        f["parameters/metrics"].attrs[key] = np.bytes_("?")
    before = _digest(path)
    for argv in (["inspect", str(path)], ["inspect", "--no-verify", str(path)]):
        code, err = _cli(argv, capsys)
        assert code == 2 and f"/parameters/metrics@{key} is missing or not numbers" in err, err
    assert _digest(path) == before
