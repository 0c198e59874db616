"""The serial chain's Taichi form (the engine's), beside its numpy form in `serial`.

The same algorithms, written again: kinematics by Rodrigues' formula, M by the
composite-rigid-body algorithm, C q̇ + G by recursive Newton–Euler, in spatial vectors at
the base origin. A body's spatial inertia at the base origin is carried as
(μ, h = μ c, J = I_c + μ(|c|² 1 − c cᵀ)), which add up over bodies, and acts on a motion
(ω, v) as (J ω + h × v, μ v − h × ω).

How it is written matters for compile time: Taichi transforms a ``@ti.func``'s syntax tree
anew at every call site (a probe: 200 calls of a three-line cross product took 26 s to
compile), so the chain's algebra is plain Python over lists of scalar Taichi expressions
(`_Chain`), which the compiler sees once per method as straight-line code. The
``@ti.func`` methods only unpack their arguments into such lists and pack the results.
"""

from __future__ import annotations

import warnings

import taichi as ti
from taichi.lang.impl import expr_init

from .dense_ti import DenseForm
from .serial import AXIS, COM, INERTIA, LINK, MASS, OFFSET
from .trig_ti import NEAR_ANGLE, sin_cos_small


def _let(v):
    """Bind a value (a scalar expression, or nested lists of them) to fresh local variables,
    as an assignment in a ``@ti.func`` does: later uses refer to the variable instead of
    repeating its expression tree (which would grow with the chain's depth)."""
    if isinstance(v, list):
        return [_let(x) for x in v]
    return v if isinstance(v, float) else expr_init(v)


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _add(a, b):
    return [x + y for x, y in zip(a, b, strict=True)]


def _sub(a, b):
    return [x - y for x, y in zip(a, b, strict=True)]


def _scale(s, a):
    return [s * x for x in a]


def _matvec(r, v):
    return [r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2] for i in range(3)]


def _matmul(a, b):
    return [[a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j] for j in range(3)]
            for i in range(3)]


def _transpose(a):
    return [[a[j][i] for j in range(3)] for i in range(3)]


class _Chain:
    """The chain's quantities in the base frame for one agent, from its link table row
    ``th``, cos/sin of its joints and (optionally) rates: plain Python over scalar Taichi
    expressions, evaluated at compile time into straight-line code."""

    def __init__(self, m: int, th: list, cos: list, sin: list) -> None:
        self.m = m
        self.z, self.pz, self.mass, self.h, self.j = [], [], [], [], []
        rot = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        pos = [0.0, 0.0, 0.0]
        for k in range(m):
            at = k * LINK
            axis = th[at + AXIS : at + AXIS + 3]
            inv = _let(1.0 / ti.sqrt(_dot(axis, axis)))
            a = _let(_scale(inv, axis))
            pos = _let(_add(pos, _matvec(rot, th[at + OFFSET : at + OFFSET + 3])))
            z = _let(_matvec(rot, a))
            c, s = cos[k], sin[k]
            t = 1.0 - c
            x, y, w = a
            turn = [[c + t * x * x, t * x * y - s * w, t * x * w + s * y],
                    [t * x * y + s * w, c + t * y * y, t * y * w - s * x],
                    [t * x * w - s * y, t * y * w + s * x, c + t * w * w]]
            rot = _let(_matmul(rot, _let(turn)))
            mu = th[at + MASS]
            com = _let(_add(pos, _matvec(rot, th[at + COM : at + COM + 3])))
            i = at + INERTIA
            body = [[th[i], th[i + 3], th[i + 4]], [th[i + 3], th[i + 1], th[i + 5]],
                    [th[i + 4], th[i + 5], th[i + 2]]]
            ic = _matmul(_let(_matmul(rot, body)), _transpose(rot))
            cc = _let(_dot(com, com))
            jo = [[ic[r][q] + mu * ((cc if r == q else 0.0) - com[r] * com[q]) for q in range(3)]
                  for r in range(3)]
            self.z.append(z)
            self.pz.append(_let(_cross(pos, z)))
            self.mass.append(mu)
            self.h.append(_let(_scale(mu, com)))
            self.j.append(_let(jo))

    def inertia(self) -> list:
        """CRBA: M_jk = S_jᵀ I^c_k S_k (j ≤ k), I^c_k = Σ_{i ≥ k} I_i, S_k = (z_k, p_k × z_k)."""
        m = self.m
        out = [[0.0] * m for _ in range(m)]
        mu, h, jc = 0.0, [0.0, 0.0, 0.0], [[0.0] * 3 for _ in range(3)]
        for k in reversed(range(m)):
            mu = _let(mu + self.mass[k])
            h = _let(_add(h, self.h[k]))
            jc = _let([[jc[r][q] + self.j[k][r][q] for q in range(3)] for r in range(3)])
            f_ang = _let(_add(_matvec(jc, self.z[k]), _cross(h, self.pz[k])))
            f_lin = _let(_sub(_scale(mu, self.pz[k]), _cross(h, self.z[k])))
            for j in range(k + 1):
                out[j][k] = out[k][j] = _dot(self.z[j], f_ang) + _dot(self.pz[j], f_lin)
        return out

    def bias(self, w: list, gravity: list) -> list:
        """RNEA at q̈ = 0: C q̇ + G, the base accelerating at −g⃗ (``gravity`` = g⃗)."""
        om, vl = [0.0] * 3, [0.0] * 3
        a_ang, a_lin = [0.0] * 3, _scale(-1.0, gravity)
        forces = []
        for k in range(self.m):
            s_ang = _let(_scale(w[k], self.z[k]))
            s_lin = _let(_scale(w[k], self.pz[k]))
            om, vl = _let(_add(om, s_ang)), _let(_add(vl, s_lin))
            a_ang = _let(_add(a_ang, _cross(om, s_ang)))  # v ×ₘ (S q̇)
            a_lin = _let(_add(a_lin, _add(_cross(om, s_lin), _cross(vl, s_ang))))
            h, jo, mu = self.h[k], self.j[k], self.mass[k]
            iv_ang = _let(_add(_matvec(jo, om), _cross(h, vl)))
            iv_lin = _let(_sub(_scale(mu, vl), _cross(h, om)))
            f_ang = _add(_add(_matvec(jo, a_ang), _cross(h, a_lin)),
                         _add(_cross(om, iv_ang), _cross(vl, iv_lin)))
            f_lin = _add(_sub(_scale(mu, a_lin), _cross(h, a_ang)), _cross(om, iv_lin))
            forces.append((_let(f_ang), _let(f_lin)))
        out = [0.0] * self.m
        t_ang, t_lin = [0.0] * 3, [0.0] * 3
        for k in reversed(range(self.m)):
            t_ang = _let(_add(t_ang, forces[k][0]))
            t_lin = _let(_add(t_lin, forces[k][1]))
            out[k] = _dot(self.z[k], t_ang) + _dot(self.pz[k], t_lin)
        return out


def _dynamics(m: int, row: list, kin: list, w: list | None, gravity: list,
              inertia: bool) -> tuple[list | None, list | None]:
    """(M as rows, or None) and (C q̇ + G with the rates ``w``, or None when ``w`` is None)
    of the chain: lists of scalar expressions."""
    chain = _Chain(m, row, kin[:m], kin[m:])
    return (chain.inertia() if inertia else None,
            chain.bias(w, gravity) if w is not None else None)


# `_dynamics` builds Taichi expressions on purpose: the compiler's warning about calling a
# plain Python function from Taichi scope does not apply to it.
warnings.filterwarnings("ignore", message=r'.*Calling non-taichi function "_dynamics"',
                        category=SyntaxWarning)


@ti.data_oriented
class SerialForm(DenseForm):
    """A revolute chain of ``joints`` links from a link table row; ``kin`` of q is
    (cos q_1..q_m, sin q_1..q_m) and M an m × m matrix, solved by Cholesky (`DenseForm`)."""

    def __init__(self, joints: int) -> None:
        super().__init__(joints)
        self.width = LINK * joints
        self.kin_width = 2 * joints

    @ti.func
    def kinematics(self, qq):
        out = ti.Vector([0.0] * (2 * self.joints))
        for k in ti.static(range(self.joints)):
            out[k] = ti.cos(qq[k])
            out[self.joints + k] = ti.sin(qq[k])
        return out

    @ti.func
    def kinematics_near(self, base, q0, qq):
        m = ti.static(self.joints)
        d = qq - q0
        near = 1
        for k in ti.static(range(m)):
            if not (ti.abs(d[k]) <= NEAR_ANGLE):
                near = 0
        out = base
        if near == 1:
            for k in ti.static(range(m)):
                sd, cd = sin_cos_small(d[k])
                out[k] = base[k] * cd - base[m + k] * sd
                out[m + k] = base[m + k] * cd + base[k] * sd
        else:
            out = self.kinematics(qq)
        return out

    @ti.func
    def inertia(self, th, kin):
        mass, _ = _dynamics(self.joints, [th[c] for c in ti.static(range(self.width))],
                            [kin[c] for c in ti.static(range(2 * self.joints))], None,
                            [0.0, 0.0, 0.0], True)
        return ti.Matrix(mass)

    @ti.func
    def dynamics(self, th, kin, w, dist, grav, gdir):
        """(M, d − C q̇ − G) from one pass of the kinematics."""
        mass, bias = _dynamics(self.joints, [th[c] for c in ti.static(range(self.width))],
                               [kin[c] for c in ti.static(range(2 * self.joints))],
                               [w[k] for k in ti.static(range(self.joints))],
                               [grav * gdir[0], grav * gdir[1], grav * gdir[2]], True)
        return ti.Matrix(mass), dist - ti.Vector(bias)

    @ti.func
    def net_load(self, th, kin, w, dist, grav, gdir):
        """d − C q̇ − G by one RNEA with gravity."""
        _, bias = _dynamics(self.joints, [th[c] for c in ti.static(range(self.width))],
                            [kin[c] for c in ti.static(range(2 * self.joints))],
                            [w[k] for k in ti.static(range(self.joints))],
                            [grav * gdir[0], grav * gdir[1], grav * gdir[2]], False)
        return dist - ti.Vector(bias)

    @ti.func
    def coriolis(self, th, kin, w):
        """C q̇: `net_load` without disturbance and gravity, negated (exactly)."""
        return -self.net_load(th, kin, w, w * 0.0, 0.0, ti.Vector([0.0, 0.0, 0.0]))

    @ti.func
    def gravity(self, th, kin, grav, gdir):
        """G: `net_load` at rest without disturbance, negated (exactly)."""
        rest = ti.Vector([0.0] * self.joints)
        return -self.net_load(th, kin, rest, rest, grav, gdir)
