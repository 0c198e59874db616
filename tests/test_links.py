"""Sampled links [D12] (docs/model.md §9.4): each agent's own views of its edges, on both
executors; the losses drawn alike; the link state resumed bit for bit; off, today's
kernels; bad keys refused by name."""

from __future__ import annotations

import numpy as np
import pytest

from engine import build_problem, load_scenario
from engine.errors import ScenarioError
from engine.executors.schedule import scheme
from engine.runner import simulate

from .conftest import (
    assert_resumes_bit_for_bit,
    assert_same_bits_for_threads_and_modes,
    paper_problem,
)

FINE = {"run.dt_max": 1e-4}
#: Each item alone (with a send period), over 2 s. Zero-order holds leave the tracking
#: funnel after about 3 s at these periods (docs/model.md §9.4); the bursts do inside the
#: horizon, so that case compares two runs that stop. The periods do not divide the
#: samples' 10 ms: with no delay, a sample on a send instant sees views equal to the truth.
ITEMS = {
    "period": {"comms.period": 0.003},
    "delay": {"comms.period": 0.003, "comms.delay": 0.005},
    "first-order hold": {"comms.period": 0.0015, "comms.hold": "first"},
    "loss": {"comms.period": 0.003, "comms.loss": 0.2},
    "bursts": {"comms.period": 0.003, "comms.loss": 0.2, "comms.burst": 3.0},
    "range and random delays": {"comms.period": 0.003, "comms.delay_max": 0.01,
                                "comms.range_cut": True},
    "send phases": {"comms.period": 0.003, "comms.phase": True},
    "phases, delay and loss": {"comms.period": 0.003, "comms.phase": True,
                               "comms.delay": 0.0042, "comms.loss": 0.2},
    # the IMEX Module II, whose step starts where an arrival's jump of ς leaves it
    "IMEX, delay": {"comms.period": 0.003, "comms.delay": 0.005, "run.arm_scheme": "ars443"},
    "IMEX, first-order hold and loss": {"comms.period": 0.0015, "comms.hold": "first",
                                        "comms.loss": 0.2, "run.arm_scheme": "ars443"},
    # continuous links (no period): φ_j(t − τ) from the engine's history, the reference's past
    "continuous delay": {"comms.delay": 0.005},
    "continuous random delays": {"comms.delay": 0.002, "comms.delay_max": 0.012},
}


def _agree(overrides: dict, t_end: float = 2.0, tol: float = 1e-6) -> dict:
    """Both executors' runs of the paper's case with ``overrides``: φ, q, x̂, the own views
    and the message counts agree sample by sample (φ, q, x̂ within ``tol``); a run that
    stops stops on both, at the same place and time (to one engine step)."""
    prob = paper_problem({**overrides, **FINE}, t_end=t_end, sample_dt=0.01)
    runs = {b: simulate(prob, b, keep_frames=True) for b in ("reference", "taichi")}
    ref, eng = runs["reference"], runs["taichi"]
    assert (ref.failure is None) == (eng.failure is None), (ref.failure, eng.failure)
    if eng.failure is not None:
        assert (ref.failure.kind, ref.failure.agent, ref.failure.joint, ref.failure.edge) == (
            eng.failure.kind, eng.failure.agent, eng.failure.joint, eng.failure.edge)
        assert abs(ref.failure.time - eng.failure.time) <= 1e-4 + 1e-9
    by_time = {round(f.time * 1e6): f for f in eng.frames}
    pairs = [(a, by_time[round(a.time * 1e6)]) for a in ref.frames if round(a.time * 1e6)
             in by_time]
    assert len(pairs) >= min(len(ref.frames), len(eng.frames)) - 1 > 0
    for a, b in pairs:
        for name in ("phi", "q", "xhat"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=tol,
                                       err_msg=f"{name} at t = {a.time}")
        np.testing.assert_allclose(b.edge_views, a.edge_views, rtol=0, atol=tol)
        np.testing.assert_array_equal(b.messages, a.messages)  # the same losses, bit for bit
    return runs


@pytest.mark.parametrize("item", list(ITEMS))
def test_engine_matches_the_reference_with_each_link_item(item):
    runs = _agree(ITEMS[item])
    last = runs["taichi"].frames[-1]
    views = last.edge_views
    assert views is not None and np.abs(views[:, 0] - views[:, 1]).max() > 1e-9  # disagree
    plain = simulate(paper_problem(FINE, t_end=0.5, sample_dt=0.01), "taichi", keep_frames=True)
    assert not np.allclose(plain.frames[-1].phi, runs["taichi"].frames[50].phi, rtol=0,
                           atol=1e-9)
    lost = last.messages[:, 0].sum()
    if ITEMS[item].get("comms.loss"):
        assert lost > 0
    else:
        assert lost == 0


def test_zero_order_holds_leave_the_tracking_funnel_at_an_arrival():
    """ς jumps when a view does (docs/model.md §9.4): both executors stop at the same
    arrival instant. Near it the loop stiffens (x̂ 1.3e-6 apart at t = 0.84 s): 1e-5."""
    runs = _agree({"comms.period": 0.01, "comms.loss": 0.3}, t_end=1.2, tol=1e-5)
    f = runs["taichi"].failure
    assert f is not None and f.kind == "tracking funnel"
    assert abs(f.time / 0.01 - round(f.time / 0.01)) < 1e-6  # on a send instant
    for run in runs.values():  # the jump's, named so, not the explicit step's (no ars443)
        assert run.failure.detail.startswith("at an arrival instant"), run.failure


def test_the_imex_step_stops_where_an_arrival_puts_its_start_outside_the_funnel():
    """ARS(4,4,3)'s implicit stages cannot cross the tracking funnel, but ς jumps at an
    arrival, and s with it (docs/model.md §7.2). With 2 ms zero-order links delayed 5 ms the
    reference leaves the funnel at an arrival near 3.47 s; the IMEX step must stop at an
    arrival too, not pull the jumped state back in (it ran on to the horizon when it
    checked only its new state)."""
    keys = {"comms.period": 0.002, "comms.delay": 0.005, **FINE}
    ref = simulate(paper_problem(keys, t_end=3.6, sample_dt=0.01), "reference").failure
    eng = simulate(paper_problem({**keys, "run.arm_scheme": "ars443"}, t_end=3.6,
                                 sample_dt=0.01), "taichi").failure
    assert ref is not None and eng is not None, (ref, eng)
    assert (eng.kind, eng.agent, eng.joint) == (ref.kind, ref.agent, ref.joint), (ref, eng)
    sends = (eng.time - 0.005) / 0.002  # the arrival of the send at this many periods
    assert abs(sends - round(sends)) < 1e-6, eng
    assert abs(eng.time - ref.time) <= 2 * 0.002 + 1e-9, (ref, eng)
    assert eng.detail.startswith("at an arrival instant"), eng  # the jump's, not a step's


def _links_after(prob, t: float, away: float = 0.0) -> dict:
    """The link state latched at time t (s): every tick from 0 to t latched in turn by the
    reference (`latch`), φ held at φ(0), agent 0 moved ``away`` (m) along the first axis."""
    from engine.executors.reference import latch
    from engine.state import State

    x = prob.initial
    phi = x.phi.copy()
    phi[0, 0] += away
    y, held = State(phi, x.q, x.dq, x.xhat).flat(), None
    with np.errstate(invalid="ignore"):  # away, agent 0's edges leave their funnels
        for tick in range(round(t / prob.time.dt) + 1):
            held = latch(prob, tick, y, held)
    return held.links


def test_the_arrival_hint_names_arrivals_to_the_failing_agent_only():
    """`arrival_hint` on 2 ms links delayed 5 ms: every message arrives at 5 + 2k ms, so
    those instants name the jump, a send instant (6 ms), a time between ticks and a
    continuous delay do not; the phases of `comms.phase` move the arrivals with them."""
    from engine.executors.base import arrival_hint

    prob = paper_problem({"comms.period": 0.002, "comms.delay": 0.005}, t_end=0.1)
    held = {t: _links_after(prob, t) for t in (0.004, 0.005, 0.006, 0.007, 0.011)}
    assert arrival_hint(prob, 0.004, 0, held[0.004]) == ""  # before the first arrival
    assert arrival_hint(prob, 0.007, 0, held[0.007]).startswith("at an arrival instant (agent ")
    assert arrival_hint(prob, 0.011, 3, held[0.011]).endswith("inside the funnel")
    assert arrival_hint(prob, 0.006, 0, held[0.006]) == ""
    assert arrival_hint(prob, 0.0070001, 0, held[0.007]) == ""
    continuous = paper_problem({"comms.delay": 0.005}, t_end=0.1)
    assert arrival_hint(continuous, 0.005, 0, {}) == ""
    # the state inside a step that ends on the arrival holds the older message: no jump yet
    assert arrival_hint(prob, 0.007, 0, held[0.006]) == ""
    # message 0 (sent at 0) brings back φ_j(0) under a zero hold; a first-order hold adds
    # (t − 0) ς_j(0), a jump, unless it arrives at 0 itself
    assert arrival_hint(prob, 0.005, 0, held[0.005]) == ""
    first = paper_problem({"comms.period": 0.002, "comms.delay": 0.005, "comms.hold": "first"},
                          t_end=0.1)
    assert arrival_hint(first, 0.005, 0, _links_after(first, 0.005)).startswith("at an arrival")
    at_once = paper_problem({"comms.period": 0.002, "comms.hold": "first"}, t_end=0.1)
    assert arrival_hint(at_once, 0.0, 0, _links_after(at_once, 0.0)) == ""
    assert arrival_hint(at_once, 0.002, 0, _links_after(at_once, 0.002)).startswith("at an")
    phased = paper_problem({"comms.period": 0.002, "comms.delay": 0.005, "comms.phase": True},
                           t_end=0.1)
    links, dt = phased.links, phased.time.dt
    ends = phased.edges.ends
    i, j = (int(a) for a in ends[0])  # directed edge 0: agent i's view of j
    tick = int(links.phase[j] + links.delay[0] + 3 * links.every)
    assert arrival_hint(phased, tick * dt, i, _links_after(phased, tick * dt)).startswith(
        "at an arrival instant (agent ")


@pytest.mark.parametrize(("keys", "away"), [({"comms.loss": 0.5}, 0.0),
                                            ({"comms.loss": 0.5, "comms.burst": 3.0}, 0.0),
                                            ({"comms.range_cut": True}, 100.0)],
                         ids=["loss", "bursts", "range cut"])
def test_the_arrival_hint_names_only_messages_delivered(keys, away):
    """A message lost or cut at its arrival leaves the view as it was, so ς and s do not
    jump: at each arrival instant the hint names the agent's delivered messages and says
    nothing where all of them were lost or cut (read from the latched link state, on which
    the counts of lost and cut messages agree). Under the range cut agent 0 stands 100 m
    away, beyond every R_ij, so its messages are cut and the others' delivered."""
    from engine.executors.base import arrival_hint
    from engine.model.links import arrivals_due, receivers_senders

    prob = paper_problem({"comms.period": 0.002, "comms.delay": 0.005, **keys}, t_end=0.1)
    holder, viewed = receivers_senders(prob.edges.ends)
    seen = {"delivered": 0, "dropped": 0}
    before = _links_after(prob, 0.005, away)
    for k in range(1, 13):
        tick = 50 + 20 * k  # the arrivals at 5 + 2k ms (k ≥ 1: message 0 does not jump)
        after = _links_after(prob, tick * prob.time.dt, away)
        due = arrivals_due(tick, prob.links, prob.edges.ends)
        dropped = (after["msg_lost"] + after["msg_cut"]) - (before["msg_lost"]
                                                             + before["msg_cut"])
        for agent in range(prob.n):
            mine = due[holder[due] == agent]
            kept = mine[after["view_time"][mine] != before["view_time"][mine]]
            assert len(kept) + dropped[agent] == len(mine), (tick, agent)
            hint = arrival_hint(prob, tick * prob.time.dt, agent, after)
            if len(kept):
                assert hint.startswith(f"at an arrival instant (agent {viewed[kept[0]]} to "
                                       f"agent {agent})"), (tick, agent, hint)
                seen["delivered"] += 1
            else:
                assert hint == "", (tick, agent, hint)
                seen["dropped"] += 1
        before = after
    assert seen["delivered"] and seen["dropped"], seen  # both cases met


def test_a_tracking_stop_says_the_first_cause_that_applies():
    """`tracking_hint`'s order: a digital controller's held input before an arrival's
    jump, the jump (on the latched state only) before saturation, saturation before the
    explicit step's cure (which a clipped run cannot take), and nothing on an implicit
    step that none of these explains."""
    from engine.executors.base import EXPLICIT_HINT, tracking_hint

    sampled = {"comms.period": 0.002, "comms.delay": 0.005}
    both = paper_problem({**sampled, "actuation.tau_max": 50.0}, t_end=0.1)
    held = _links_after(both, 0.007)
    assert tracking_hint(both, 0.007, 0, latched=held, explicit=True).startswith(
        "at an arrival instant")
    assert tracking_hint(both, 0.007, 0, latched=None, explicit=True).startswith(
        "τ clipped to ±actuation.tau_max = 50 N·m")
    digital = paper_problem({**sampled, "controller.sample_period": 0.001}, t_end=0.1)
    assert tracking_hint(digital, 0.007, 0, latched=held, explicit=True).startswith(
        "u and τ held for controller.sample_period = 0.001 s")
    plain = paper_problem({}, t_end=0.1)
    assert tracking_hint(plain, 0.007, 0, latched=None, explicit=True) == EXPLICIT_HINT
    assert tracking_hint(plain, 0.007, 0, latched=None, explicit=False) == ""


@pytest.mark.parametrize("mode", ["serial", "parallel"])
def test_a_stale_view_stops_the_run_at_its_arrival_instant(mode):
    """A first-order hold extrapolates a 0.1 s-old slope: agent 2's view of agent 3 leaves
    its funnel at the arrival at t = 2 s, which the engine finds in its latch (not in a
    step), in either mode. Both executors report that instant, the same culprit and the same
    ϖ (Module I alone: `MODULE_I_ALONE`; the reference's guard is at the instant too)."""
    from engine.analysis.robustness import MODULE_I_ALONE

    prob = paper_problem({"comms.period": 0.1, "comms.hold": "first", "run.dt_max": 1e-3,
                          "run.engine_mode": mode, **MODULE_I_ALONE}, t_end=2.5, sample_dt=0.01)
    ref, eng = (simulate(prob, b).failure for b in ("reference", "taichi"))
    assert ref is not None and ref.kind == "own view funnel" and ref.time == 2.0, ref
    assert eng == ref


def test_losses_are_counted_in_the_metrics_and_the_claims_table():
    res = simulate(paper_problem({"comms.period": 0.003, "comms.loss": 0.2, **FINE},
                                 t_end=0.5, sample_dt=0.01), "taichi")
    m = res.metrics
    expected = 0.2 * 2 * 5 * (0.5 // 0.003 + 1)  # p × directed edges × messages
    assert 0.6 * expected < m.messages_lost < 1.4 * expected
    assert m.messages_cut == 0 and m.view_disagreement > 0 and 0 < m.view_margin < 1
    rows = {r[0]: r for r in m.timeline_rows()}
    assert "links: messages" in rows and f"{m.messages_lost:.0f}" in rows["links: messages"][2]
    plain = simulate(paper_problem(FINE, t_end=0.5, sample_dt=0.01), "taichi").metrics
    assert not np.isfinite(plain.view_margin) and np.isnan(plain.tracking_fails_at)
    assert "links: messages" not in {r[0] for r in plain.timeline_rows()}


def test_a_checkpoint_between_sends_resumes_bit_for_bit(tmp_path):
    assert_resumes_bit_for_bit(tmp_path, [
        "paper", "--sample-dt", "0.001", "--checkpoint-every", "0.25",
        "--set", "comms.period=0.003", "--set", "comms.delay=0.004",
        "--set", "comms.loss=0.2", "--set", "comms.burst=2", "--set", "run.dt_max=1e-4"],
        t_cut=0.5, t_end=0.8)  # 0.5: mid-period


def test_one_and_two_threads_and_both_modes_lose_the_same_messages(tmp_path):
    assert_same_bits_for_threads_and_modes(tmp_path, "comms.period=0.001", "comms.loss=0.3",
                                           "comms.burst=2")


def test_off_the_links_are_exact_and_one_send_period_shares_the_step():
    from engine.executors.taichi.executor import TaichiExecutor

    prob = paper_problem(t_end=0.1)
    assert not prob.links.sampled and "view_phi" not in prob.initial.held
    assert type(TaichiExecutor(prob).variant.links).__name__ == "ExactLinksForm"
    linked = paper_problem({"comms.period": 0.002, "comms.delay": 0.0005}, t_end=0.1)
    assert linked.time.instant_every == 5 and not scheme(linked).substeps  # gcd 0.5 ms
    assert linked.links.ring == 1 and linked.initial.held["ring_phi"].shape == (1, 4, 2)
    three = paper_problem({"comms.period": 0.002, "comms.delay": 0.0045}, t_end=0.1)
    assert three.links.ring == 3  # message k read at its arrival, two sends later


@pytest.mark.parametrize(("overrides", "key"), [
    ({"comms.delay": 1e-4}, "comms.delay"),  # continuous: under two ticks
    ({"comms.delay": [0.01, 0.0, 0.01, 0.01, 0.01]}, "comms.delay"),  # … one edge instant
    ({"comms.delay": 0.01, "comms.delay_max": 0.005}, "comms.delay_max"),
    ({"comms.delay": 0.01, "comms.loss": 0.1}, "comms.loss"),
    ({"comms.loss": 0.1}, "comms.loss"),
    ({"comms.phase": True}, "comms.phase"),
    ({"comms.delay": 0.01, "comms.phase": True}, "comms.phase"),
    ({"comms.hold": "first"}, "comms.hold"),
    ({"comms.range_cut": True}, "comms.range_cut"),
    ({"comms.period": 1.5e-4}, "comms.period"),
    ({"comms.period": 0.01, "comms.delay": 2.5e-4}, "comms.delay"),
    ({"comms.period": 0.01, "comms.delay": [0.01, 0.02]}, "comms.delay"),
    ({"comms.period": 0.01, "comms.loss": 1.0}, "comms.loss"),
    ({"comms.period": 0.01, "comms.loss": 0.5, "comms.burst": 0.5}, "comms.burst"),
    ({"comms.period": 0.01, "comms.loss": 0.8, "comms.burst": 1.0}, "comms.burst"),
    ({"comms.period": 0.01, "comms.delay": 0.02, "comms.delay_max": 0.01}, "comms.delay_max"),
])
def test_bad_links_are_refused_by_name(overrides, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        paper_problem(overrides, t_end=0.1)


def test_continuous_links_read_the_history_the_numpy_form_reads():
    """Under continuous delayed links the engine's view is the cubic Hermite interpolant of
    the sender's history (`links.history_past`): at random histories and times, between
    entries, on one and before t = τ, every derivative equals the numpy model's."""
    from engine import model
    from engine.executors.taichi.executor import TaichiExecutor
    from engine.frames import STATE_NAMES
    from engine.state import LINK_NAMES

    prob = paper_problem({"comms.delay": [0.004, 0.006, 0.005, 0.0012, 0.009]}, t_end=0.1)
    links = prob.links
    assert links.continuous and links.every == 6 and links.ring == -(-90 // 6) + 3
    rng = np.random.default_rng(5)
    for t in (0.0011, 0.0475, 0.048, 0.09999):  # 0.048: the 1.2 ms edge's s on an entry
        held = {k: v.copy() for k, v in prob.initial.held.items()}
        held["ring_phi"] += rng.uniform(-0.05, 0.05, held["ring_phi"].shape)
        held["ring_sigma"] = rng.uniform(-0.5, 0.5, held["ring_sigma"].shape)
        x0 = prob.initial
        state = {**dict(zip(STATE_NAMES, (x0.phi, x0.q, x0.dq, *x0.xhat.swapaxes(0, 1)),
                            strict=True)), **{k: held[k] for k in LINK_NAMES}}
        engine = TaichiExecutor(prob, start=(0, state)).derivative(t)
        assert engine["status"][0] == 0, f"a guard fired at t = {t}"
        cl = model.closed_loop(t, x0.phi, x0.q, x0.dq, x0.xhat, prob, model.Latched(links=held))
        err = np.abs(engine["phi"] - cl.sigma).max()
        assert err < 1e-12, f"ς differs by {err:.3g} at t = {t}"
        assert np.abs(engine["xh2"] - cl.dxhat[:, 1]).max() < 1e-9


def test_a_checkpoint_mid_history_resumes_bit_for_bit(tmp_path):
    assert_resumes_bit_for_bit(tmp_path, [
        "paper", "--sample-dt", "0.001", "--checkpoint-every", "0.25",
        "--set", "comms.delay=0.0045", "--set", "comms.delay_max=0.011",
        "--set", "run.dt_max=1e-4"], t_cut=0.5, t_end=0.8)


def test_one_and_two_threads_and_both_modes_read_the_same_history(tmp_path):
    assert_same_bits_for_threads_and_modes(tmp_path, "comms.delay=0.002",
                                           "comms.delay_max=0.004")


def test_a_history_too_large_for_memory_is_refused_with_its_size():
    """The ring of a continuous link holds ⌈τ/T⌉ + 3 entries per agent: an hour's delay at
    T = 0.7 ms does not fit, and the refusal names the key and the bytes."""
    with pytest.raises(ScenarioError, match=r"comms\.delay = 3600.*GiB") as err:
        build_problem(load_scenario("strip", {"comms.delay": 3600.0, "graph.n": 2000,
                                              "run.t_end": 0.1}))
    assert "entries per agent" in str(err.value)


def test_send_phases_are_seeded_ticks_of_the_period_and_set_the_instants():
    """[D12]'s optional phase: p_j uniform on the ticks of [0, T_c), a function of the seed
    (stream "phase"), the same for both executors; agent j sends at k T_c + p_j, and the
    engine's instants fall on every send and arrival."""
    from engine.executors.reference import event_ticks

    def phases(seed):
        return paper_problem({"comms.period": 0.003, "comms.phase": True, "run.seed": seed},
                             t_end=0.1).links.phase

    p = phases(0)
    assert p.shape == (4,) and p.min() >= 0 and p.max() < 30 and len(set(p.tolist())) > 1
    assert np.array_equal(p, phases(0)) and not np.array_equal(p, phases(1))
    prob = paper_problem({"comms.period": 0.003, "comms.phase": True, "comms.delay": 0.0042},
                         t_end=0.1)
    ticks = set(event_ticks(prob).tolist())
    every = prob.time.instant_every
    assert all(t % every == 0 for t in ticks) and 0 in ticks
    for j in range(4):  # every send of agent j over the 1000 ticks is an instant
        assert {int(prob.links.phase[j]) + 30 * k for k in range(33)} <= ticks
    off = paper_problem({"comms.period": 0.003}, t_end=0.1)
    assert not off.links.phase.any() and off.time.instant_every == 30


def test_one_and_two_threads_and_both_modes_send_at_the_same_phases(tmp_path):
    assert_same_bits_for_threads_and_modes(tmp_path, "comms.period=0.002", "comms.phase=true",
                                           "comms.loss=0.2")


def test_the_run_file_keeps_the_own_views_and_the_message_counts(tmp_path):
    """What the guard and the metrics read under imperfect links is in the file: each
    recorded edge's two own views and each recorded agent's lost and cut counts, as the
    frames had them; exact links write neither."""
    import h5py

    prob = paper_problem({"comms.period": 0.003, "comms.loss": 0.3}, t_end=0.3)
    res = simulate(prob, "taichi", keep_frames=True, out=tmp_path / "links.h5")
    with h5py.File(tmp_path / "links.h5", "r") as f:
        views = f["observables/edges/own_view_squared_error/value"][()]
        counts = f["particles/virtual/messages_lost_cut/value"][()]
    np.testing.assert_array_equal(views, np.stack([fr.edge_views for fr in res.frames]))
    np.testing.assert_array_equal(counts, np.stack([fr.messages for fr in res.frames]))
    assert counts[-1, :, 0].sum() > 0 and views.shape == (len(res.frames), 5, 2)
    simulate(paper_problem(t_end=0.1), "taichi", out=tmp_path / "exact.h5")
    with h5py.File(tmp_path / "exact.h5", "r") as f:
        assert "observables/edges/own_view_squared_error" not in f
        assert "particles/virtual/messages_lost_cut" not in f


@pytest.mark.parametrize(("delays", "period"), [
    ([10], 5),  # half the delay and under the 7-tick cap, dividing it: t = τ ends a step
    ([40, 60], 5),  # the cap is 7: the largest divisor of gcd 20 under it
    ([13], 6),  # prime: no divisor near the bound, so the bound itself
    ([2], 1), ([3], 1),  # the shortest continuous delays
    ([1000], 5),  # long delays: 5 divides 1000 and is at least half the cap
])
def test_the_history_period_is_half_the_shortest_delay_at_most(delays, period):
    from engine.problem import history_period

    got = history_period(np.array(delays), 7e-4, 1e-4)
    assert got == period and 2 * got <= min(delays)
