"""The two-link arm's Taichi form (the engine's), beside its numpy form in `two_link`.

Written independently of the numpy form; tests/test_rhs.py checks the two at single
instants. The kinematics ``kin`` of q is (cos q1, sin q1, cos q2, sin q2, cos(q1 + q2));
the inertia ``mm`` is (M11, M12, M22); θ = (a1, …, a5).
"""

import taichi as ti

from .trig_ti import NEAR_ANGLE, sin_cos_small

#: Entries of the kinematics vector.
C1, S1, C2, S2, C12 = 0, 1, 2, 3, 4


@ti.data_oriented
class TwoLinkForm:
    """M = [[a1 + a2 + 2 a3 c2, a2 + a3 c2], [a2 + a3 c2, a2]], C q̇ with h = a3 s2,
    G = [a4 g c1 + a5 g c12, a5 g c12] [D3]."""

    def __init__(self, joints: int) -> None:
        self.joints = joints
        self.kin_width = 5  # C1 … C12

    @ti.func
    def kinematics(self, qq):
        """``kin`` of joint angles ``qq`` (rad) by the library's sin and cos (four calls;
        cos(q1 + q2) by the addition formula)."""
        c1 = ti.cos(qq[0])
        s1 = ti.sin(qq[0])
        c2 = ti.cos(qq[1])
        s2 = ti.sin(qq[1])
        return ti.Vector([c1, s1, c2, s2, c1 * c2 - s1 * s2])

    @ti.func
    def kinematics_near(self, base, q0, qq):
        """``kin`` of ``qq`` from ``base`` = ``kin`` of ``q0``, without library calls while
        every |qq − q0| ≤ `NEAR_ANGLE` (`sin_cos_small`, then the addition formulas)."""
        d = qq - q0
        tr = base
        if ti.abs(d[0]) <= NEAR_ANGLE and ti.abs(d[1]) <= NEAR_ANGLE:
            sd0, cd0 = sin_cos_small(d[0])
            sd1, cd1 = sin_cos_small(d[1])
            c1 = base[C1] * cd0 - base[S1] * sd0
            s1 = base[S1] * cd0 + base[C1] * sd0
            c2 = base[C2] * cd1 - base[S2] * sd1
            s2 = base[S2] * cd1 + base[C2] * sd1
            tr = ti.Vector([c1, s1, c2, s2, c1 * c2 - s1 * s2])
        else:
            tr = self.kinematics(qq)
        return tr

    @ti.func
    def inertia(self, th, kin):
        """M(q) as (M11, M12, M22) for the parameter row ``th``."""
        c2 = kin[C2]
        return ti.Vector([th[0] + th[1] + 2.0 * th[2] * c2, th[1] + th[2] * c2, th[1]])

    @ti.func
    def times(self, mm, u):
        """M u."""
        return ti.Vector([mm[0] * u[0] + mm[1] * u[1], mm[1] * u[0] + mm[2] * u[1]])

    @ti.func
    def solve(self, mm, v):
        """M⁻¹ v in closed form."""
        inv_det = 1.0 / (mm[0] * mm[2] - mm[1] * mm[1])
        return ti.Vector([mm[2] * v[0] - mm[1] * v[1], mm[0] * v[1] - mm[1] * v[0]]) * inv_det

    @ti.func
    def dense(self, mm):
        """M as a 2 × 2 matrix."""
        return ti.Matrix([[mm[0], mm[1]], [mm[1], mm[2]]])

    @ti.func
    def coriolis(self, th, kin, w):
        """C(q, q̇) q̇, C = [[−h q̇2, −h (q̇1 + q̇2)], [h q̇1, 0]], h = a3 sin q2."""
        h = th[2] * kin[S2]
        return ti.Vector([-h * w[1] * w[0] - h * (w[0] + w[1]) * w[1], h * w[0] * w[0]])

    @ti.func
    def gravity(self, th, kin, grav, gdir):
        """G(q), a4 in G1 [D3] (``gdir``: unused, gravity acts in the arm's plane)."""
        return ti.Vector([th[3] * grav * kin[C1] + th[4] * grav * kin[C12],
                          th[4] * grav * kin[C12]])

    @ti.func
    def net_load(self, th, kin, w, dist, grav, gdir):
        """d − C q̇ − G, in that order."""
        return dist - self.coriolis(th, kin, w) - self.gravity(th, kin, grav, gdir)

    @ti.func
    def dynamics(self, th, kin, w, dist, grav, gdir):
        """(M, d − C q̇ − G): what q̈ = M⁻¹(τ + d − C q̇ − G) needs."""
        return self.inertia(th, kin), self.net_load(th, kin, w, dist, grav, gdir)
