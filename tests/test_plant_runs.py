"""Plants other than the paper's two-link closed form, run on both executors.

- The paper's case with its arms written as planar `serial` chains equals the `two_link`
  runs on each executor (the two forms are different arithmetic: equal to rounding).
- A four-agent case of `point_mass` agents: engine against reference over 20 s.
- Agent groups of different plants in one swarm (``arms.model`` a list, docs/model.md §8.3):
  engine against reference, and groups of one model equal to that model's run.
"""

from __future__ import annotations

import numpy as np
import pytest

from engine import build_problem, load_scenario
from engine.analysis.compare import validate
from engine.model.plants import PAPER_THETA
from engine.model.plants.serial import planar_two_link_row
from engine.runner import simulate

SERIAL_ROWS = [list(planar_two_link_row(th)) for th in PAPER_THETA]
FIELDS = ("phi", "q", "dq", "xhat", "tau", "s")


def _series(result, name: str) -> np.ndarray:
    return np.stack([getattr(f, name) for f in result.frames])


#: How close the two forms' runs must be: the engine steps on one fixed schedule, so only
#: rounding separates them (measured 2e-13 in τ); the reference's adaptive steps (rtol 1e-10)
#: are chosen anew from each form's arithmetic (measured 3e-9 in q).
FORM_TOL = {"taichi": 1e-11, "reference": 1e-7}


@pytest.mark.parametrize("backend", ["reference", "taichi"])
def test_serial_chains_equal_the_two_link_closed_form(backend):
    ov = {"run.t_end": 2.0, "run.sample_dt": 0.05}
    closed = simulate(build_problem(load_scenario("paper", ov)), backend=backend,
                      keep_frames=True)
    chain = simulate(build_problem(load_scenario(
        "paper", {**ov, "arms.model": "serial", "arms.theta": SERIAL_ROWS})), backend=backend,
        keep_frames=True)
    assert len(closed.frames) == len(chain.frames) == 41
    for name in FIELDS:
        a, b = _series(closed, name), _series(chain, name)
        err = np.abs(a - b).max() / (1.0 + np.abs(a).max())
        assert err < FORM_TOL[backend], f"{backend}: {name} differs by {err:.3g} (relative)"


def test_point_mass_agents_engine_matches_reference_over_20_s():
    """The reference by LSODA at the same tolerances (`run.method`, docs/model.md §7.1):
    as the funnels close the loop stiffens, and DOP853's steps are held by its stability
    bound (86 652 steps, 381 s on the development VM) where LSODA's are not (16 496 steps,
    67 s); the two references agree within 3.6e-9 in x̂ and 6e-10 in φ and q."""
    prob = build_problem(load_scenario("paper_point_mass", {"run.sample_dt": 0.05,
                                                            "run.method": "LSODA"}))
    assert prob.arms.plant.name == "point_mass" and prob.time.t_end == 20.0
    val = validate(prob)
    assert val.ok, [(d.name, d.max_abs) for d in val.differences]
    worst = {d.name: d.max_abs for d in val.differences}
    for name in ("phi", "q", "xhat"):
        assert worst[name] <= 1e-6, f"{name}: {worst[name]:.3g}"


#: The paper's case with its four agents in three groups of three plants (m = 2 each).
MIXED = {"arms.model": ["point_mass", "serial", "two_link"], "arms.group": [2, 0, 1, 2],
         "arms.theta": [[1.5], SERIAL_ROWS[1], list(PAPER_THETA[2])]}


def test_mixed_plants_engine_matches_reference():
    """Three plants in one swarm: both executors, 2 s (20 s: results/imperfect/agreement.md)."""
    prob = build_problem(load_scenario("paper", {**MIXED, "run.t_end": 2.0,
                                                 "run.sample_dt": 0.05}))
    assert prob.arms.plant.models == ("point_mass", "serial", "two_link")
    assert prob.arms.theta[:, 0].tolist() == [2.0, 0.0, 1.0, 2.0]  # each agent's plant
    val = validate(prob)
    assert val.ok, [(d.name, d.max_abs) for d in val.differences]
    worst = {d.name: d.max_abs for d in val.differences}
    for name in ("phi", "q", "xhat"):
        assert worst[name] <= 1e-6, f"{name}: {worst[name]:.3g}"


def test_groups_of_one_model_are_that_models_run_bit_for_bit():
    """Two groups of two-link arms with their own sets are the one-model run whose sets cycle
    the same way: the same plant, the same rows, the same bits (engine)."""
    ov = {"run.t_end": 0.5, "run.sample_dt": 0.05}
    sets = [list(PAPER_THETA[3]), list(PAPER_THETA[0])]
    one = simulate(build_problem(load_scenario("paper", {**ov, "arms.theta": sets})),
                   keep_frames=True)
    groups = build_problem(load_scenario("paper", {
        **ov, "arms.model": ["two_link", "two_link"], "arms.theta": sets,
        "arms.group": [0, 1]}))
    assert groups.arms.plant.models == ("two_link",)
    two = simulate(groups, keep_frames=True)
    for name in FIELDS:
        assert np.array_equal(_series(one, name), _series(two, name)), name


def test_a_groups_default_sets_cycle_over_its_own_agents():
    prob = build_problem(load_scenario("paper", {"arms.model": ["two_link", "point_mass"],
                                                 "arms.theta": [], "arms.group": [1, 0]}))
    theta = prob.arms.theta
    assert theta[:, 0].tolist() == [1.0, 0.0, 1.0, 0.0]
    assert theta[1, 1:].tolist() == list(PAPER_THETA[0])  # the group's first agent: set 0
    assert theta[3, 1:].tolist() == list(PAPER_THETA[1])
    assert theta[0, 1:].tolist() == [1.0, 0.0, 0.0, 0.0, 0.0]  # unit mass, padded


@pytest.mark.parametrize(("overrides", "match"), [
    ({"arms.model": "serial", "arms.theta": []}, "has no default parameters"),
    ({"arms.model": "serial"}, "serial takes 16 numbers per link"),
    ({"arms.model": "serial", "arms.theta": [[0.0] * 48]},
     "the output map z = q \\[D11\\] needs m = d = 2"),
    ({"arms.model": "point_mass", "arms.theta": [[1.0, 2.0]]}, "point_mass takes 1 parameter"),
    ({"arms.theta": [[1.0, 1.0, 0.1, 1.0]]}, "two_link takes 5 parameters"),
    ({"arms.theta": [[1.0, -1.0, 0.1, 1.0, 1.0]]}, "a1..a5 > 0"),
    ({"arms.gravity_direction": [0.0, 0.0, -1.0]}, "applies to arms.model = 'serial' only"),
    ({"arms.nominal": [[1.0]]}, "needs the same width"),
    # agent groups (docs/model.md §8.3)
    ({"arms.model": []}, "arms.model = \\[\\]: expected a plant's name or a list"),
    ({"arms.group": [0, 1]}, "arms.group = \\[0, 1\\]: needs a list of models"),
    ({"arms.model": ["two_link", "point_mass"]}, "arms.theta = '<4 sets>': with 2 models"),
    ({**MIXED, "arms.group": [0, 3]}, "expected group indices in 0..2"),
    ({**MIXED, "arms.group": [0, 2]}, "group 1 \\(arms.model\\[1\\] = 'serial'\\) has "
     "no agent"),
    ({**MIXED, "arms.theta": [[1.5], SERIAL_ROWS[1] + SERIAL_ROWS[1][:16], [1.0] * 5]},
     "arms.theta\\[1\\] = '<serial, m = 3 joints>': the output map"),
    ({**MIXED, "arms.theta": [[1.5], SERIAL_ROWS[1], [1.0, -1.0, 0.1, 1.0, 1.0]]},
     "arms.theta\\[2\\] = .*a1..a5 > 0"),
    ({**MIXED, "arms.theta": [[1.5], [1.0] * 5, [1.0] * 5]}, "serial takes 16 numbers"),
    ({**MIXED, "arms.nominal": [[1.5], [1.0], [1.0] * 5]}, "arms.nominal\\[1\\] = "),
    ({"arms.model": ["two_link", "serial"], "arms.theta": []},
     "arms.model\\[1\\] = 'serial' has no default"),
    ({"arms.model": ["two_link", "point_mass"], "arms.theta": [],
      "arms.gravity_direction": [0.0, 0.0, -1.0]}, "applies to arms.model = 'serial' only"),
])
def test_plant_keys_are_refused_by_name_before_any_compute(overrides, match):
    from engine.errors import ScenarioError

    with pytest.raises(ScenarioError, match=match):
        build_problem(load_scenario("paper", overrides))


def test_claims_print_each_plants_units():
    """A point mass's coordinate is in m and its input in N; a mixed swarm names both."""
    from engine.analysis import claims
    from engine.metrics import MetricsAccumulator

    def units(overrides: dict) -> tuple[str, str]:
        prob = build_problem(load_scenario("paper", overrides))
        table = claims.evaluate(prob, MetricsAccumulator(prob).result())
        bounded = next(c for c in table if c.section == "5.5")
        tracking = [c for c in table if c.section == "5.6"][-1]
        q_unit = tracking.metric.split("stays below ")[1].split(" ", 1)[1]
        observer = tuple(c.metric.split("stays below ")[1].split(" ", 1)[1].split(" to ")[0]
                         for c in table if c.section == "5.4")
        assert observer == claims.observer_units(q_unit)
        assert all(c.measured.endswith(f" {unit}") for c, unit in zip(
            [c for c in table if c.section == "5.4"], observer, strict=True))
        return q_unit, bounded.metric.split("|τ_i| (")[1].split(")")[0], observer[2]

    assert units({}) == ("rad", "N·m", "rad/s²")
    assert units({"arms.model": "point_mass", "arms.theta": [[1.0]]}) == ("m", "N", "m/s²")
    assert units(MIXED) == ("m or rad", "N or N·m", "(m or rad)/s²")


def test_stops_and_claims_name_each_plants_coordinate():
    """A point mass's q is a position along an axis, not a joint angle: a tracking stop (both
    executors), the claims' 5.3 rows, ϱ_0's refusal and Fig. 8's columns say "axis" where an
    arm's say "joint", and in a mixed swarm each agent's own plant's word (they said "joint"
    of every plant)."""
    from engine.analysis import claims
    from engine.arms import coordinates
    from engine.errors import ScenarioError
    from engine.executors.reference import frame_at, locate_failure
    from engine.metrics import MetricsAccumulator
    from engine.state import State

    masses = {"arms.model": "point_mass", "arms.theta": [[1.0]]}
    for overrides, words, table in (({}, ["joint"] * 4, "joint"),
                                    (masses, ["axis"] * 4, "axis"),
                                    (MIXED, ["joint", "axis", "joint", "joint"], "axis or joint")):
        prob = build_problem(load_scenario("paper", overrides))
        assert prob.arms.plant.coordinates == table
        assert coordinates(prob.scenario.arms) == table
        x = prob.initial
        for agent, word in enumerate(words):
            bad = x.xhat.copy()
            bad[agent, 1, 1] = 100.0  # x̂_2 of coordinate 1 far off: |s| > ϱ
            stop = locate_failure(prob, 0.0, State(x.phi, x.q, x.dq, bad).flat()).describe()
            assert stop.startswith(f"tracking funnel at agent {agent}, {word} 1 at t = 0 s")
        acc = MetricsAccumulator(prob)
        acc.add(frame_at(prob, 0, 0.0, x.flat()))
        m = acc.result()
        rows = [c for c in claims.evaluate(prob, m) if c.section == "5.3"]
        for row, at in zip(rows, (m.tracking_margin_at, m.true_tracking_margin_at), strict=True):
            assert f"(agent {at[1]} {words[at[1]]} {at[2]}, " in row.measured, row.measured
        with pytest.raises(ScenarioError, match=f"agent 1 {words[1]} 0 has"):
            build_problem(load_scenario("paper", {**overrides,
                                                  "controller.rho0_rule": "fixed"}))
    mass = simulate(build_problem(load_scenario("paper", {
        **masses, "actuation.tau_max": 1.0, "run.t_end": 0.5})), "taichi")
    assert mass.failure.describe().startswith("tracking funnel at agent 0, axis 1 at"), \
        mass.failure.describe()


def test_a_file_writes_the_units_true_of_every_agent():
    """`Plant.common_units` names what a run file may write: the plant's own units, or none
    of an arm's (rad, N m) where the swarm mixes plants; units of time stay."""
    from engine.io.layout import plant_unit

    def common(overrides: dict) -> tuple[str, str] | None:
        return build_problem(load_scenario("paper", overrides)).arms.plant.common_units

    arm, mass = common({}), common({"arms.model": "point_mass", "arms.theta": [[1.0]]})
    assert (arm, mass, common(MIXED)) == (("rad", "N·m"), ("m", "N"), None)
    assert [plant_unit("rad s-2", u) for u in (arm, mass, None)] == ["rad s-2", "m s-2", ""]
    assert [plant_unit("N m", u) for u in (arm, mass, None)] == ["N m", "N", ""]
    assert plant_unit("s", None) == "s"


def test_figures_and_the_viewer_label_each_plants_units(tmp_path):
    """The figures and the viewer's panels read the units the file wrote: a point mass's q
    in m and τ in N (they once said rad and N·m of every plant); none for a mixed swarm.
    Fig. 8's columns are the plant's coordinates, a point mass's axes."""
    from engine.analysis import figures
    from engine.analysis.mpl import pyplot
    from engine.analysis.view.data import RunView
    from engine.io.reader import open_run

    want = {"arms": ("(rad)", "(rad/s)", "(N·m)", "(rad/s²)"),
            "masses": ("(m)", "(m/s)", "(N)", "(m/s²)"), "mixed": ("", "", "", "")}
    cases = {"arms": {}, "masses": {"arms.model": "point_mass", "arms.theta": [[1.0]]},
             "mixed": MIXED}
    words = {"arms": "joint", "masses": "axis", "mixed": "axis or joint"}  # Fig. 8's columns
    for case, overrides in cases.items():
        path = tmp_path / f"{case}.h5"
        prob = build_problem(load_scenario("paper", {**overrides, "run.t_end": 0.05,
                                                     "run.sample_dt": 0.01}))
        simulate(prob, "reference", out=path)
        q, dq, tau, x3 = want[case]
        with open_run(path) as run:
            figs = figures.draw(run)
            labels = {name: [ax.get_ylabel() for ax in figs[name].axes]
                      for name in ("fig5_joint_tracking", "fig7_joint_velocities",
                                   "fig9_torques", "fig8_observer_errors")}
            columns = {ax.get_title() for ax in figs["fig8_observer_errors"].axes}
        for fig in figs.values():
            fig.clf()
            pyplot().close(fig)
        assert labels["fig5_joint_tracking"][0].startswith(f"q_1{' ' + q if q else ''};")
        assert labels["fig7_joint_velocities"][0] == f"q̇_1{' ' + dq if dq else ''}", case
        assert labels["fig9_torques"][1] == f"τ_2{' ' + tau if tau else ''}", case
        assert labels["fig8_observer_errors"][-1] == f"|x̂_3 − x_3|{' ' + x3 if x3 else ''}"
        assert columns == {f"{words[case]} 1", f"{words[case]} 2"}, case
        with RunView(path) as view:
            agent = view.agent(1)
        assert (agent.q_unit, agent.s_unit) == (q.strip("()"), dq.strip("()")), case


def test_the_reports_tables_name_each_plants_units():
    """The report's decisions ([D5]'s amplitude) and its observer study's table give a
    point mass's force in N and its coordinate in m (they said N·m and rad of every plant)."""
    from engine.analysis.report import decisions
    from engine.analysis.studies import Variant, observer_table

    for overrides, (q_unit, tau_unit) in (({}, ("rad", "N·m")),
                                          ({"arms.model": "point_mass",
                                            "arms.theta": [[1.0]]}, ("m", "N"))):
        prob = build_problem(load_scenario("paper", {**overrides, "run.t_end": 0.02}))
        d5 = next(line for line in decisions(prob) if line.startswith("**[D5]**"))
        assert f"A = 0.5 {tau_unit}, ω" in d5, d5
        row = Variant("one", {}, simulate(prob, "reference"), {})
        header = observer_table([row])[0]
        assert f"\\|q − φ\\| ({q_unit})" in header and f"\\|τ\\| ({tau_unit})" in header
