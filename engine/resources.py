"""The memory a scenario needs, estimated before anything is built, against what is free.

The estimate is per agent and measured (peak RSS on the 2-core development box, f64, the
strip and random families at n = 2·10⁵ and 10⁶): the graph build and the `Problem` take
about 800 B per agent, the engine's arrays 900–1000 B, and each whole `Frame` in flight
8·(24n + 2l) B. The constants below carry a margin over those numbers, so a scenario
that passes fits; one that does not is refused with the estimate and the free memory.
They are the plane's two-link arms' (d = m = 2, five parameters per agent): a formation
in space scales them by its packed state's length (`Dims.flat_size`, 1.5× at d = m = 3) and
counts its own frames and 3n − 6 edges, and a plant of wider parameter rows (a serial
chain's 16 per joint) adds those rows' copies (`PARAM_COPIES`). Measured at n = 2·10⁵
(peak RSS over that of 20 agents): the sheet 564 MiB (estimated 596), a layered lattice
of point masses in space 753 MiB (870) and of three-joint serial arms 1082 MiB (1263).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from .config.schema import Scenario
from .errors import ScenarioError
from .graph.rigidity import PLANE, rigid_rank
from .state import OBSERVER_ORDER, Dims

#: Bytes per agent: graph build and problem arrays; each executor's own arrays.
PROBLEM_BYTES = 1000
EXECUTOR_BYTES = {"taichi": 1200, "reference": 4000}
#: Whole frames held at once beyond the buffers (the executor's, the runner's, the queue's).
FRAMES_IN_FLIGHT = 3
#: Dense N × N float64 matrices an implicit method of the reference holds, N the packed
#: state's length (`Dims.flat_size`): scipy's Radau keeps the Jacobian, a real and a complex
#: LU factor; BDF the Jacobian and one factor; LSODA (ODEPACK) its full Jacobian in the work
#: array, counted twice for the factor it builds in place and a margin.
DENSE_MATRICES = {"Radau": 4, "BDF": 2, "LSODA": 2}


#: The width P of the parameter row θ_i that the per-agent constants include (the two-link
#: arm's), and the copies of each agent's θ_i and θ̂_i alive at once beyond it (the
#: problem's, the executor's, and a margin).
MEASURED_PARAMS = 5
PARAM_COPIES = 3


def frame_bytes(dims: Dims, l: int) -> int:
    """Bytes of one whole `Frame` of ``dims`` (n agents in R^d, m joints each) and l edges:
    φ and ς (d each), the seven joint series and x̂ (m each, x̂ three times), 2 per edge,
    and the object's own overhead (24 floats per agent when d = m = 2)."""
    per_agent = 2 * dims.d + (7 + OBSERVER_ORDER) * dims.m
    return 8 * (per_agent * dims.n + 2 * l) + 1024


@dataclass(frozen=True)
class MemoryEstimate:
    """Peak memory of one run of a scenario (bytes)."""

    problem: int  #: graph build and problem arrays
    executor: int  #: the executor's arrays
    frames: int  #: frames in flight and the writer's buffers

    @property
    def total(self) -> int:
        """The sum (bytes)."""
        return self.problem + self.executor + self.frames

    def describe(self) -> str:
        """'about 2.9 GB (problem 1.0 GB, executor 1.2 GB, frames 0.7 GB)'."""
        gb = 2.0**30
        return (f"about {self.total / gb:.3g} GiB (graph and problem {self.problem / gb:.3g}, "
                f"executor {self.executor / gb:.3g}, frames and buffers {self.frames / gb:.3g})")


def dense_matrix_bytes(method: str, dims: Dims) -> int:
    """Bytes of the dense matrices the reference's ``method`` holds for a state of ``dims``
    (`DENSE_MATRICES`; 0 for an explicit method)."""
    return DENSE_MATRICES.get(method, 0) * 8 * dims.flat_size**2


def scenario_dims(sc: Scenario) -> Dims:
    """The `Dims` a scenario's problem will have, before it is built: n, the graph's d
    (`engine.graph.resolve.dimension`) and m = d, which the output map z = q needs of every
    plant [D11]."""
    from .graph.resolve import dimension

    d = dimension(sc.graph)
    return Dims(sc.graph.n, d, d)


def plant_params(sc: Scenario, d: int) -> int:
    """P, the width of an agent's parameter row θ_i in R^d, before the problem is built: the
    widest of the scenario's plants (one more for a mixed swarm's plant column)."""
    from .arms import plant_models
    from .model.plants import plant_class

    models = plant_models(sc.arms)
    widest = max(plant_class(name)(d).params for name in models)
    return widest + (len(set(models)) > 1)


def estimate(sc: Scenario, backend: str | None = None) -> MemoryEstimate:
    """The memory ``sc`` needs on ``backend`` (default ``run.backend``)."""
    dims = scenario_dims(sc)
    n = dims.n
    per_agent = dims.flat_size / Dims(n, PLANE, PLANE).flat_size  # the constants' plane
    wider = max(plant_params(sc, dims.d) - MEASURED_PARAMS, 0)  # θ_i and θ̂_i, 8 B each
    params = PARAM_COPIES * 2 * 8 * wider * n
    l = max(len(sc.graph.edges), rigid_rank(n, dims.d))
    frame = frame_bytes(dims, l)
    buffers = int(3 * sc.record.buffer_mb * 2**20)  # runner batch, writer queue, writer buffer
    backend = backend or sc.run.backend
    executor = int(EXECUTOR_BYTES.get(backend, max(EXECUTOR_BYTES.values())) * n * per_agent)
    if backend == "reference":
        executor += dense_matrix_bytes(sc.run.method, dims)
    return MemoryEstimate(int(PROBLEM_BYTES * n * per_agent) + params, executor,
                          FRAMES_IN_FLIGHT * frame + buffers)


def check_dense_matrices(method: str, dims: Dims) -> None:
    """Refuse (`ScenarioError` on ``run.method``) an implicit reference method whose dense
    Jacobian and factors (`dense_matrix_bytes`) do not fit in the memory available."""
    need = dense_matrix_bytes(method, dims)
    free = available()
    if need and free is not None and need > free:
        raise ScenarioError("run.method", method,
                            f"holds {DENSE_MATRICES[method]} dense {dims.flat_size} × "
                            f"{dims.flat_size} matrices for {dims.n} agents, "
                            f"{need / 2**30:.3g} GiB, more than the {free / 2**30:.3g} GiB "
                            "available; use an explicit method (DOP853) or fewer agents")


def link_state_bytes(n: int, d: int, l: int, ring: int) -> int:
    """Bytes of one copy of the links' state (`engine.state.LINK_NAMES`): each agent's ring of
    ``ring`` entries (φ and ς, d each), each directed edge's view (φ, ς, its time and burst
    state) and each agent's two counters."""
    return 8 * (2 * ring * n * d + 2 * l * (2 * d + 2) + 2 * n)


#: Copies of the links' state alive at once: the problem's initial one, the engine's arrays,
#: and the one read back at a checkpoint.
LINK_STATE_COPIES = 3


def check_link_state(sc: Scenario, n: int, d: int, l: int, ring: int, delay: float) -> None:
    """Refuse (`ScenarioError` on ``comms.delay``, the longest ``delay`` (s)) links whose
    state, a ring of ``ring`` entries per agent, does not fit beside the rest of the run."""
    need = LINK_STATE_COPIES * link_state_bytes(n, d, l, ring)
    free = available()
    rest = estimate(sc).total
    if free is not None and rest + need > free:
        raise ScenarioError("comms.delay", delay,
                            f"needs a history of {ring} entries per agent, "
                            f"{need / 2**30:.3g} GiB beside the run's {rest / 2**30:.3g} GiB, "
                            f"more than the {free / 2**30:.3g} GiB available; use a shorter "
                            "delay or fewer agents")


def available() -> int | None:
    """Memory available to a new allocation (bytes): MemAvailable, else free pages."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(sc: Scenario) -> MemoryEstimate:
    """Refuse (`ScenarioError` on ``graph.n``) a scenario that cannot fit in memory; on
    the reference, an implicit method's dense matrices alone on ``run.method``."""
    if sc.run.backend == "reference":
        check_dense_matrices(sc.run.method, scenario_dims(sc))
    need = estimate(sc)
    free = available()
    if free is not None and need.total > free:
        raise ScenarioError("graph.n", sc.graph.n,
                            f"needs {need.describe()}, more than the {free / 2**30:.3g} GiB "
                            "available; use fewer agents or a larger machine")
    return need
