"""Fault campaign: what a hostile but realistic user does, and what ppc-swarm answers.

    python -m scaling.faults [--out results/faults.md] [--only NAME ...]

Every class is one command (or a few, for processes and disks) against fresh files in a
scratch folder, run as a separate ``python -m engine`` process. Each has the exit code
and a fragment of the one-line message it must give. The campaign also checks that no
output holds a Python traceback and that no file was lost: an input file refused is
byte-identical afterwards, and an interrupted, killed or disk-full run resumes to the
uninterrupted run's bytes. Prints one row per class and writes the table as Markdown.

The in-process classes are also `tests/test_faults.py`'s cases; the process, signal and
disk classes are tested there one by one.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

#: The small run every file fixture is made from (the paper case, 0.5 s, checkpoints).
SMALL = ["paper", "--t-end", "0.5", "--sample-dt", "0.01", "--checkpoint-every", "0.1"]
#: A run long enough to be caught alive (about 10 s of stepping on 2 cores).
LONG = ["strip", "--set", "graph.n=4000", "--t-end", "6", "--checkpoint-every", "0.5"]


@dataclass(frozen=True)
class Case:
    """One fault class: ``argv`` (or a function of the scratch folder giving it), the exit
    code and a fragment of the message expected on stderr."""

    name: str
    argv: list[str] | Callable[[Path], list[str]]
    code: int
    fragment: str
    unchanged: str | None = None  #: a fixture file that must be byte-identical after

    def args(self, work: Path) -> list[str]:
        """The command's arguments in ``work``."""
        return self.argv(work) if callable(self.argv) else list(self.argv)


def _w(name: str) -> Callable[[Path], str]:
    return lambda work: str(work / name)


def case(name: str, code: int, fragment: str, *argv: str | Callable[[Path], str],
         unchanged: str | None = None) -> Case:
    """A `Case` whose arguments may name fixtures (callables of the scratch folder)."""
    return Case(name, lambda work: [a(work) if callable(a) else a for a in argv], code,
                fragment, unchanged)


# ---------------------------------------------------------------------- fixtures

def make_fixtures(work: Path, run: Callable[[list[str]], int]) -> None:
    """The files the cases use, in ``work``; ``run(argv)`` runs ``ppc-swarm``."""
    work.mkdir(parents=True, exist_ok=True)
    assert run(["run", *SMALL, "--out", str(work / "good.h5")]) == 0
    assert run(["run", "paper", "--t-end", "0.5", "--set", "controller.k=0.01",
                "--out", str(work / "failed.h5")]) == 3
    assert run(["run", "paper", "--t-end", "0.2", "--backend", "reference",
                "--out", str(work / "reference.h5")]) == 0
    shutil.copy(work / "good.h5", work / "corrupt.h5")
    corrupt_chunk(work / "corrupt.h5")
    shutil.copy(work / "good.h5", work / "text_metric.h5")
    with h5py.File(work / "text_metric.h5", "r+") as f:  # the active checkpoint's metric
        slot = f["checkpoint"][str(int(f["checkpoint/active"][()]))]["metrics"]
        del slot["generator_margin"]
        slot["generator_margin"] = np.bytes_("?")
    data = (work / "good.h5").read_bytes()
    (work / "truncated.h5").write_bytes(data[: len(data) // 2])
    with h5py.File(work / "other.h5", "w") as f:
        f["x"] = np.arange(3)
    (work / "base.toml").write_text(_scenario_text("paper"), encoding="utf-8")
    (work / "empty.toml").write_text("", encoding="utf-8")
    (work / "binary.toml").write_bytes(bytes(range(256)))
    (work / "latin1.toml").write_bytes('name = "café"\n'.encode("latin-1"))
    (work / "broken.toml").write_text("[graph\nn = 4\n", encoding="utf-8")
    (work / "folder.toml").mkdir(exist_ok=True)
    (work / "notes.txt").write_text("my notes\n", encoding="utf-8")
    (work / "mine.gif").write_bytes(b"GIF89a a picture of someone's\n")
    (work / "figs").mkdir(exist_ok=True)


def _scenario_text(name: str) -> str:
    from importlib import resources

    return (resources.files("engine.config") / "scenarios" / f"{name}.toml").read_text("utf-8")


def corrupt_chunk(path: Path, element: str = "particles/arms/joint_angle/value") -> None:
    """Flip bytes in the first chunk of ``element`` (its Fletcher-32 then fails)."""
    with h5py.File(path, "r") as f:
        info = f[element].id.get_chunk_info(0)
    with open(path, "r+b") as fh:
        fh.seek(info.byte_offset + info.size // 2)
        raw = fh.read(8)
        fh.seek(info.byte_offset + info.size // 2)
        fh.write(bytes(b ^ 0xFF for b in raw))


# ---------------------------------------------------------------------- the classes

TRIANGLE = ["--set", "graph.n=3", "--set", "graph.edges=[[0, 1], [1, 2], [0, 2]]",
            "--set", "graph.target=[]", "--set", "graph.initial=[[0, 0], [1, 0], [0.5, 0.8]]",
            "--set", "arms.q0=[[0, 0], [0, 0], [0, 0]]", "--set", "arms.dq0=[]"]

CASES: tuple[Case, ...] = (
    # scenario keys and values
    case("unknown key", 2, "unknown key", "run", "paper", "--set", "run.nonsense=1"),
    case("unknown section", 2, "section one of", "run", "paper", "--set", "bogus.key=1"),
    case("wrong type", 2, "finite number", "run", "paper", "--set", 'generator.gain="high"'),
    case("negative gain", 2, "must be > 0", "run", "paper", "--set", "generator.gain=-0.2"),
    case("infinite gain", 2, "finite number", "run", "paper", "--set", "controller.k=inf"),
    case("wrong shape", 2, "shape [4, 2]", "run", "paper", "--set", "arms.q0=[[0.3, 1.4]]"),
    case("rows of different lengths", 2, "got rows of lengths 1, 2", "run", "paper", "--set",
         "arms.dq0=[[0], [0, 0]]"),
    case("distance outside (r, R)", 2, "(r_ij, R_ij)", "run", "paper", "--set",
         "graph.distances=[1.0, 1.414, 1.0, 1.0, 6.0]"),
    case("funnel violated at t = 0", 2, "tracking funnel violated at t = 0", "run", "paper",
         "--set", 'controller.rho0_rule="fixed"'),
    case("override without =", 2, "section.key=value", "run", "paper", "--set", "run.t_end"),
    case("comm radius below safety radius", 2, "must exceed generator.safety_radius", "run",
         "paper", "--set", "generator.comm_radius=0.1"),
    case("distances no framework realises", 2, "triangle inequality", "run", "paper",
         *TRIANGLE, "--set", "graph.distances=[1.0, 1.0, 3.0]"),
    case("distances the target does not realise", 2, "must realise the distances", "run",
         "paper", "--set", "graph.distances=[1.0, 1.414, 1.0, 1.0, 1.7]"),
    case("non-Laman graph", 2, "Laman", "run", "paper", "--set", "graph.n=5", "--set",
         "graph.edges=[[0, 1], [0, 2], [1, 2], [0, 3], [1, 3], [2, 3], [3, 4]]", "--set",
         "graph.distances=[]", "--set",
         "graph.target=[[0, 0], [1, 0], [0.5, 0.8], [0.5, 0.3], [2, 2]]", "--set",
         "graph.initial=[[0, 0], [1, 0], [0.5, 0.8], [0.5, 0.3], [2, 2]]", "--set",
         "arms.q0=[[0, 0], [0, 0], [0, 0], [0, 0], [0, 0]]", "--set", "arms.dq0=[]"),
    case("checkpoints on the reference", 2, "checkpoints need", "run", "paper", "--backend",
         "reference", "--checkpoint-every", "1"),
    case("control period off the time grid", 2, "whole multiple of run.dt", "run", "paper",
         "--set", "controller.sample_period=0.00015"),
    case("negative control period", 2, "must be >= 0", "run", "paper", "--set",
         "controller.sample_period=-0.001"),
    case("control period with the IMEX arms", 2, "arm_scheme", "run", "paper", "--set",
         "controller.sample_period=0.001", "--set", 'run.arm_scheme="ars443"'),
    case("zero observer scale", 2, "must be > 0", "run", "paper", "--set",
         "observer.scale=0"),
    # an imperfect world (docs/model.md §9)
    case("negative sensor noise", 2, "sensing.noise", "run", "paper", "--set",
         "sensing.noise=-0.001"),
    case("sensor period off the time grid", 2, "whole multiple of run.dt", "run", "paper",
         "--set", "sensing.period=0.00015"),
    case("zero torque limit", 2, "actuation.tau_max", "run", "paper", "--set",
         "actuation.tau_max=0"),
    case("saturation with the IMEX arms", 2, "arm_scheme", "run", "paper", "--set",
         "actuation.tau_max=5", "--set", 'run.arm_scheme="ars443"'),
    case("a loss without sampled links", 2, "needs sampled links", "run", "paper", "--set",
         "comms.delay=0.01", "--set", "comms.loss=0.1"),
    case("send phases without sampled links", 2, "comms.phase = true: needs sampled links",
         "run", "paper", "--set", "comms.phase=true"),
    case("a continuous delay under two ticks", 2, "at least every half", "run", "paper",
         "--set", "comms.delay=0.0001"),
    case("a continuous history too large for memory", 2, "entries per agent", "run", "strip",
         "--set", "graph.n=2000", "--set", "comms.delay=3600"),
    case("a loss of one", 2, "comms.loss", "run", "paper", "--set", "comms.period=0.01",
         "--set", "comms.loss=1"),
    case("a delay off the time grid", 2, "whole multiple of run.dt", "run", "paper", "--set",
         "comms.period=0.01", "--set", "comms.delay=0.00025"),
    case("bursts too short for the loss", 2, "comms.burst", "run", "paper", "--set",
         "comms.period=0.01", "--set", "comms.loss=0.8", "--set", "comms.burst=1"),
    case("per-edge delays of the wrong length", 2, "one per edge", "run", "paper", "--set",
         "comms.period=0.01", "--set", "comms.delay=[0.01, 0.02]"),
    case("robustness of an unknown item", 2, "invalid choice", "robustness", "paper",
         "--out", _w("rob"), "--items", "telepathy"),
    case("robustness with an item its keys cannot run", 2, "(the item 'saturation' at 1000)",
         "robustness", "paper", "--out", _w("rob"), "--set", 'run.arm_scheme="ars443"'),
    case("robustness merged into no study", 2, "no study to merge into", "robustness",
         "paper", "--out", _w("rob"), "--items", "noise", "--merge"),
    case("generator substeps not dividing a fixed count", 2, "must divide the 100", "run",
         "paper", "--set", 'run.step_policy="fixed"', "--set", "run.generator_substeps=3"),
    case("generator substeps past Module I's bound", 2, "above its stability bound", "run",
         "paper", "--set", 'run.step_policy="fixed"', "--set", "run.generator_substeps=25"),
    case("generator substeps above the table", 2, "and <= 32", "run", "paper", "--set",
         "run.generator_substeps=33"),
    case("unknown generator step", 2, "one of", "run", "paper", "--set",
         'run.generator_step="none"'),
    case("generator dt_max beyond 32 bits", 2, "run.generator_dt_max", "run", "paper",
         "--set", "run.generator_dt_max=1e-50"),
    case("a tolerance with a fixed step", 2, "needs run.step_policy", "run", "paper", "--set",
         'run.step_policy="fixed"', "--set", "run.engine_rtol=1e-6"),
    case("a tolerance above its range", 2, "run.engine_rtol", "run", "paper", "--set",
         "run.engine_rtol=0.5"),
    case("a tolerance beyond 32 bits", 2, "run.engine_rtol", "run", "paper", "--t-end",
         "200000", "--sample-dt", "1", "--set", "run.engine_rtol=1e-10"),
    # plants (arms.model, its parameter rows, docs/model.md §8)
    case("unknown plant", 2, "expected one of 'two_link'", "run", "paper",
         "--set", 'arms.model="scara"'),
    case("plant rows of the wrong width", 2, "arms.theta", "run", "paper", "--set",
         'arms.model="serial"'),
    case("serial chain with m != d", 2, "needs m = d = 2", "run", "paper", "--set",
         'arms.model="serial"', "--set", "arms.theta=[[" + ", ".join(
             ["0, 0, 1, 0, 0, 0, 1, 0.5, 0, 0, 0.01, 0.01, 0.01, 0, 0, 0"] * 3) + "]]"),
    case("serial link of negative mass", 2, "mass", "run", "paper", "--set",
         'arms.model="serial"', "--set", "arms.theta=[[" + ", ".join(
             ["0, 0, 1, 0, 0, 0, -1, 0.5, 0, 0, 0.01, 0.01, 0.01, 0, 0, 0"] * 2) + "]]"),
    case("gravity direction on a two-link arm", 2, "applies to arms.model = 'serial' only",
         "run", "paper", "--set", "arms.gravity_direction=[0, 0, -1]"),
    case("point mass of zero mass", 2, "arms.theta", "run", "paper_point_mass", "--set",
         "arms.theta=[[0.0]]"),
    # agent groups of different plants (a list in arms.model, docs/model.md §8.3)
    case("plant groups with another number of sets", 2, "one parameter set per group", "run",
         "paper", "--set", 'arms.model=["two_link", "point_mass"]'),
    case("a plant group out of range", 2, "expected group indices in 0..1", "run", "paper",
         "--set", 'arms.model=["two_link", "point_mass"]', "--set", "arms.theta=[]",
         "--set", "arms.group=[0, 2]"),
    case("a plant group without agents", 2, "has no agent", "run", "paper", "--set",
         'arms.model=["two_link", "point_mass"]', "--set", "arms.theta=[]", "--set",
         "arms.group=[0]"),
    case("a plant group whose m differs", 2, "needs m = d = 2", "run", "paper", "--set",
         'arms.model=["point_mass", "serial"]', "--set", "arms.theta=[[1.0], [" + ", ".join(
             ["0, 0, 1, 0, 0, 0, 1, 0.5, 0, 0, 0.01, 0.01, 0.01, 0, 0, 0"] * 3) + "]]"),
    case("plant groups with one model", 2, "needs a list of models", "run", "paper", "--set",
         "arms.group=[0, 1]"),
    # numbers at the edge of float64 and of 64-bit storage, control characters
    case("funnel floor of 1e-300", 2, "magnitude in", "run", "paper", "--set",
         "controller.rho_inf=1e-300"),
    case("observer scale of 1e300", 2, "magnitude in", "run", "paper", "--set",
         "observer.scale=1e300"),
    case("seed beyond 64 bits", 2, "fits 64 bits", "run", "paper", "--set",
         "run.seed=100000000000000000000"),
    case("NUL in the name", 2, "no NUL", "run", "paper", "--set", 'name="a\\u0000b"'),
    case("gains past the 32-bit step count", 2, "stability bound", "run", "paper", "--set",
         "controller.k=1e50"),
    # shorthand options
    case("negative horizon", 2, "must be > 0", "run", "paper", "--t-end", "-1"),
    case("horizon not a number", 2, "expected a number", "run", "paper", "--t-end", "abc"),
    case("step above the stability bound", 2, "stability bound", "run", "paper", "--dt", "0.01"),
    case("step count beyond 32 bits", 2, "32-bit step indices", "run", "paper", "--dt",
         "1e-50"),
    case("dt_max beyond 32 bits", 2, "32-bit step indices", "run", "paper", "--set",
         "run.dt_max=1e-50"),
    case("unknown backend", 2, "one of", "run", "paper", "--backend", "cuda"),
    case("negative threads", 2, "must be >= 0", "run", "paper", "--threads", "-2"),
    case("huge thread count", 2, "run.threads", "run", "paper", "--threads", "100000"),
    case("huge n (10^12)", 2, "GiB available", "run", "strip", "--set", "graph.n=1000000000000"),
    case("n beyond memory (10^8)", 2, "GiB available", "run", "strip", "--set",
         "graph.n=100000000"),
    case("an implicit reference method beyond memory", 2, "dense 240000 × 240000", "run",
         "strip", "--backend", "reference", "--set", "graph.n=20000", "--set",
         'run.method="LSODA"'),
    case("plot --max-lines -1", 2, "expected a number > 0", "plot", _w("good.h5"), "--out",
         _w("figs"), "--max-lines", "-1"),
    case("validate --abs-tol -1", 2, "expected a number >= 0", "validate", "paper",
         "--abs-tol", "-1"),
    case("sweep --workers 0", 2, "expected a number > 0", "sweep", "--scenario", "paper",
         "--grid", "controller.k=[1, 2]", "--out", _w("sweep"), "--workers", "0"),
    # scenario files
    case("no such scenario", 2, "neither a built-in", "run", "no-such-scenario"),
    case("binary scenario file", 2, "not a UTF-8 text", "run", _w("binary.toml")),
    case("non-UTF-8 scenario file", 2, "not a UTF-8 text", "run", _w("latin1.toml")),
    case("empty scenario file", 2, "holds no keys", "run", _w("empty.toml")),
    case("invalid TOML", 2, "not valid TOML", "run", _w("broken.toml")),
    case("scenario path is a folder", 2, "is not a file", "run", _w("folder.toml")),
    # where the output goes
    case("--out is a folder", 2, "is a folder", "run", "paper", "--out", _w("figs")),
    case("--out onto the scenario", 2, "exists", "run", _w("base.toml"), "--out",
         _w("base.toml"), unchanged="base.toml"),
    case("--out --overwrite onto a non-run file", 2, "not a ppc-swarm run file", "run",
         _w("base.toml"), "--out", _w("base.toml"), "--overwrite", unchanged="base.toml"),
    case("--out onto an existing run", 2, "give --overwrite", "run", "paper", "--out",
         _w("good.h5"), unchanged="good.h5"),
    case("run instead of resume", 2, "ppc-swarm resume", "run", *SMALL, "--out",
         _w("good.h5"), unchanged="good.h5"),
    case("plot --out onto a file", 2, "is not a folder", "plot", _w("good.h5"), "--out",
         _w("notes.txt"), unchanged="notes.txt"),
    case("graph show --out onto a folder", 2, "is a folder", "graph", "show", "paper",
         "--out", _w("figs")),
    # run files
    case("inspect a missing file", 2, "no such file", "inspect", "/nonexistent/file.h5"),
    case("inspect a text file", 2, "not an HDF5 file", "inspect", _w("notes.txt")),
    case("inspect someone else's HDF5", 2, "not a ppc-swarm run file", "inspect",
         _w("other.h5")),
    case("inspect a truncated file", 2, "truncated", "inspect", _w("truncated.h5")),
    case("inspect a corrupt chunk", 2, "corrupt data", "inspect", _w("corrupt.h5")),
    case("plot a corrupt chunk", 2, "corrupt data", "plot", _w("corrupt.h5"), "--out",
         _w("figs")),
    case("resume a corrupt file", 2, "corrupt data", "resume", _w("corrupt.h5"), "--t-end",
         "1", unchanged="corrupt.h5"),
    case("resume a checkpoint whose metric is text", 2, "generator_margin is missing or not a",
         "resume", _w("text_metric.h5"), "--t-end", "1", unchanged="text_metric.h5"),
    case("resume below the horizon", 2, "at least the file's horizon", "resume",
         _w("good.h5"), "--t-end", "0.2", unchanged="good.h5"),
    case("resume a failed run", 2, "resuming would fail", "resume", _w("failed.h5"),
         unchanged="failed.h5"),
    case("resume a reference run", 2, "cannot resume", "resume", _w("reference.h5"),
         unchanged="reference.h5"),
    case("resume a text file", 2, "not an HDF5 file", "resume", _w("notes.txt"),
         unchanged="notes.txt"),
    case("animate to an unknown format", 2, "unknown animation format", "animate",
         _w("good.h5"), "--out", _w("swarm.avi")),
    case("animate onto an existing file", 2, "give --overwrite", "animate", _w("good.h5"),
         "--out", _w("mine.gif"), unchanged="mine.gif"),
    case("animate a text file", 2, "not an HDF5 file", "animate", _w("notes.txt"), "--out",
         _w("swarm.gif")),
    case("re-chunk onto an existing file", 2, "give --overwrite", "export", _w("good.h5"),
         "--to", "h5md", _w("notes.txt"), unchanged="notes.txt"),
    case("re-chunk a text file", 2, "not an HDF5 file", "export",
         _w("notes.txt"), "--to", "h5md", _w("copy.h5")),
    # a guard
    case("funnel crossed (a step artefact)", 3, "tracking funnel", "run", "paper", "--t-end",
         "0.5", "--set", "controller.k=0.01"),
    case("control period too long for the funnel", 3, "controller.sample_period = 0.05 s",
         "run", "paper", "--t-end", "2", "--set", "controller.sample_period=0.05"),
    case("a stale view leaves the tracking funnel at an arrival", 3, "tracking funnel",
         "run", "paper", "--t-end", "1.2", "--set", "comms.period=0.01", "--set",
         "comms.loss=0.3", "--set", "run.dt_max=1e-4"),
)


# ---------------------------------------------------------------------- processes

def engine(*argv: str, **kw) -> subprocess.Popen:
    """``python -m engine ARGV`` as a child process (stdout/stderr captured)."""
    return subprocess.Popen([sys.executable, "-m", "engine", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def finish(proc: subprocess.Popen, timeout: float = 600) -> tuple[int, str]:
    """Exit code and stderr of a child."""
    _out, err = proc.communicate(timeout=timeout)
    return proc.returncode, err


def wait_for_samples(path: Path, k: int, proc: subprocess.Popen, timeout: float = 300) -> None:
    """Wait until the run file at ``path`` holds ``k`` samples (or the child ends)."""
    from scaling.crash import samples

    deadline = time.monotonic() + timeout
    while samples(path) < k and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)


def lock_pid(path: Path) -> int | None:
    """The PID in ``path``'s lock file."""
    try:
        return int(json.loads(Path(f"{path}.lock").read_text())["pid"])
    except (OSError, ValueError, KeyError):
        return None


def digest(path: Path) -> str:
    """SHA-256 of the recorded series of a run file (what resume must reproduce)."""
    from scaling.crash import series

    h = hashlib.sha256()
    for name, data in sorted(series(path).items()):
        h.update(name.encode())
        h.update(data)
    return h.hexdigest()


def live_conflicts(work: Path, long: list[str] = LONG) -> list[tuple[str, int, str]]:
    """A second writer, a resume and an overwrite of a live run; then its stop by SIGINT
    and by SIGTERM (each resumed to the uninterrupted run's bytes), SIGKILL with a stale
    lock, two concurrent resumes. ``long`` is the run (long enough to be caught alive).
    Rows: (class, exit code, message)."""
    rows = []
    full = work / "long_full.h5"
    code, err = finish(engine("run", *long, "--out", str(full)))
    assert code == 0, err
    want = digest(full)
    for sig, name in ((signal.SIGINT, "SIGINT"), (signal.SIGTERM, "SIGTERM")):
        path = work / f"long_{name}.h5"
        proc = engine("run", *long, "--out", str(path))
        wait_for_samples(path, 15, proc)
        if name == "SIGINT":
            for label, argv in (("second writer on a live run",
                                 ["run", *long, "--out", str(path), "--overwrite"]),
                                ("resume of a live run", ["resume", str(path)])):
                c, e = finish(engine(*argv))
                rows.append((label, c, _line(e)))
        proc.send_signal(sig)
        c, e = finish(proc)
        c2, _err = finish(engine("resume", str(path)))
        same = c2 == 0 and digest(path) == want
        rows.append((f"{name}, then resume", c,
                     _line(e) + ("" if same else " [RESUME DIFFERS]")))
    path = work / "long_kill.h5"
    proc = engine("run", *long, "--out", str(path))
    wait_for_samples(path, 15, proc)
    proc.kill()
    proc.wait()
    a = engine("resume", str(path))
    deadline = time.monotonic() + 120
    while lock_pid(path) != a.pid and a.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)  # until the first resume holds the lock
    b = engine("resume", str(path))
    cb, eb = finish(b)
    ca, ea = finish(a)
    same = ca == 0 and digest(path) == want
    rows.append(("SIGKILL, then resume (stale lock)", ca,
                 _line(ea, "note") + ("" if same else " [RESUME DIFFERS]")))
    rows.append(("two concurrent resumes", cb, _line(eb)))
    return rows


def disk_full(work: Path) -> list[tuple[str, int, str]]:
    """ENOSPC on a small tmpfs and a read-only folder, in a user and mount namespace;
    resume after space is freed must give the uninterrupted run's bytes."""
    if shutil.which("unshare") is None:
        return [("no space left on device", -1, "skipped: no unshare")]
    full = work / "paper_full.h5"
    code, err = finish(engine("run", "paper", "--checkpoint-every", "2", "--out", str(full)))
    assert code == 0, err
    script = f"""
set -u
mnt={work}/mnt; ro={work}/ro; small={work}/small
mkdir -p $mnt $ro $small
mount -t tmpfs -o size=8m tmpfs $mnt || exit 90
mount -t tmpfs -o ro,size=1m tmpfs $ro || exit 90
mount -t tmpfs -o size=1m tmpfs $small || exit 90
head -c 6000000 /dev/zero > $mnt/filler
{sys.executable} -m engine run paper --checkpoint-every 2 --out $mnt/run.h5 2> {work}/full.err
echo $? > {work}/full.rc
{sys.executable} -m engine inspect $mnt/run.h5 --no-verify > {work}/full.inspect 2>&1
rm $mnt/filler
{sys.executable} -m engine resume $mnt/run.h5 > /dev/null 2> {work}/resume.err
echo $? > {work}/resume.rc
cp $mnt/run.h5 {work}/resumed.h5
{sys.executable} -m engine run paper --out $ro/run.h5 2> {work}/ro.err
echo $? > {work}/ro.rc
{sys.executable} -m engine run paper --out $small/run.h5 > {work}/final.out 2> {work}/final.err
echo $? > {work}/final.rc
{sys.executable} -m engine inspect $small/run.h5 --no-verify > {work}/final.inspect 2>&1
"""
    proc = subprocess.run(["unshare", "--user", "--map-root-user", "--mount", "bash", "-c",
                           script], capture_output=True, text=True)
    if proc.returncode == 90 or not (work / "full.rc").exists():
        return [("no space left on device", -1, "skipped: cannot mount a tmpfs here "
                 f"({proc.stderr.strip()[:80]})")]
    rc = int((work / "full.rc").read_text())
    status = [_status_line(work / "full.inspect")]
    same = int((work / "resume.rc").read_text()) == 0 and digest(work / "resumed.h5") == \
        digest(full)
    return [("no space left on device, then resume", rc,
             _line((work / "full.err").read_text()) + " | " + status[0]
             + ("" if same else " [RESUME DIFFERS]")),
            ("--out in a read-only folder", int((work / "ro.rc").read_text()),
             _line((work / "ro.err").read_text())),
            # no checkpoints: every sample waits in the buffer for the run's final write
            ("no space at the final write", int((work / "final.rc").read_text()),
             _line((work / "final.err").read_text()) + " | " + _status_line(work / "final.inspect")
             + (" [SAID WROTE]" if "wrote" in (work / "final.out").read_text() else ""))]


def _status_line(inspect: Path) -> str:
    """The ``status`` line of a saved `ppc-swarm inspect` output ('' if none)."""
    return next((ln for ln in inspect.read_text().splitlines() if ln.startswith("status")), "")


def _line(err: str, prefix: str = "error") -> str:
    """The first ``ppc-swarm: <prefix>:`` line of stderr (or a traceback marker)."""
    if "Traceback" in err:
        return "TRACEBACK: " + err.strip().splitlines()[-1]
    for line in err.splitlines():
        if line.startswith(f"ppc-swarm: {prefix}"):
            return line
    lines = [ln for ln in err.splitlines() if ln.startswith("ppc-swarm")]
    return lines[0] if lines else err.strip()[-200:]


# ---------------------------------------------------------------------- the campaign

def run_cases(work: Path, only: list[str] | None = None) -> list[tuple[str, int, str, bool]]:
    """Every `CASES` entry as a child process: (class, exit code, message, as expected)."""
    def child(argv: list[str]) -> int:
        return subprocess.run([sys.executable, "-m", "engine", *argv],
                              capture_output=True).returncode

    make_fixtures(work, child)
    rows = []
    for c in CASES:
        if only and c.name not in only:
            continue
        before = (work / c.unchanged).read_bytes() if c.unchanged else None
        code, err = finish(engine(*c.args(work)))
        line = _line(err)
        kept = before is None or (work / c.unchanged).read_bytes() == before
        ok = code == c.code and c.fragment in err and "Traceback" not in err and kept
        rows.append((c.name, code, line + ("" if kept else " [FILE CHANGED]"), ok))
    return rows


def main() -> int:
    """Run the campaign, print and write its table; exit 1 on any unexpected answer."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results/faults.md"))
    ap.add_argument("--only", nargs="+", default=None)
    ap.add_argument("--no-processes", action="store_true",
                    help="skip the live-run, signal and disk classes")
    ap.add_argument("--campaign", choices=["ci", "deep", "none"], default="ci",
                    help="also run the generated campaign (tests/test_campaign.py) at CI's "
                    "size or the deep one, and report it")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="ppc-faults-") as tmp:
        work = Path(tmp)
        rows = run_cases(work, args.only)
        if not args.no_processes and not args.only:
            expected = {"second writer on a live run": 2, "resume of a live run": 2,
                        "SIGINT, then resume": 130, "SIGTERM, then resume": 143,
                        "SIGKILL, then resume (stale lock)": 0, "two concurrent resumes": 2,
                        "no space left on device, then resume": 4,
                        "--out in a read-only folder": 2, "no space at the final write": 4}
            for name, code, line in live_conflicts(work) + disk_full(work):
                ok = (code == expected.get(name) or code == -1) and "TRACEBACK" not in line \
                    and "DIFFERS" not in line and "SAID WROTE" not in line
                rows.append((name, code, line, ok))
        rows = [(n, c, ln.replace(str(work), "$WORK"), ok) for n, c, ln, ok in rows]
    width = max(len(r[0]) for r in rows)
    for name, code, line, ok in rows:
        print(f"{'ok ' if ok else 'BAD'} {name:{width}s} {code:4d}  {line}")
    tracebacks = sum("TRACEBACK" in r[2] for r in rows)
    lost = sum("DIFFERS" in r[2] or "CHANGED" in r[2] for r in rows)
    bad = sum(not r[3] for r in rows)
    summary = (f"{len(rows)} classes: {len(rows) - bad} as expected, {bad} not; "
               f"{tracebacks} tracebacks; {lost} files lost or changed")
    print(summary)
    generated, generated_ok = ("", True) if args.campaign == "none" or args.only else \
        generated_campaign(args.campaign)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    table = ["| class | exit | message | verdict |", "|---|---|---|---|"]
    table += [f"| {n} | {c} | {ln.replace('|', '/')} | {'ok' if ok else 'UNEXPECTED'} |"
              for n, c, ln, ok in rows]
    args.out.write_text("# Fault campaign (`python -m scaling.faults`)\n\n"
                        f"{summary}.\n\n" + "\n".join(table) + "\n" + generated,
                        encoding="utf-8")
    return 1 if bad or not generated_ok else 0


#: The properties of the generated campaign, as `tests/test_campaign.py` names them.
PROPERTIES = {
    "test_any_override_is_accepted_or_refused_by_name_before_compute":
        "1–3 overrides of any schema keys, values of any type and magnitude, on the paper's "
        "case in the plane or in space or on point masses in space: built and scheduled, "
        "or one line by name; no warning",
    "test_option_combinations_of_every_reading_command":
        "inspect, export, plot, animate, graph (in the plane and in space), scenario, watch "
        "with 0–3 options drawn (valid, out of range, unknown, conflicting): the "
        "invariants; the input unchanged",
    "test_a_damaged_run_file_gives_one_line_and_stays_as_it_was":
        "a run file with 1–3 datasets or attributes deleted, retyped or cut short, read by "
        "inspect, export, plot, resume, watch: the invariants; unchanged unless resumed",
    "test_a_lock_file_with_any_contents_is_taken_over_with_one_note":
        "a stale lock file holding any bytes: taken over with one note",
}


def generated_campaign(size: str) -> tuple[str, bool]:
    """Run `tests/test_campaign.py` (``size`` "ci" or "deep") in a child pytest; returns
    its Markdown section (each property, its examples and verdict, the wall time) and
    whether every property held."""
    import os
    import re

    env = {**os.environ, "PPC_CAMPAIGN": size}
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rA", "-p",
                           "no:cacheprovider", "tests/test_campaign.py"], capture_output=True,
                          text=True, env=env)
    wall = time.perf_counter() - start
    verdicts = {name: verdict for verdict, name in
                re.findall(r"^(PASSED|FAILED) \S+::(\w+)", proc.stdout, re.M)}
    examples = 2000 if size == "deep" else 100
    lines = ["", f"## Generated campaign (`tests/test_campaign.py`, hypothesis, {examples} "
             f"examples per property{'' if size == 'deep' else ', derandomized: as in CI'})",
             "", f"Wall time {wall:.0f} s on this machine (`PPC_CAMPAIGN={size}`).", "",
             "| property | verdict |", "|---|---|"]
    lines += [f"| {text} | {verdicts.get(name, 'not run').lower()} |"
              for name, text in PROPERTIES.items()]
    ok = proc.returncode == 0
    print(f"generated campaign ({size}): {'held' if ok else 'FAILED'} in {wall:.0f} s")
    return "\n".join(lines) + "\n", ok


if __name__ == "__main__":
    raise SystemExit(main())
