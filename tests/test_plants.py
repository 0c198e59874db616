"""Module II plants against independent references (docs/model.md §3.1, §8 [D11]).

- `serial` against Pinocchio (the field's rigid-body library) at random states: M, C q̇ and
  G to 1e-12 relative, for chains of 2, 3 and 6 joints, planar and spatial;
- `two_link` written as a planar `serial` chain equals the paper's closed form;
- `point_mass` is the double integrator it claims to be.
"""

from __future__ import annotations

import numpy as np
import pytest

from engine.model.plants import PAPER_THETA, PointMass, Serial, TwoLink
from engine.model.plants.serial import LINK, link_row, planar_two_link_row

G = 9.81


def _random_chain(m: int, planar: bool, rng: np.random.Generator) -> np.ndarray:
    """A link table row of m links: random axes (z in the planar case), offsets, masses,
    centres of mass and physical inertias."""
    row = []
    for k in range(m):
        axis = (0.0, 0.0, 1.0) if planar else rng.normal(size=3)
        offset = (0.0, 0.0, 0.0) if k == 0 else (
            (rng.uniform(0.2, 1.0), rng.uniform(-0.2, 0.2), 0.0) if planar
            else rng.uniform(-0.6, 0.6, 3))
        com = (rng.uniform(0.1, 0.5), rng.uniform(-0.1, 0.1), 0.0) if planar else \
            rng.uniform(-0.3, 0.3, 3)
        a = rng.normal(size=(3, 3))
        rot = np.linalg.qr(a)[0]
        spread = rng.uniform(0.02, 0.2, 3)  # second moments of a mass distribution
        principal = spread.sum() - spread  # (b + c, a + c, a + b): a physical inertia
        ic = rot @ np.diag(principal) @ rot.T
        row += link_row(axis, offset, rng.uniform(0.5, 3.0), com,
                        (ic[0, 0], ic[1, 1], ic[2, 2], ic[0, 1], ic[0, 2], ic[1, 2]))
    return np.array(row)


def _pinocchio_model(row: np.ndarray, m: int, gravity: np.ndarray):
    pin = pytest.importorskip("pinocchio")
    model = pin.Model()
    parent = 0
    for k in range(m):
        c = row[k * LINK : (k + 1) * LINK]
        axis = c[0:3] / np.linalg.norm(c[0:3])
        xx, yy, zz, xy, xz, yz = c[10:16]
        inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        placement = pin.SE3(np.eye(3), c[3:6].copy())
        parent = model.addJoint(parent, pin.JointModelRevoluteUnaligned(axis), placement,
                                f"joint{k}")
        model.appendBodyToJoint(parent, pin.Inertia(float(c[6]), c[7:10].copy(), inertia),
                                pin.SE3.Identity())
    model.gravity.linear = gravity
    return pin, model


@pytest.mark.parametrize("m, planar", [(2, True), (3, True), (6, True), (2, False),
                                        (3, False), (6, False)])
def test_serial_chain_matches_pinocchio(m, planar):
    rng = np.random.default_rng(100 + 10 * m + planar)
    direction = np.array([0.0, -1.0, 0.0]) if planar else rng.normal(size=3)
    plant = Serial(m, direction)
    n = 5
    theta = np.stack([_random_chain(m, planar, rng) for _ in range(n)])
    plant.check_params(theta, "arms.theta", n)
    q = rng.uniform(-np.pi, np.pi, (n, m))
    dq = rng.uniform(-3.0, 3.0, (n, m))
    mass, cdq, grav = plant.inertia(q, theta), plant.coriolis(q, dq, theta), \
        plant.gravity(q, theta, G)
    for a in range(n):
        pin, model = _pinocchio_model(theta[a], m, G * plant.gravity_direction)
        data = model.createData()
        ref_m = pin.crba(model, data, q[a])
        ref_m = np.triu(ref_m) + np.triu(ref_m, 1).T
        ref_g = pin.computeGeneralizedGravity(model, data, q[a]).copy()
        ref_h = pin.rnea(model, data, q[a], dq[a], np.zeros(m)).copy()
        for name, got, want in (("M", mass[a], ref_m), ("G", grav[a], ref_g),
                                ("C dq", cdq[a], ref_h - ref_g)):
            err = np.abs(got - want).max() / max(1.0, np.abs(want).max())
            assert err < 1e-12, f"m = {m}, planar = {planar}, agent {a}: {name} off by {err:.3g}"


def test_serial_memo_answers_as_a_fresh_plant_when_q_or_theta_change():
    """The kept bodies (`Serial._bodies`) are given again only for the same q and θ: after
    q moves, after θ changes in place, and for a second θ, every answer is a fresh plant's."""
    rng = np.random.default_rng(7)
    m, n = 3, 4
    theta = np.stack([_random_chain(m, False, rng) for _ in range(n)])
    other = np.stack([_random_chain(m, False, rng) for _ in range(n)])
    q = rng.uniform(-np.pi, np.pi, (n, m))
    kept = Serial(m)
    for step in range(4):
        if step == 1:
            q = q + 0.1
        if step == 2:
            theta[:, 6] *= 1.5  # a mass, in place
        th = other if step == 3 else theta
        fresh = Serial(m)
        np.testing.assert_array_equal(kept.inertia(q, th), fresh.inertia(q, th))
        np.testing.assert_array_equal(kept.gravity(q, th, G), fresh.gravity(q, th, G))
        np.testing.assert_array_equal(kept.inertia(q, theta), Serial(m).inertia(q, theta))
        # C q̇ keeps the G of its sweep for the gravity call after it, at any g; a copy of
        # θ (θ̂ = θ, another array) is answered from what θ left
        dq = rng.normal(size=q.shape)
        np.testing.assert_array_equal(kept.coriolis(q, dq, th), Serial(m).coriolis(q, dq, th))
        for g in (G, 2.5):
            np.testing.assert_array_equal(kept.gravity(q, th, g), Serial(m).gravity(q, th, g))
        np.testing.assert_array_equal(kept.inertia(q, th.copy()), Serial(m).inertia(q, th))


def test_two_link_as_planar_serial_equals_the_closed_form():
    rng = np.random.default_rng(3)
    closed, chain = TwoLink(2), Serial(2)
    theta5 = np.array(PAPER_THETA)
    rows = np.array([planar_two_link_row(th) for th in PAPER_THETA])
    q = rng.uniform(-np.pi, np.pi, (4, 2))
    dq = rng.uniform(-3.0, 3.0, (4, 2))
    u = rng.normal(size=(4, 2))
    for got, want in (
        (chain.inertia(q, rows), closed.inertia(q, theta5)),
        (chain.coriolis(q, dq, rows), closed.coriolis(q, dq, theta5)),
        (chain.gravity(q, rows, G), closed.gravity(q, theta5, G)),
        (chain.solve(q, rows, u), closed.solve(q, theta5, u)),
        (chain.inertia_times(q, rows, u), closed.inertia_times(q, theta5, u)),
    ):
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)


def test_two_link_closed_form_solve_and_product_agree_with_its_matrix():
    rng = np.random.default_rng(4)
    plant, theta = TwoLink(2), np.array(PAPER_THETA)
    q, b = rng.uniform(-3, 3, (4, 2)), rng.normal(size=(4, 2))
    mass = plant.inertia(q, theta)
    np.testing.assert_allclose(plant.inertia_times(q, theta, b),
                               np.einsum("nij,nj->ni", mass, b), rtol=1e-14)
    np.testing.assert_allclose(plant.solve(q, theta, b),
                               np.linalg.solve(mass, b[..., None])[..., 0], rtol=1e-12)


@pytest.mark.parametrize("m", [2, 3])
def test_point_mass_is_a_double_integrator(m):
    plant = PointMass(m)
    theta = np.array([[2.0], [0.5]])
    q = np.ones((2, m))
    np.testing.assert_array_equal(plant.inertia(q, theta)[1], 0.5 * np.eye(m))
    np.testing.assert_array_equal(plant.coriolis(q, q, theta), 0.0)
    np.testing.assert_array_equal(plant.gravity(q, theta, G), 0.0)
    np.testing.assert_array_equal(plant.solve(q, theta, q), q / theta)


def test_bad_link_tables_are_refused_by_name():
    from engine.errors import ScenarioError

    with pytest.raises(ScenarioError, match="serial takes 16 numbers per link"):
        Serial.joints_of(33, "arms.theta")
    row = np.array(planar_two_link_row(PAPER_THETA[0]))
    row[6] = -1.0  # a negative mass
    with pytest.raises(ScenarioError, match=r"arms.theta\[0\].*mass > 0"):
        Serial(2).check_params(row[None], "arms.theta", 1)
    row = np.array(planar_two_link_row(PAPER_THETA[0]))
    row[LINK + 10 : LINK + 13] = (0.1, 0.1, 0.5)  # Izz > Ixx + Iyy: no rigid body
    with pytest.raises(ScenarioError, match="triangle inequality"):
        Serial(2).check_params(row[None], "arms.theta", 1)
