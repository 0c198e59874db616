"""The serial chain's Taichi form (the engine's), beside its numpy form in `serial`.

The same algorithms, written again per agent with loops over the m links that Taichi
does not unroll (an unrolled chain took minutes to compile; these loops index the link
table and per-link locals at run time, which costs little beside the arithmetic):
kinematics by Rodrigues' formula, M by the composite-rigid-body algorithm, C q̇ + G by
recursive Newton–Euler, in spatial vectors at the base origin. A spatial vector is a pair
of 3-vectors (angular, linear); a body's spatial inertia at the base origin is carried
as (μ, h = μ c, J = I_c + μ(|c|² 1 − c cᵀ)), which add up over bodies, and acts on a
motion (ω, v) as (J ω + h × v, μ v − h × ω). The kinematics ``kin`` of q is
(cos q_1..q_m, sin q_1..q_m); M is an m × m matrix solved by Cholesky. θ is the link
table row of `serial` (16 numbers per link).
"""

import taichi as ti

from .serial import AXIS, COM, INERTIA, LINK, MASS, OFFSET
from .trig_ti import NEAR_ANGLE, sin_cos_small


@ti.func
def _vec3(th, at):
    return ti.Vector([th[at], th[at + 1], th[at + 2]])


@ti.func
def _rotation(a, c, s):
    """Rodrigues: the rotation by the angle of cosine c and sine s about the unit axis a,
    c 1 + s [a]× + (1 − c) a aᵀ."""
    t = 1.0 - c
    x, y, z = a[0], a[1], a[2]
    return ti.Matrix([[c + t * x * x, t * x * y - s * z, t * x * z + s * y],
                      [t * x * y + s * z, c + t * y * y, t * y * z - s * x],
                      [t * x * z - s * y, t * y * z + s * x, c + t * z * z]])


@ti.func
def _col(a, k):
    """Column k of a 3 × m matrix as a 3-vector."""
    return ti.Vector([a[0, k], a[1, k], a[2, k]])


@ti.func
def _block(a, k):
    """The 3 × 3 block k (columns 3k..3k+2) of a 3 × 3m matrix."""
    return ti.Matrix([[a[0, 3 * k], a[0, 3 * k + 1], a[0, 3 * k + 2]],
                      [a[1, 3 * k], a[1, 3 * k + 1], a[1, 3 * k + 2]],
                      [a[2, 3 * k], a[2, 3 * k + 1], a[2, 3 * k + 2]]])


@ti.data_oriented
class SerialForm:
    """A revolute chain of ``joints`` links from a link table row."""

    def __init__(self, joints: int) -> None:
        self.joints = joints

    @ti.func
    def kinematics(self, qq):
        out = ti.Vector([0.0] * (2 * self.joints))
        for k in range(self.joints):
            out[k] = ti.cos(qq[k])
            out[self.joints + k] = ti.sin(qq[k])
        return out

    @ti.func
    def kinematics_near(self, base, q0, qq):
        m = ti.static(self.joints)
        d = qq - q0
        near = 1
        for k in range(m):
            if not (ti.abs(d[k]) <= NEAR_ANGLE):
                near = 0
        out = base
        if near == 1:
            for k in range(m):
                sd, cd = sin_cos_small(d[k])
                out[k] = base[k] * cd - base[m + k] * sd
                out[m + k] = base[m + k] * cd + base[k] * sd
        else:
            out = self.kinematics(qq)
        return out

    @ti.func
    def _links(self, th, kin):
        """Per link k (column k): the axis z_k and p_k × z_k in the base frame, μ_k, h_k and
        the 3 × 3 block J_k (columns 3k..3k+2)."""
        m = ti.static(self.joints)
        z_all = ti.Matrix.zero(float, 3, m)
        pz_all = ti.Matrix.zero(float, 3, m)
        h_all = ti.Matrix.zero(float, 3, m)
        j_all = ti.Matrix.zero(float, 3, 3 * m)
        mass = ti.Vector([0.0] * m)
        rot = ti.Matrix.identity(float, 3)
        pos = ti.Vector([0.0, 0.0, 0.0])
        for k in range(m):
            at = k * LINK
            axis = _vec3(th, at + AXIS)
            axis = axis / axis.norm()
            pos = pos + rot @ _vec3(th, at + OFFSET)
            z = rot @ axis
            rot = rot @ _rotation(axis, kin[k], kin[m + k])
            mu = th[at + MASS]
            c = pos + rot @ _vec3(th, at + COM)
            ii = at + INERTIA
            body = ti.Matrix([[th[ii], th[ii + 3], th[ii + 4]],
                              [th[ii + 3], th[ii + 1], th[ii + 5]],
                              [th[ii + 4], th[ii + 5], th[ii + 2]]])
            jo = rot @ body @ rot.transpose() + mu * (c.dot(c) * ti.Matrix.identity(float, 3)
                                                       - c.outer_product(c))
            pz = pos.cross(z)
            mass[k] = mu
            for r in ti.static(range(3)):
                z_all[r, k] = z[r]
                pz_all[r, k] = pz[r]
                h_all[r, k] = mu * c[r]
                for s in ti.static(range(3)):
                    j_all[r, 3 * k + s] = jo[r, s]
        return z_all, pz_all, mass, h_all, j_all

    @ti.func
    def inertia(self, th, kin):
        """CRBA: M_jk = S_jᵀ I^c_k S_k (j ≤ k), I^c_k = Σ_{i ≥ k} I_i, S_k = (z_k, p_k × z_k)."""
        z_all, pz_all, mass, h_all, j_all = self._links(th, kin)
        return self._crba(z_all, pz_all, mass, h_all, j_all)

    @ti.func
    def _crba(self, z_all, pz_all, mass, h_all, j_all):
        m = ti.static(self.joints)
        out = ti.Matrix.zero(float, m, m)
        mu = 0.0
        h = ti.Vector([0.0, 0.0, 0.0])
        jc = ti.Matrix.zero(float, 3, 3)
        for kk in range(m):
            k = m - 1 - kk
            mu = mu + mass[k]
            h = h + _col(h_all, k)
            jc = jc + _block(j_all, k)
            w = _col(z_all, k)
            v = _col(pz_all, k)
            f_ang = jc @ w + h.cross(v)
            f_lin = mu * v - h.cross(w)
            for j in range(k + 1):
                mjk = _col(z_all, j).dot(f_ang) + _col(pz_all, j).dot(f_lin)
                out[j, k] = mjk
                out[k, j] = mjk
        return out

    @ti.func
    def _rnea(self, th, kin, w, grav, gdir):
        """RNEA at q̈ = 0: C q̇ + G, the base accelerating at −g⃗ (gravity as a fiction)."""
        z_all, pz_all, mass, h_all, j_all = self._links(th, kin)
        return self._rnea_links(z_all, pz_all, mass, h_all, j_all, w, grav, gdir)

    @ti.func
    def _rnea_links(self, z_all, pz_all, mass, h_all, j_all, w, grav, gdir):
        m = ti.static(self.joints)
        om = ti.Vector([0.0, 0.0, 0.0])
        vl = ti.Vector([0.0, 0.0, 0.0])
        a_ang = ti.Vector([0.0, 0.0, 0.0])
        a_lin = -grav * gdir
        f_ang_all = ti.Matrix.zero(float, 3, m)
        f_lin_all = ti.Matrix.zero(float, 3, m)
        for k in range(m):
            s_ang = _col(z_all, k) * w[k]
            s_lin = _col(pz_all, k) * w[k]
            om = om + s_ang
            vl = vl + s_lin
            a_ang = a_ang + om.cross(s_ang)  # v ×ₘ (S q̇)
            a_lin = a_lin + om.cross(s_lin) + vl.cross(s_ang)
            h = _col(h_all, k)
            jo = _block(j_all, k)
            mu = mass[k]
            iv_ang = jo @ om + h.cross(vl)
            iv_lin = mu * vl - h.cross(om)
            f_ang = jo @ a_ang + h.cross(a_lin) + om.cross(iv_ang) + vl.cross(iv_lin)
            f_lin = mu * a_lin - h.cross(a_ang) + om.cross(iv_lin)
            for r in ti.static(range(3)):
                f_ang_all[r, k] = f_ang[r]
                f_lin_all[r, k] = f_lin[r]
        out = ti.Vector([0.0] * m)
        t_ang = ti.Vector([0.0, 0.0, 0.0])
        t_lin = ti.Vector([0.0, 0.0, 0.0])
        for kk in range(m):
            k = m - 1 - kk
            t_ang = t_ang + _col(f_ang_all, k)
            t_lin = t_lin + _col(f_lin_all, k)
            out[k] = _col(z_all, k).dot(t_ang) + _col(pz_all, k).dot(t_lin)
        return out

    @ti.func
    def net_load(self, th, kin, w, dist, grav, gdir):
        """d − C q̇ − G by one RNEA with gravity."""
        return dist - self._rnea(th, kin, w, grav, gdir)

    @ti.func
    def dynamics(self, th, kin, w, dist, grav, gdir):
        """(M, d − C q̇ − G) from one pass of the kinematics."""
        z_all, pz_all, mass, h_all, j_all = self._links(th, kin)
        return (self._crba(z_all, pz_all, mass, h_all, j_all),
                dist - self._rnea_links(z_all, pz_all, mass, h_all, j_all, w, grav, gdir))

    @ti.func
    def coriolis(self, th, kin, w):
        return self._rnea(th, kin, w, 0.0, ti.Vector([0.0, 0.0, 0.0]))

    @ti.func
    def gravity(self, th, kin, grav, gdir):
        return self._rnea(th, kin, ti.Vector([0.0] * self.joints), grav, gdir)

    @ti.func
    def times(self, mm, u):
        return mm @ u

    @ti.func
    def solve(self, mm, v):
        """M⁻¹ v by Cholesky, M = L Lᵀ."""
        m = ti.static(self.joints)
        low = ti.Matrix.zero(float, m, m)
        for j in range(m):
            diag = mm[j, j]
            for k in range(j):
                diag = diag - low[j, k] * low[j, k]
            low[j, j] = ti.sqrt(diag)
            for i in range(j + 1, m):
                v_ij = mm[i, j]
                for k in range(j):
                    v_ij = v_ij - low[i, k] * low[j, k]
                low[i, j] = v_ij / low[j, j]
        y = ti.Vector([0.0] * m)
        for i in range(m):
            acc = v[i]
            for k in range(i):
                acc = acc - low[i, k] * y[k]
            y[i] = acc / low[i, i]
        x = ti.Vector([0.0] * m)
        for ii in range(m):
            i = m - 1 - ii
            acc = y[i]
            for k in range(i + 1, m):
                acc = acc - low[k, i] * x[k]
            x[i] = acc / low[i, i]
        return x
