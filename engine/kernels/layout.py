"""The engine's data: struct-of-arrays Taichi ndarrays sized from a `Problem` at run time.

Kernels take these as ndarray arguments, so they compile once per process and precision and
then run for any n (TAICHI.md: a data-oriented object owning fields would recompile per run).

Three groups, after Warp/Newton's Model / State split:
- static (fixed for the run): edge endpoints, Δ², h̲, h̄, k, CSR incidence, θ, θ̂, ϱ_i0,
  velocity weights, disturbance phases, and the scalar parameters ``par``/``ipar``;
- state, each ``[3, n]`` of 2-vectors: buffer 0 is the state y at the current step,
  buffer 1 the RK4 stage input, buffer 2 the RK4 accumulator k1 + 2k2 + 2k3;
- scratch and outputs: per-edge force and ϖ, Λ, ξ, p; per-agent ς, s, ϱ, u, τ, x_3 of the
  last recorded sample; ``status``, the in-kernel guard.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..problem import Problem

# Indices into `par` (real scalars).
P_DT = 0
P_G_RHO_INF, P_G_DECAY, P_G_TF, P_G_KAPPA = 1, 2, 3, 4
P_T_RHO_INF, P_T_DECAY, P_T_TF, P_T_KAPPA = 5, 6, 7, 8
P_K, P_LAM = 9, 10
P_ALPHA1, P_ALPHA2, P_ALPHA3, P_A = 11, 12, 13, 14
P_GRAV = 15
P_V_AMP, P_V_FREQ = 16, 17
P_D_AMP, P_D_OMEGA, P_D_STEP_TIME = 18, 19, 20
N_PAR = 21
# Indices into `ipar` (int scalars).
I_G_FORM, I_T_FORM, I_D_MODEL, I_SIG, I_GRADIENT = 0, 1, 2, 3, 4
N_IPAR = 5
FORMS = {"exponential": 0, "finite_time": 1}
DIST_MODELS = {"none": 0, "sine": 1, "step": 2}
#: How sig^a(ε) is evaluated: any a (exp(a log|ε|)), a = 1, and the exponents of
#: β = 0.5 (a = 3/4: √|ε| · √√|ε|) and β = 0 (a = 1/2: √|ε|) with square roots only.
SIG_KINDS = {"general": 0, "linear": 1, "three_quarter": 2, "half": 3}


def sig_kind(a: float) -> int:
    """`SIG_KINDS` code of the observer exponent a."""
    exponents = {1.0: "linear", 0.75: "three_quarter", 0.5: "half"}
    return SIG_KINDS[exponents.get(float(a), "general")]

# Layout of `status` (int32).
S_FLAGS, S_STEP, S_EDGE, S_JOINT, S_AGENT, S_STAGE = 0, 1, 2, 3, 4, 5
N_STATUS = 8
F_GENERATOR, F_TRACKING, F_NONFINITE = 1, 2, 4
NONE = 2**31 - 1  #: "no culprit yet" for the atomic_min slots

# Columns of `agent_rec` (each a pair: joint / axis 0 and 1) and of `edge_rec`.
REC_PHI, REC_SIGMA, REC_Q, REC_DQ = 0, 2, 4, 6
REC_XHAT = 8  #: x̂_1 (8, 9), x̂_2 (10, 11), x̂_3 (12, 13)
REC_X3, REC_S, REC_RHO, REC_U, REC_TAU = 14, 16, 18, 20, 22
AGENT_REC = 24
EDGE_REC = 2


def status_init() -> np.ndarray:
    """Initial `status`: no flag, step −1, no culprit."""
    s = np.full(N_STATUS, NONE, dtype=np.int32)
    s[S_FLAGS] = 0
    s[S_STEP] = -1
    s[S_STAGE] = -1
    return s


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
    theta: object  #: [n] 5-vector a1..a5
    theta_hat: object  #: [n] 5-vector, controller's nominal θ̂
    rho0: object  #: [n] 2-vector ϱ_i0 per joint
    vw: object  #: [n] real, velocity weight (v_i = vw_i v0)
    cpsi: object  #: [n] 2-vector (cos ψ_i, sin ψ_i)
    par: object  #: [N_PAR] real scalars
    ipar: object  #: [N_IPAR] i32 scalars
    # state [3, n] of 2-vectors
    phi: object  #: φ (m)
    q: object  #: q (rad)
    dq: object  #: q̇ (rad/s)
    x1: object  #: x̂_1
    x2: object  #: x̂_2
    x3: object  #: x̂_3
    # scratch / outputs
    force: object  #: [l] 2-vector k p ξ (φ_i − φ_j) of the current stage
    edge_out: object  #: [l] 4-vector (ϖ, Λ, ξ, p) at the last stage-1 / sample evaluation
    edge_rec: object  #: [l, EDGE_REC] real (‖φ_i − φ_j‖, ϖ) of the last recorded sample
    agent_rec: object  #: [n, AGENT_REC] real, the columns REC_* of the last recorded sample
    status: object  #: [N_STATUS] i32 guard (flags, step, edge, joint, agent, stage)

    def args(self) -> tuple:
        """Every array in the order the kernels of `engine.kernels.step` take them."""
        return (self.phi, self.q, self.dq, self.x1, self.x2, self.x3, self.ends, self.epar,
                self.offs, self.inc_e, self.inc_s, self.theta, self.theta_hat, self.rho0,
                self.vw, self.cpsi, self.par, self.ipar, self.force, self.edge_out,
                self.edge_rec, self.agent_rec, self.status)


def nbytes(n: int, l: int, precision: str = "f64") -> int:
    """Bytes of every ndarray `allocate` creates for n agents and l edges."""
    r = 8 if precision == "f64" else 4
    state = 6 * 3 * n * 2 * r
    static = l * 2 * 4 + l * 5 * r + (n + 1) * 4 + 2 * l * 4 + 2 * l * r + n * (5 + 5 + 2 + 1
                                                                                + 2) * r
    scratch = l * (2 + 4 + EDGE_REC) * r + n * AGENT_REC * r
    return state + static + scratch + (N_PAR * r + N_IPAR * 4 + N_STATUS * 4)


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
    """`par` [N_PAR] (float64) and `ipar` [N_IPAR] (int32) of ``prob``."""
    par = np.zeros(N_PAR)
    g, t = prob.gen_perf, prob.track_perf
    par[P_DT] = prob.dt
    par[[P_G_RHO_INF, P_G_DECAY, P_G_TF, P_G_KAPPA]] = g.rho_inf, g.decay, g.t_f, g.kappa
    par[[P_T_RHO_INF, P_T_DECAY, P_T_TF, P_T_KAPPA]] = t.rho_inf, t.decay, t.t_f, t.kappa
    par[P_K], par[P_LAM] = prob.controller.k, prob.controller.lam
    par[[P_ALPHA1, P_ALPHA2, P_ALPHA3]] = prob.observer.alpha
    par[P_A] = prob.observer.a
    par[P_GRAV] = prob.g
    par[P_V_AMP], par[P_V_FREQ] = prob.v_amplitude, prob.v_frequency
    par[[P_D_AMP, P_D_OMEGA, P_D_STEP_TIME]] = (
        prob.dist.amplitude, prob.dist.omega, prob.dist.step_time)
    ipar = np.zeros(N_IPAR, dtype=np.int32)
    ipar[I_G_FORM], ipar[I_T_FORM] = FORMS[g.form], FORMS[t.form]
    ipar[I_D_MODEL] = DIST_MODELS[prob.dist.model]
    ipar[I_SIG] = sig_kind(prob.observer.a)
    ipar[I_GRADIENT] = int(prob.scenario.generator.law == "gradient")
    return par, ipar


def allocate(prob: Problem, precision: str) -> EngineArrays:
    """Create and fill every ndarray of ``prob`` (Taichi must be initialised)."""
    import taichi as ti

    real = ti.f64 if precision == "f64" else ti.f32
    npreal = np.float64 if precision == "f64" else np.float32
    n, l = prob.n, prob.l
    v2 = ti.types.vector(2, real)

    def arr(values: np.ndarray, dtype, shape) -> object:
        a = ti.ndarray(dtype, shape=shape)
        a.from_numpy(np.ascontiguousarray(values))
        return a

    par, ipar = scalar_params(prob)
    epar = np.stack([prob.delta**2, prob.h_lo, prob.h_hi, prob.k_edge * np.ones(l),
                     prob.h_hi / prob.h_lo], axis=1).astype(npreal)
    state0 = {
        "phi": prob.phi0, "q": prob.q0, "dq": prob.dq0,
        "x1": prob.xhat0[:, 0], "x2": prob.xhat0[:, 1], "x3": prob.xhat0[:, 2],
    }
    states = {k: arr(np.broadcast_to(v, (3, n, 2)).astype(npreal), v2, (3, n))
              for k, v in state0.items()}
    return EngineArrays(
        ends=arr(prob.edges.astype(np.int32), ti.types.vector(2, ti.i32), (l,)),
        epar=arr(epar, ti.types.vector(5, real), (l,)),
        offs=arr(prob.csr_offsets.astype(np.int32), ti.i32, (n + 1,)),
        inc_e=arr(prob.csr_edges.astype(np.int32), ti.i32, (2 * l,)),
        inc_s=arr(prob.csr_signs.astype(npreal), real, (2 * l,)),
        theta=arr(prob.theta.astype(npreal), ti.types.vector(5, real), (n,)),
        theta_hat=arr(prob.theta_hat.astype(npreal), ti.types.vector(5, real), (n,)),
        rho0=arr(prob.rho0_track.astype(npreal), v2, (n,)),
        vw=arr(prob.v_weight.astype(npreal), real, (n,)),
        cpsi=arr(np.stack([np.cos(prob.psi), np.sin(prob.psi)], 1).astype(npreal), v2, (n,)),
        par=arr(par.astype(npreal), real, (N_PAR,)),
        ipar=arr(ipar, ti.i32, (N_IPAR,)),
        **states,
        force=arr(np.zeros((l, 2), npreal), v2, (l,)),
        edge_out=arr(np.zeros((l, 4), npreal), ti.types.vector(4, real), (l,)),
        edge_rec=arr(np.zeros((l, EDGE_REC), npreal), real, (l, EDGE_REC)),
        agent_rec=arr(np.zeros((n, AGENT_REC), npreal), real, (n, AGENT_REC)),
        status=arr(status_init(), ti.i32, (N_STATUS,)),
    )
