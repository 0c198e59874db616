"""The metrics of docs/model.md §5.1, accumulated frame by frame (streaming, any length).

Definitions (every minimum / maximum is over all recorded samples):

- ``generator_margin``: min over edges of min((Λ + h̲)/h̲, (h̄ − Λ)/h̄), Λ = ϖ/ϱ_ij —
  1 at the funnel's centre, 0 on its boundary (claim 1).
- ``distance_min`` / ``distance_max``: extreme edge lengths (m); ``collision_clearance`` =
  min (‖φ_i − φ_j‖ − r_ij) and ``connectivity_clearance`` = min (R_ij − ‖φ_i − φ_j‖) over
  edges (claim 2).
- ``pair_clearance``: min over *all* agent pairs (neighbours or not) of
  ‖φ_i − φ_j‖ − (r_i + r_j) (m), with the pair and time; the paper's guarantee covers
  edges only, so this is reported, not required. Computed up to ``metrics.pair_limit``
  agents (+inf above it).
- ``tracking_margin``: min over agents and joints of 1 − |s|/ϱ_i (claim 3), s of the
  paper's errors [D7], built on the estimate x̂; ``true_tracking_margin`` the same for the
  surface of the true errors, (q̇ − ς) + λ (q − φ).
- ``observer_settle``: [3, n] time (s) after which max over joints of |x̂_k − x_k| stays
  below ``metrics.observer_tol[k]`` to the end (NaN if it never does) (claim 4).
- ``sigma_peak`` = max ‖ς_i‖ (m/s), ``tau_peak`` = max |τ| (N·m) (claim 5).
- ``formation_error_final`` = max_e |‖φ_i − φ_j‖ − Δ_ij| and ``tracking_error_final`` =
  max |q_i − φ_i| at the last sample, with the times after which each stays below its
  tolerance (claim 6); ``estimate_error_final`` / ``estimate_settle`` the same for the
  paper's own tracking error e_1 = x̂_1 − φ (§3.2.2 of the paper, [D7]), with the tracking
  tolerance.
- ``generator_fails_at``, ``collision_at``, ``disconnection_at``, ``tracking_fails_at``: the
  first sample (s) at which claims 5.1, 5.2 and 5.3 fail on the true quantities (NaN:
  never). Exact links stop a run where 5.1 or 5.3 fails; sampled links guard each agent's
  own view instead, so the true funnel can be left and the run go on [D12].
- Sampled links [D12]: ``view_margin`` the smallest own-view margin (as
  ``generator_margin``, on each agent's view φ_i − φ̃_ij) with (time, directed edge),
  ``view_disagreement`` the largest |ϖ^(i) − ϖ^(j)| between an edge's two views (m²),
  ``messages_lost`` / ``messages_cut`` the totals so far.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .frames import Frame
from .model.controller import surface, tracking_margin
from .model.generator import generator_margin
from .problem import Problem


def _as_field(current: object, stored: np.ndarray) -> object:
    """A checkpointed float array ``stored`` as the type of the `Metrics` field whose
    value is ``current`` (a (time, index, …) tuple, an array, an int or a float)."""
    flat = np.asarray(stored, dtype=float).ravel()
    if isinstance(current, tuple):
        return tuple(float(v) if i == 0 else int(v) for i, v in enumerate(flat))
    if isinstance(current, np.ndarray):
        return flat.reshape(np.shape(current)).copy()
    if isinstance(current, int):
        return int(flat[0])
    return float(flat[0])


def _last_time(t: np.ndarray, bad: np.ndarray, before: float) -> float:
    """The last of times ``t`` [B] where ``bad`` [B] holds, else ``before``."""
    hits = np.flatnonzero(bad)
    return float(t[hits[-1]]) if hits.size else before


#: Up to this many agents the all-pairs clearance is vectorised over a batch of frames.
PAIRS_BATCHED = 32


@dataclass
class Metrics:
    """Result of `MetricsAccumulator.result`; scalars unless noted."""

    samples: int = 0
    t_last: float = 0.0
    generator_margin: float = np.inf
    generator_margin_at: tuple[float, int] = (np.nan, -1)  #: (time, edge)
    distance_min: float = np.inf
    distance_max: float = -np.inf
    collision_clearance: float = np.inf
    connectivity_clearance: float = np.inf
    pair_clearance: float = np.inf
    pair_clearance_at: tuple[float, int, int] = (np.nan, -1, -1)  #: (time, i, j)
    tracking_margin: float = np.inf
    tracking_margin_at: tuple[float, int, int] = (np.nan, -1, -1)  #: (time, agent, joint)
    observer_settle: np.ndarray = field(default_factory=lambda: np.zeros((3, 0)))  #: [3, n]
    observer_error_final: np.ndarray = field(default_factory=lambda: np.zeros(3))  #: [3]
    sigma_peak: float = 0.0
    tau_peak: float = 0.0
    formation_error_final: float = np.nan
    formation_settle: float = np.nan
    tracking_error_final: float = np.nan
    tracking_settle: float = np.nan
    true_tracking_margin: float = np.inf
    true_tracking_margin_at: tuple[float, int, int] = (np.nan, -1, -1)  #: (time, agent, joint)
    estimate_error_final: float = np.nan
    estimate_settle: float = np.nan
    #: sampled links [D12]: the smallest own-view margin (the generator's, on each agent's
    #: view of each edge) with (time, directed edge 2e + end), the largest disagreement
    #: |ϖ^(i) − ϖ^(j)| between an edge's two views (m²), and the messages lost and cut
    view_margin: float = np.inf
    view_margin_at: tuple[float, int] = (np.nan, -1)
    view_disagreement: float = 0.0
    messages_lost: float = 0.0
    messages_cut: float = 0.0
    #: the first sample (s) at which each claim fails on the true quantities (NaN: never):
    #: 5.1 the generator funnel, 5.2 collision (d ≤ r_ij) and disconnection (d ≥ R_ij),
    #: 5.3 the tracking funnel
    generator_fails_at: float = np.nan
    collision_at: float = np.nan
    disconnection_at: float = np.nan
    tracking_fails_at: float = np.nan

    def as_dict(self) -> dict[str, float | list]:
        """Plain dict (lists for arrays), for HDF5 attributes and JSON."""
        out: dict[str, float | list] = {}
        for key, value in self.__dict__.items():
            if isinstance(value, np.ndarray):
                out[key] = value.tolist()
            elif isinstance(value, tuple):
                out[key] = [float(v) for v in value]
            else:
                out[key] = float(value) if not isinstance(value, int) else value
        return out

    def timeline_rows(self) -> list[tuple[str, str, str]]:
        """Rows (what, metric, value) the claims table does not hold: when each guarantee
        first failed, and the sampled links' rows [D12] (none for exact links)."""
        return [
            ("first failure", "5.1 / 5.2 collision / 5.2 connectivity / 5.3",
             " / ".join(_t(v) for v in (self.generator_fails_at, self.collision_at,
                                         self.disconnection_at, self.tracking_fails_at))),
            *self._link_rows(),
        ]

    def _link_rows(self) -> list[tuple[str, str, str]]:
        """The sampled links' rows [D12], none for exact links."""
        if not np.isfinite(self.view_margin):
            return []
        t_v, c_v = self.view_margin_at
        return [
            ("links: own views", "min relative margin",
             f"{self.view_margin:.4g} (directed edge {c_v}, t={t_v:.3g})"),
            ("links: disagreement", "max |varpi_i - varpi_j|", f"{self.view_disagreement:.4g} m^2"),
            ("links: messages", "lost / cut by range",
             f"{self.messages_lost:.0f} / {self.messages_cut:.0f}"),
        ]


def _t(value: float) -> str:
    return "never" if np.isnan(value) else f"{value:.4g} s"


#: Per-sample summaries recorded for every sample whatever the decimation: name → shape.
SUMMARY: dict[str, tuple[int, ...]] = {
    "generator_margin_min": (),  # min relative generator funnel margin over edges
    "tracking_margin_min": (),  # min 1 − |s|/ϱ over agents and joints
    "formation_error_max": (),  # max |‖φ_i − φ_j‖ − Δ_ij| (m)
    "tracking_error_max": (),  # max |q − φ| (rad)
    "observer_error_max": (3,),  # max |x̂_k − x_k| per state k
    "observer_within_tol": (3,),  # agents with |x̂_k − x_k| < observer_tol[k]
}

#: `Metrics` fields carried by a checkpoint (observer_settle is derived at `result`).
_STATE_FIELDS = (
    "samples", "t_last", "generator_margin", "generator_margin_at", "distance_min",
    "distance_max", "collision_clearance", "connectivity_clearance", "pair_clearance",
    "pair_clearance_at", "tracking_margin", "tracking_margin_at", "observer_error_final",
    "sigma_peak", "tau_peak", "formation_error_final", "tracking_error_final",
)
#: Fields added after the first checkpoints were written: a checkpoint of the fixed
#: layout (format 2) holds them after the last-bad times, NaN where it predates them.
_LATER_FIELDS = ("true_tracking_margin", "true_tracking_margin_at", "estimate_error_final",
                 "view_margin", "view_margin_at", "view_disagreement", "messages_lost",
                 "messages_cut", "generator_fails_at", "collision_at", "disconnection_at",
                 "tracking_fails_at")
#: The accumulator's own "last sample above tolerance" times (s), beside the fields.
_LAST_BAD = ("last_bad_form", "last_bad_track", "last_bad_est")


def state_shapes(n: int) -> dict[str, tuple[int, ...]]:
    """The shape of each named array of `MetricsAccumulator.state` for ``n`` agents: what a
    checkpoint allocates before the run (nothing can be created in SWMR mode)."""
    blank = Metrics()
    shapes = {name: np.shape(getattr(blank, name)) for name in _STATE_FIELDS + _LATER_FIELDS}
    shapes.update({name: () for name in _LAST_BAD})
    shapes["last_bad_obs"] = (3, n)
    return shapes


def _from_fixed_layout(flat: np.ndarray, last_bad_obs: np.ndarray) -> dict[str, np.ndarray]:
    """The named state held by a checkpoint of the fixed layout (``metrics_scalars`` and
    ``last_bad_obs``, format 2): the fields in order, then the later ones unless NaN."""
    shapes = state_shapes(last_bad_obs.shape[1])
    state: dict[str, np.ndarray] = {"last_bad_obs": last_bad_obs}
    blocks = ([*_STATE_FIELDS, "last_bad_form", "last_bad_track"],
              [*_LATER_FIELDS, "last_bad_est"])
    k = 0
    for block in blocks:
        if k >= flat.size or np.isnan(flat[k]):
            break  # an older checkpoint: the later metrics are not in it
        for name in block:
            size = int(np.prod(shapes[name]))
            state[name] = flat[k : k + size].reshape(shapes[name])
            k += size
    return state


class MetricsAccumulator:
    """Feed frames in time order with `add`; `result` gives the `Metrics` so far."""

    def __init__(self, prob: Problem) -> None:
        self.prob = prob
        self.m = Metrics(observer_settle=np.zeros((3, prob.n)))
        self._last_bad_obs = np.full((3, prob.n), -np.inf)  # time of last sample above tol
        self._last_bad_form = -np.inf
        self._last_bad_track = -np.inf
        self._last_bad_est = -np.inf
        self._times: list[float] = []
        mc = prob.metrics_config
        self._obs_tol = np.asarray(mc.observer_tol)[:, None]
        self._form_tol = mc.formation_tol
        self._track_tol = mc.tracking_tol
        self._pairs = prob.n <= mc.pair_limit
        self._r_i = prob.generator.safety_radius

    def add(self, f: Frame) -> dict[str, np.ndarray]:
        """Account for one frame; returns its per-sample summary (see `SUMMARY`)."""
        return self.add_batch([f])[0]

    def add_batch(self, frames: list[Frame]) -> list[dict[str, np.ndarray]]:
        """Account for consecutive frames at once (the same result as `add` on each in turn,
        vectorised over the B frames); returns their per-sample summaries."""
        p, m = self.prob, self.m
        t = np.array([f.time for f in frames])  # [B]
        stack = {name: np.stack([getattr(f, name) for f in frames])
                 for name in ("edge_varpi", "edge_dist", "s", "rho", "xhat", "q", "dq", "x3",
                              "sigma", "tau", "phi")}
        rho_gen = np.array([f.rho_gen for f in frames])
        rows = np.arange(len(frames))
        rel = generator_margin(stack["edge_varpi"] / rho_gen[:, None], p.edges)  # [B, l]
        e_min = np.argmin(rel, axis=1)
        rel_min = rel[rows, e_min]
        d = stack["edge_dist"]  # [B, l]
        d_lo, d_hi = d.min(axis=1), d.max(axis=1)
        coll = (d - p.edges.r).min(axis=1)
        conn = (p.edges.R - d).min(axis=1)
        trk = tracking_margin(stack["s"], stack["rho"]).reshape(len(frames), -1)  # [B, n m]
        k_min = np.argmin(trk, axis=1)
        trk_min = trk[rows, k_min]
        truth = np.stack([stack["q"], stack["dq"], stack["x3"]], axis=2)  # [B, n, 3, 2]
        err = np.abs(stack["xhat"] - truth).max(axis=3).transpose(0, 2, 1)  # [B, 3, n]
        above = err >= self._obs_tol[None]
        sigma_pk = np.sqrt((stack["sigma"] ** 2).sum(2)).max(axis=1)
        tau_pk = np.abs(stack["tau"]).reshape(len(frames), -1).max(axis=1)
        form = np.abs(d - p.edges.delta).max(axis=1)
        track = np.abs(stack["q"] - stack["phi"]).reshape(len(frames), -1).max(axis=1)
        est = np.abs(stack["xhat"][:, :, 0] - stack["phi"]).reshape(len(frames), -1).max(axis=1)
        s_true = surface(stack["phi"], stack["sigma"], stack["q"], stack["dq"], p.controller.lam)
        true = tracking_margin(s_true, stack["rho"]).reshape(len(frames), -1)  # [B, n m]
        kt_min = np.argmin(true, axis=1)
        true_min = true[rows, kt_min]
        none = np.full(len(frames), -1)
        pairs = (self._pair_clearances(stack["phi"]) if self._pairs
                 else (np.full(len(frames), np.inf), none, none))
        # the running extrema: a strict improvement at the batch's first minimum is the one
        # frame-by-frame accounting makes; "last bad" times are the batch's last such frame
        self._improve("generator_margin", rel_min, lambda b: (t[b], int(e_min[b])))
        joints = self.prob.dims.m  # a flat joint index is m · agent + joint
        self._improve("tracking_margin", trk_min,
                      lambda b: (t[b], *divmod(int(k_min[b]), joints)))
        self._improve("true_tracking_margin", true_min,
                      lambda b: (t[b], *divmod(int(kt_min[b]), joints)))
        self._improve("pair_clearance", pairs[0], lambda b: (t[b], int(pairs[1][b]),
                                                             int(pairs[2][b])))
        m.samples += len(frames)
        m.t_last = float(t[-1])
        m.distance_min = min(m.distance_min, float(d_lo.min()))
        m.distance_max = max(m.distance_max, float(d_hi.max()))
        m.collision_clearance = min(m.collision_clearance, float(coll.min()))
        m.connectivity_clearance = min(m.connectivity_clearance, float(conn.min()))
        m.sigma_peak = max(m.sigma_peak, float(sigma_pk.max()))
        m.tau_peak = max(m.tau_peak, float(tau_pk.max()))
        self._last_bad_est = _last_time(t, est >= self._track_tol, self._last_bad_est)
        self._last_bad_form = _last_time(t, form >= self._form_tol, self._last_bad_form)
        self._last_bad_track = _last_time(t, track >= self._track_tol, self._last_bad_track)
        hit = above.any(axis=0)  # [3, n]: the last frame above tolerance, per (k, agent)
        last = len(frames) - 1 - np.argmax(above[::-1], axis=0)
        self._last_bad_obs[hit] = t[last[hit]]
        self._times.extend(t.tolist())
        obs_max = err.max(axis=2)  # [B, 3]
        within = (~above).sum(axis=2).astype(np.float64)  # [B, 3]
        out = [{
            "generator_margin_min": np.float64(rel_min[b]),
            "tracking_margin_min": np.float64(trk_min[b]),
            "formation_error_max": np.float64(form[b]),
            "tracking_error_max": np.float64(track[b]),
            "observer_error_max": obs_max[b],
            "observer_within_tol": within[b],
        } for b in range(len(frames))]
        self._first_failures(t, rel_min, coll, conn, trk_min)
        if frames[0].edge_views is not None:
            self._links(frames, t, rho_gen)
        m.observer_error_final = err[-1].max(axis=1)
        m.formation_error_final, m.tracking_error_final = float(form[-1]), float(track[-1])
        m.estimate_error_final = float(est[-1])
        return out

    def _first_failures(self, t: np.ndarray, *margins: np.ndarray) -> None:
        """The first time each claim's margin [B] (generator, collision, connectivity,
        tracking) is not positive, where not yet found."""
        names = ("generator_fails_at", "collision_at", "disconnection_at", "tracking_fails_at")
        for name, margin in zip(names, margins, strict=True):
            bad = np.flatnonzero(~(margin > 0))
            if bad.size and np.isnan(getattr(self.m, name)):
                setattr(self.m, name, float(t[bad[0]]))

    def _links(self, frames: list[Frame], t: np.ndarray, rho_gen: np.ndarray) -> None:
        """Sampled links' metrics [D12] of a batch: own-view margins, disagreement, counts."""
        views = np.stack([f.edge_views for f in frames])  # [B, l, 2]
        rel = np.stack([generator_margin(views[..., k] / rho_gen[:, None], self.prob.edges)
                        for k in range(2)], axis=2).reshape(len(frames), -1)  # [B, 2l]
        c_min = np.argmin(rel, axis=1)
        self._improve("view_margin", rel[np.arange(len(frames)), c_min],
                      lambda b: (t[b], int(c_min[b])))
        gap = np.abs(views[..., 0] - views[..., 1]).max()
        self.m.view_disagreement = max(self.m.view_disagreement, float(gap))
        lost, cut = frames[-1].messages.sum(axis=0)
        self.m.messages_lost, self.m.messages_cut = float(lost), float(cut)

    def _improve(self, name: str, values: np.ndarray, where) -> None:
        """Lower metric ``name`` to the batch's smallest of ``values`` [B] if strictly
        smaller, with ``name + "_at"`` = ``where(b)`` of its first frame b."""
        b = int(np.argmin(values))
        if values[b] < getattr(self.m, name):
            setattr(self.m, name, float(values[b]))
            at = where(b)
            setattr(self.m, f"{name}_at", (float(at[0]), *at[1:]))

    # -- checkpoints: the whole accumulator as arrays, restored bit for bit

    def state(self) -> dict[str, np.ndarray]:
        """Everything `restore` needs, by name (`state_shapes`), as float64 arrays; the
        sample times come from the file."""
        out = {name: np.asarray(getattr(self.m, name), dtype=float)
               for name in _STATE_FIELDS + _LATER_FIELDS}
        out.update({name: np.float64(getattr(self, f"_{name}")) for name in _LAST_BAD})
        out["last_bad_obs"] = self._last_bad_obs.copy()
        return out

    def restore(self, state: dict[str, np.ndarray], times: np.ndarray) -> None:
        """Continue from `state` (by name; or a checkpoint's fixed layout, ``scalars`` and
        ``last_bad_obs``) after the samples at ``times``."""
        if "scalars" in state:
            state = _from_fixed_layout(np.asarray(state["scalars"], dtype=float),
                                       np.asarray(state["last_bad_obs"], dtype=float))
        for name in _STATE_FIELDS + _LATER_FIELDS:
            if name in state:  # a later field missing: it covers the samples after it only
                setattr(self.m, name, _as_field(getattr(self.m, name), state[name]))
        for name in _LAST_BAD:
            setattr(self, f"_{name}", float(state[name]) if name in state
                    else float(times[-1]) if len(times) else -np.inf)
        self._last_bad_obs = np.asarray(state["last_bad_obs"], dtype=float).copy()
        self._times = [float(t) for t in times]

    def _pair_clearances(self, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`_pair_clearance` of each of B frames' positions ``phi`` [B, n, 2]: the clearances
        [B] and the pairs' agents i < j [B] each; vectorised over the frames for small n."""
        b, n = phi.shape[:2]
        if n > PAIRS_BATCHED:
            found = [self._pair_clearance(p) for p in phi]
            return tuple(np.array([f[k] for f in found]) for k in range(3))
        diff = phi[:, :, None, :] - phi[:, None, :, :]  # [B, n, n, 2]
        gap = np.sqrt((diff**2).sum(-1)) - (self._r_i[:, None] + self._r_i[None, :])
        gap[:, np.arange(n), np.arange(n)] = np.inf
        k = np.argmin(gap.reshape(b, -1), axis=1)
        return gap.reshape(b, -1)[np.arange(b), k], k // n, k % n

    def _pair_clearance(self, phi: np.ndarray) -> tuple[float, int, int]:
        """Smallest ‖φ_i − φ_j‖ − (r_i + r_j) over all pairs, and the pair."""
        n = phi.shape[0]
        if n <= 512:
            diff = phi[:, None, :] - phi[None, :, :]
            gap = np.sqrt((diff**2).sum(-1)) - (self._r_i[:, None] + self._r_i[None, :])
            gap[np.arange(n), np.arange(n)] = np.inf
            k = int(np.argmin(gap))
            return float(gap.flat[k]), k // n, k % n
        # Large n: the nearest neighbour of each agent, by a k-d tree (exact for equal radii)
        r = self._r_i
        tree = cKDTree(phi)
        dist, idx = tree.query(phi, k=2)
        gap = dist[:, 1] - (r + r[idx[:, 1]])
        k = int(np.argmin(gap))
        best, (i, j) = float(gap[k]), sorted((k, int(idx[k, 1])))
        if r.min() == r.max():
            return best, i, j
        # unequal radii: a pair with less clearance than ``best`` is closer than best + 2 r_max
        pairs = tree.query_pairs(best + 2.0 * float(r.max()), output_type="ndarray")
        if pairs.size:
            a, b = pairs[:, 0], pairs[:, 1]
            gaps = np.linalg.norm(phi[a] - phi[b], axis=1) - (r[a] + r[b])
            k = int(np.argmin(gaps))
            if gaps[k] < best:
                best, (i, j) = float(gaps[k]), sorted((int(a[k]), int(b[k])))
        return best, i, j

    def result(self) -> Metrics:
        """The metrics of the frames added so far."""
        m = self.m
        times = np.asarray(self._times)
        m.observer_settle = settle_times(self._last_bad_obs, times)
        m.formation_settle = float(settle_times(np.array(self._last_bad_form), times))
        m.tracking_settle = float(settle_times(np.array(self._last_bad_track), times))
        m.estimate_settle = float(settle_times(np.array(self._last_bad_est), times))
        return m


def settle_times(last_bad: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Settling time from the time of the last sample above tolerance (same shape).

    −inf (never above) → the first sample time; the last sample → NaN (not settled);
    otherwise the sample right after the last bad one.
    """
    if times.size == 0:
        return np.full(np.shape(last_bad), np.nan)
    idx = np.searchsorted(times, last_bad, side="right")
    out = np.where(idx < times.size, times[np.minimum(idx, times.size - 1)], np.nan)
    return np.where(np.isneginf(last_bad), times[0], out)


def settle_time(times: np.ndarray, values: np.ndarray, tol: float) -> float:
    """First time after which ``values`` [T] stay below ``tol`` to the end (NaN if the
    last sample is not below; a NaN value counts as not below)."""
    above = np.nonzero(~(np.asarray(values) < tol))[0]
    last_bad = times[above[-1]] if above.size else -np.inf
    return float(settle_times(np.array(last_bad), np.asarray(times)))


def describe_settle(row: np.ndarray) -> str:
    """Worst settling time of a row of agents as text: "1.09 s", or "never (k of n agents)"."""
    if row.size == 0:
        return "n/a"
    never = int(np.isnan(row).sum())
    if never:
        return f"never ({never} of {row.size} agents)"
    return f"{row.max():.4g} s"
