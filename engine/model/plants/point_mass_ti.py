"""The point mass's Taichi form (the engine's), beside its numpy form in `point_mass`:
M = μ I, C = G = 0. Its kinematics are q itself (nothing to precompute)."""

import taichi as ti


@ti.data_oriented
class PointMassForm:
    """A double integrator per coordinate; θ = (μ,)."""

    def __init__(self, joints: int) -> None:
        self.joints = joints
        self.kin_width = joints

    @ti.func
    def kinematics(self, qq):
        return qq

    @ti.func
    def kinematics_near(self, base, q0, qq):
        return qq

    @ti.func
    def inertia(self, th, kin):
        """M = μ I, carried as μ."""
        return th[0]

    @ti.func
    def times(self, mm, u):
        return mm * u

    @ti.func
    def solve(self, mm, v):
        return v / mm

    @ti.func
    def dense(self, mm):
        """μ I as an m × m matrix."""
        return mm * ti.Matrix.identity(float, self.joints)

    @ti.func
    def coriolis(self, th, kin, w):
        return w * 0.0

    @ti.func
    def gravity(self, th, kin, grav, gdir):
        return kin * 0.0

    @ti.func
    def net_load(self, th, kin, w, dist, grav, gdir):
        return dist

    @ti.func
    def dynamics(self, th, kin, w, dist, grav, gdir):
        return th[0], dist
