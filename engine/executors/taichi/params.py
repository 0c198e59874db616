"""Named kernel data: one table of names for each packed array the kernels share.

A `Table` assigns each name an offset and a width. Its attributes (``REAL.dt``,
``AGENT_RECORD.xhat``) are plain Python ints, constants to the Taichi compiler. The host
fills an array with `Table.pack` and decodes one with `Table.unpack`, so the indices are
computed, written and read through the same table, never numbered by hand.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np


class Table:
    """Named columns (name → width) packed in declaration order."""

    def __init__(self, *columns: str | tuple[str, int]) -> None:
        self.widths: dict[str, int] = {}
        offset = 0
        for col in columns:
            name, width = (col, 1) if isinstance(col, str) else col
            if name in self.widths:
                raise ValueError(f"duplicate column {name!r}")
            self.widths[name] = width
            setattr(self, name, offset)
            offset += width
        self.size = offset  #: total width

    @property
    def names(self) -> tuple[str, ...]:
        """Column names in order."""
        return tuple(self.widths)

    def pack(self, values: dict[str, object], dtype: type = np.float64) -> np.ndarray:
        """[size] array of ``values`` (every column exactly once, each of its width)."""
        missing = set(self.widths) ^ set(values)
        if missing:
            raise KeyError(f"columns missing or unknown: {sorted(missing)}")
        out = np.zeros(self.size, dtype=dtype)
        for name, width in self.widths.items():
            off = getattr(self, name)
            out[off : off + width] = np.ravel(values[name])
        return out

    def unpack(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """Column name → rows[..., cols] (a copy) of an array whose last axis is the table."""
        return {name: rows[..., getattr(self, name) : getattr(self, name) + width].copy()
                for name, width in self.widths.items()}


def codes(*names: str) -> SimpleNamespace:
    """Named integer codes 0, 1, 2, … (attributes), and ``of(name)`` to look one up."""
    ns = SimpleNamespace(**{name: k for k, name in enumerate(names)})
    ns.of = lambda name: names.index(name)
    return ns


#: Real scalars of a run (`par`): solver tolerance, both funnels, gains, gravity, v0,
#: disturbance, actuator and sensor.
REAL = Table(
    "newton_tol",  # relative tolerance of the cascade's per-joint funnel solve
    "g_rho_inf", "g_decay", "g_t_f", "g_kappa",  # generator funnel ϱ_ij
    "t_rho_inf", "t_decay", "t_t_f", "t_kappa",  # tracking funnel ϱ_i (without ϱ_i0)
    "k", "lam",  # tracking gain k and surface gain λ
    "alpha1", "alpha2", "alpha3", "a",  # observer gains and exponent a = (β + 1)/2
    "grav", "gdir_x", "gdir_y", "gdir_z",  # |g| and its direction (serial chains)
    "v_amp", "v_freq",  # v0 = A_v [sin ω_v t, cos ω_v t]
    "d_amp", "d_omega", "d_step_time",  # disturbance [D5]
    "tau_max",  # the actuators' limit [D14] (read by a saturating actuator only)
    "noise", "quantum",  # the sensor's noise and rounding step [D13] (a sampled sensor only)
    "dt",  # the grid's tick (s): a sampling instant's time is its tick · dt
    "loss", "good_to_bad", "bad_to_good",  # sampled links' losses [D12]
)
#: Integer scalars of a run (`ipar`): which form or model each part uses (codes below).
INT = Table("g_form", "t_form", "d_model", "sig_kind", "feedforward",
            # the sampling instants: every instant_every ticks; the sensor's, the controller's
            # and the links' sends every so many ticks (0: none); the sends each agent keeps;
            # whether losses come in bursts, whether range cuts delivery, whether agents
            # send at phases of their own [D12, D13]
            "instant_every", "sense_every", "control_every", "link_every", "ring", "burst",
            "range_cut", "phased")

#: Performance forms, disturbance models, and how sig^a(ε) is evaluated: any a by
#: exp(a ln|ε|), a = 1, and the exponents of β = 0.5 (a = 3/4: √|ε| · √√|ε|) and β = 0
#: (a = 1/2: √|ε|) by square roots only.
FORM = codes("exponential", "finite_time")
DISTURBANCE = codes("none", "sine", "step")
SIG = codes("general", "linear", "three_quarter", "half")
FEEDFORWARD = codes("none", "gravity", "model")


def sig_kind(a: float) -> int:
    """`SIG` code of the observer exponent a."""
    return SIG.of({1.0: "linear", 0.75: "three_quarter", 0.5: "half"}.get(float(a), "general"))


#: Entries of the time-scalar vector every stage computes once (`blocks.time_scalars`):
#: ϱ_ij(t), E_track(t), v0 (two entries: A_v sin ω_v t, A_v cos ω_v t), A sin ωt, A cos ωt of
#: the disturbance, its step term, and t itself (sampled links' first-order hold).
TIME = Table("rho_g", "e_track", ("v0", 2), "d_sin", "d_cos", "d_step", "t")


def agent_record(d: int, m: int, links: bool = False) -> Table:
    """Columns of `agent_rec` per agent (a sample's outputs) for dimension d and m joints:
    φ, ς [d]; q, q̇ [m]; x̂ [3 m] (x̂_1, x̂_2, x̂_3 by joint); x_3, s, ϱ, u, τ [m]; under
    sampled ``links`` the messages to the agent lost and cut so far [2]."""
    cols = [("phi", d), ("sigma", d), ("q", m), ("dq", m), ("xhat", 3 * m), ("x3", m),
            ("s", m), ("rho", m), ("u", m), ("tau", m)]
    return Table(*cols, *([("messages", 2)] if links else []))


#: Columns of `edge_rec` per edge.
EDGE_RECORD = Table("edge_dist", "edge_varpi", ("edge_views", 2))

#: Slots of the in-kernel guard `status` (int32), its flags, and "no culprit yet". Besides the
#: failing step and loop (``stage``), ``arm_stage`` is the earliest stage of the cascade's
#: Module II step (in registers, inside one loop) that failed, and ``view`` the smallest
#: directed edge 2e + end whose own view left its funnel (sampled links, [D12]).
STATUS = Table("flags", "step", "edge", "joint", "agent", "stage", "samples", "arm_stage",
               "view")
FLAG = SimpleNamespace(generator=1, tracking=2, nonfinite=4, view=8)
NO_CULPRIT = 2**31 - 1


def status_init() -> np.ndarray:
    """Initial `status`: no flag, step −1, stage −1, no culprit, no sample recorded."""
    values = {name: NO_CULPRIT for name in STATUS.names}
    values.update(flags=0, step=-1, stage=-1, samples=0)
    return STATUS.pack(values, dtype=np.int32)
