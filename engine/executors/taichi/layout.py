"""The engine's data: struct-of-arrays Taichi ndarrays sized from a `Problem` at run time.

Kernels take these ndarrays packed in one argpack (`argpack_type`), so they compile once per
process and precision and then run for any n. A data-oriented object owning fields
would recompile per run (docs/engine.md). The fields of `EngineArrays` are the one
place that defines the kernels' data, in three groups after Warp/Newton's Model / State
split:

- static (fixed for the run): edge endpoints and `(Δ², h̲, h̄, k, h̄/h̲)`, the CSR
  incidence, θ, θ̂, ϱ_i0, velocity weights, disturbance phases, and the scalar parameters
  ``reals``/``ints`` (`engine.executors.taichi.params.REAL` / `INT`);
- the step schedule (`engine.executors.schedule.StepSchedule`): each sample interval's
  first segment, and per segment its start time, step, step count and first global step,
  Module II's substeps per step, and the steps after which the run latches at sampling
  instants;
- state, each ``[3, n]`` of d-vectors (φ) or m-vectors (the rest): buffer 0 is the state
  y at the current step, buffer 1 the RK4 stage input, buffer 2 the RK4 accumulator
  k1 + 2k2 + 2k3;
- what is latched at sampling instants: a digital controller's held output (u, τ), the
  state of its zero-order hold, and a sampled sensor's held reading y, with the key of the
  counter-based generator its noise is drawn from;
- scratch and outputs: the per-edge force of the current stage, the cascade's generator
  outputs of the current step (φ(t0), ς(t0) and the slopes Module II reads: k2, k3, or
  RK4's mean slope for the interpolant), the record columns of the last ``B`` samples
  (`params.agent_record`, `EDGE_RECORD`), and ``status``, the in-kernel guard.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ...problem import Problem
from ...state import STATE_NAMES, Dims
from ..schedule import MAX_SUBSTEPS, StepSchedule
from .params import (
    DISTURBANCE,
    EDGE_RECORD,
    FEEDFORWARD,
    FORM,
    INT,
    REAL,
    STATUS,
    TIME,
    agent_record,
    sig_kind,
    status_init,
)


@dataclass
class EngineArrays:
    """All ndarrays of one engine run (see the module docstring for the groups)."""

    # static, per edge [l]
    ends: object  #: [l] 2-vector i32: endpoints (i, j), i < j
    epar: object  #: [l] 5-vector: (Δ², h̲, h̄, k, h̄/h̲)
    # static, per agent [n]
    offs: object  #: [n + 1] i32 CSR offsets
    inc_e: object  #: [2l] i32 incident edge ids
    inc_s: object  #: [2l] real, +1 first endpoint, −1 second
    theta: object  #: [n, P] real, the plant's parameter row θ_i (`blocks.param_row`)
    theta_hat: object  #: [n, P] real, controller's nominal θ̂_i
    rho0: object  #: [n] m-vector ϱ_i0 per joint
    vw: object  #: [n] real, velocity weight (v_i = vw_i v0)
    cpsi: object  #: [n] 2-vector (cos ψ_i, sin ψ_i)
    reals: object  #: [REAL.size] real scalars
    ints: object  #: [INT.size] i32 scalars
    # the step schedule, S sample intervals cut into G segments at the sampling instants
    sched_g: object  #: [S + 1] i32, each sample interval's first segment (the last: G)
    sched_t: object  #: [G + 1] real, segment ends (s)
    sched_h: object  #: [G] real, the step in each segment (s)
    sched_m: object  #: [G] i32, steps in each segment
    sched_k: object  #: [G + 1] i32, global index of each segment's first step
    sched_lf: object  #: [G] i32, the first step of each segment after which the run latches
    #: (its end is a sampling instant), −1 for none
    sched_le: object  #: [G] i32, steps between latching steps after the first
    sched_sub: object  #: [G] i32, Module II's steps per step of Module I in each segment
    sched_li: object  #: [G] i32, the tick of the sampling instant at the first latching step
    #: of each segment (the next ones follow every `TimeGrid.instant_every` ticks)
    link_delay: object  #: [2l] i32, each directed edge's delay in ticks [D12]
    link_phase: object  #: [n] i32, each agent's send phase in ticks [D12]
    # state [3, n] of d-vectors (φ) and m-vectors
    phi: object  #: φ (m)
    q: object  #: q (rad)
    dq: object  #: q̇ (rad/s)
    xh1: object  #: x̂_1 (rad)
    xh2: object  #: x̂_2 (rad/s)
    xh3: object  #: x̂_3 (rad/s²)
    # scratch / outputs
    held: object  #: [2, n] m-vectors: a digital controller's held u (rad/s²) and τ (N·m)
    sensed: object  #: [n] m-vectors: a sampled sensor's held reading y (rad) [D13]
    rng_key: object  #: [1] u64: the run's key of the counter-based generator (`model.rng`)
    # sampled links' state [D12] (`engine.state.LINK_NAMES`; one row when links are exact)
    view_phi: object  #: [2l] d-vectors: the φ_j of the newest message on each directed edge
    view_sigma: object  #: [2l] d-vectors: the ς_j sent beside it
    view_time: object  #: [2l] real: its send time (s)
    view_bad: object  #: [2l] real: the Gilbert–Elliott state after the last message (1: bad)
    ring_phi: object  #: [K, n] d-vectors: each agent's last K sends, φ
    ring_sigma: object  #: [K, n] d-vectors: … and ς
    msg_lost: object  #: [n] real: messages to each agent lost so far
    msg_cut: object  #: [n] real: … and cut by range
    force: object  #: [l] d-vector k p ξ (φ_i − φ_j) of the current stage (sampled links:
    #: the first endpoint's own view's)
    force_b: object  #: [l] d-vector: the second endpoint's own view's k p ξ (φ_j − φ̃_ji)
    gen: object  #: [4, n] d-vectors: φ(t0), ς(t0) = k1, then k2, k3 (Module II by RK4 on
    #: Module I's stages) or the mean slope (φ(t1) − φ(t0))/h (Module II from the interpolant)
    tsub: object  #: [2 · MAX_SUBSTEPS + 1] `TIME` vectors: the time scalars at Module II's
    #: substep ends and midpoints in the current step of Module I
    edge_rec: object  #: [B, l, EDGE_RECORD.size] real, the last B recorded samples
    agent_rec: object  #: [B, n, record size] real, the last B recorded samples
    status: object  #: [STATUS.size] i32 guard (flags, step, edge, joint, agent, stage)

    def pack(self) -> object:
        """The argpack every kernel of `engine.executors.taichi.step` takes."""
        return argpack_type()(**{f.name: getattr(self, f.name) for f in fields(self)})


def argpack_type() -> object:
    """``ti.types.argpack`` with one ndarray member per field of `EngineArrays`."""
    import taichi as ti

    global _ARGPACK
    if _ARGPACK is None:
        _ARGPACK = ti.types.argpack(**{f.name: ti.types.ndarray() for f in fields(EngineArrays)})
    return _ARGPACK


_ARGPACK = None


#: Endpoints per edge.
ENDS = 2
#: The generator's per-edge constants (Δ², h̲, h̄, k, h̄/h̲) in `EngineArrays.epar`.
EDGE_PARAMS = 5
#: Rows of `EngineArrays.gen`: φ(t0), ς(t0) and two slopes.
GENERATOR_ROWS = 4


def _shapes(dims: Dims, l: int, params: int, s: int = 1, b: int = 1, ring: int = 0,
            g: int | None = None) -> dict[str, tuple[str, tuple[int, ...], int]]:
    """Per array: (element kind "real", "i32" or "u64", shape, components per element), for
    ``dims`` (n agents, dimension d, m joints), l edges, ``params`` plant parameters per
    agent, s sample intervals in g schedule segments (default s), a record batch of b
    samples and sampled links keeping ``ring`` sends per agent (0: exact links, whose arrays
    are a single row)."""
    n, d, m = dims.n, dims.d, dims.m
    g = s if g is None else g
    nl, nv, nr = (n, 2 * l, ring) if ring else (1, 1, 1)
    state = {name: ("real", (3, n), d if name == "phi" else m) for name in STATE_NAMES}
    return {
        "ends": ("i32", (l,), ENDS), "epar": ("real", (l,), EDGE_PARAMS),
        "offs": ("i32", (n + 1,), 1), "inc_e": ("i32", (ENDS * l,), 1),
        "inc_s": ("real", (ENDS * l,), 1), "theta": ("real", (n, params), 1),
        "theta_hat": ("real", (n, params), 1), "rho0": ("real", (n,), m), "vw": ("real", (n,), 1),
        "cpsi": ("real", (n,), 2), "reals": ("real", (REAL.size,), 1),
        "ints": ("i32", (INT.size,), 1),
        "sched_g": ("i32", (s + 1,), 1),
        "sched_t": ("real", (g + 1,), 1), "sched_h": ("real", (g,), 1),
        "sched_m": ("i32", (g,), 1), "sched_k": ("i32", (g + 1,), 1),
        "sched_lf": ("i32", (g,), 1), "sched_le": ("i32", (g,), 1),
        "sched_sub": ("i32", (g,), 1), "sched_li": ("i32", (g,), 1),
        "tsub": ("real", (2 * MAX_SUBSTEPS + 1,), TIME.size),
        "held": ("real", (2, n), m), "sensed": ("real", (n,), m), "rng_key": ("u64", (1,), 1),
        "link_delay": ("i32", (nv,), 1), "link_phase": ("i32", (nl,), 1),
        "view_phi": ("real", (nv,), d),
        "view_sigma": ("real", (nv,), d), "view_time": ("real", (nv,), 1),
        "view_bad": ("real", (nv,), 1), "ring_phi": ("real", (nr, nl), d),
        "ring_sigma": ("real", (nr, nl), d), "msg_lost": ("real", (nl,), 1),
        "msg_cut": ("real", (nl,), 1), "force_b": ("real", (l if ring else 1,), d),
        **state,
        "force": ("real", (l,), d), "gen": ("real", (GENERATOR_ROWS, n), d),
        "edge_rec": ("real", (b, l, EDGE_RECORD.size), 1),
        "agent_rec": ("real", (b, n, agent_record(d, m, ring > 0).size), 1),
        "status": ("i32", (STATUS.size,), 1),
    }


def nbytes(dims: Dims, l: int, params: int, precision: str = "f64", s: int = 1, b: int = 1,
           ring: int = 0) -> int:
    """Bytes of every ndarray `allocate` creates (arguments as `_shapes`)."""
    size = {"real": 8 if precision == "f64" else 4, "i32": 4, "u64": 8}
    return sum(int(np.prod(shape)) * comp * size[kind]
               for kind, shape, comp in _shapes(dims, l, params, s, b, ring).values())


def traffic_per_step(n: int, l: int, precision: str = "f64") -> int:
    """Bytes one RK4 step must move between memory and cores at least, when nothing stays
    in cache (large n): every stage reads its input state, the RK4 buffers it updates and
    the static per-agent and per-edge data, and writes the updated buffers and the forces
    (a write counted twice: write-allocate read plus write-back)."""
    r = 8 if precision == "f64" else 4
    v = 6 * 2 * r  # one buffer of the six 2-vector states, per agent
    # per state buffer and step: reads 1 + 3 + 3 + 3, writes 2 + 2 + 2 + 1 (×2)
    states = n * v * (10 + 2 * 7)
    per_agent_static = n * 4 * ((5 + 5 + 2 + 1 + 2) * r + 4)
    csr = 4 * 2 * l * (4 + r + 2 * r)  # incident edge id, sign, force gathered
    edges = 4 * l * (2 * 4 + 5 * r + 2 * 2 * r + 2 * 2 * r)  # ends, epar, φ_i φ_j, force
    return states + per_agent_static + csr + edges


def scalar_params(prob: Problem) -> tuple[np.ndarray, np.ndarray]:
    """`reals` [REAL.size] (float64) and `ints` [INT.size] (int32) of ``prob``."""
    g, ctl = prob.generator.performance, prob.controller
    t, d, obs = ctl.performance, prob.arms.disturbance, prob.observer
    real = REAL.pack({
        "newton_tol": 4.0 * float(np.finfo(np.float64 if prob.run.precision == "f64"
                                           else np.float32).eps),
        "g_rho_inf": g.rho_inf, "g_decay": g.decay, "g_t_f": g.t_f, "g_kappa": g.kappa,
        "t_rho_inf": t.rho_inf, "t_decay": t.decay, "t_t_f": t.t_f, "t_kappa": t.kappa,
        "k": ctl.k, "lam": ctl.lam,
        "alpha1": obs.alpha[0], "alpha2": obs.alpha[1], "alpha3": obs.alpha[2], "a": obs.a,
        "grav": prob.arms.g, "gdir_x": prob.arms.plant.gravity_direction[0],
        "gdir_y": prob.arms.plant.gravity_direction[1],
        "gdir_z": prob.arms.plant.gravity_direction[2],
        "v_amp": prob.generator.v_amplitude, "v_freq": prob.generator.v_frequency,
        "d_amp": d.amplitude, "d_omega": d.omega, "d_step_time": d.step_time,
        "tau_max": prob.actuation.tau_max or 0.0,
        "noise": prob.sensing.noise, "quantum": prob.sensing.quantum, "dt": prob.time.dt,
        "loss": prob.links.loss, "good_to_bad": prob.links.good_to_bad,
        "bad_to_good": prob.links.bad_to_good,
    })
    ints = INT.pack({
        "g_form": FORM.of(g.form), "t_form": FORM.of(t.form),
        "d_model": DISTURBANCE.of(d.model), "sig_kind": sig_kind(obs.a),
        "feedforward": FEEDFORWARD.of(prob.controller.feedforward),
        "instant_every": prob.time.instant_every, "sense_every": prob.time.sense_every,
        "control_every": prob.time.control_every, "link_every": prob.links.every,
        "ring": prob.links.ring, "burst": int(prob.links.burst > 0),
        "range_cut": int(prob.links.range_cut), "phased": int(np.any(prob.links.phase)),
    }, dtype=np.int32)
    return real, ints


def allocate(prob: Problem, precision: str, schedule: StepSchedule, batch: int) -> EngineArrays:
    """Create and fill every ndarray of ``prob`` stepping by ``schedule`` and recording
    ``batch`` samples per transfer (Taichi must be initialised)."""
    import taichi as ti

    real_t = ti.f64 if precision == "f64" else ti.f32
    npreal = np.float64 if precision == "f64" else np.float32
    dims, l, e = prob.dims, prob.l, prob.edges
    real, ints = scalar_params(prob)
    x0 = prob.initial
    values = {
        "ends": e.ends.astype(np.int32),
        "epar": np.stack([e.delta**2, e.h_lo, e.h_hi, e.k * np.ones(l), e.h_hi / e.h_lo], 1),
        "offs": e.csr_offsets.astype(np.int32), "inc_e": e.csr_edges.astype(np.int32),
        "inc_s": e.csr_signs, "theta": prob.arms.theta, "theta_hat": prob.arms.theta_hat,
        "rho0": prob.controller.rho0, "vw": prob.generator.v_weight,
        "cpsi": np.stack([np.cos(prob.arms.disturbance.psi),
                          np.sin(prob.arms.disturbance.psi)], 1),
        "reals": real, "ints": ints, "status": status_init(),
        "sched_g": schedule.seg_first,
        "sched_t": schedule.seg_times, "sched_h": schedule.h, "sched_m": schedule.counts,
        "sched_k": schedule.first_step, "sched_lf": schedule.latch_first,
        "sched_le": schedule.latch_every, "sched_sub": schedule.sub,
        "sched_li": schedule.latch_tick, "rng_key": np.array([prob.sensing.key], np.uint64),
    }
    if prob.links.viewed:
        values["link_delay"] = prob.links.delay.astype(np.int32)
        values["link_phase"] = prob.links.phase.astype(np.int32)
    state0 = x0.named()
    arrays = {}
    ring = prob.links.ring if prob.links.viewed else 0
    shapes = _shapes(dims, l, prob.arms.plant.params, schedule.intervals, batch, ring,
                     len(schedule.counts))
    kinds = {"real": (real_t, npreal), "i32": (ti.i32, np.int32), "u64": (ti.u64, np.uint64)}
    for name, (kind, shape, comp) in shapes.items():
        dtype, npdtype = kinds[kind]
        elem = dtype if comp == 1 else ti.types.vector(comp, dtype)
        a = ti.ndarray(elem, shape=shape)
        if name in STATE_NAMES:  # three buffers of the integration state
            data = np.broadcast_to(state0[name], (3, *state0[name].shape))
        elif name in x0.held:  # what is latched: the links' state at t = 0
            data = x0.held[name]
        else:
            data = values.get(name, np.zeros((*shape, comp) if comp > 1 else shape))
        a.from_numpy(np.ascontiguousarray(data, dtype=npdtype))
        arrays[name] = a
    return EngineArrays(**arrays)
