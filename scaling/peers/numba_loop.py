"""The closed loop in numba: explicit edge and agent loops, ``parallel=True`` (serial below
`SERIAL_BELOW` agents), CSR gather, fixed-step RK4: what a user would write in an afternoon
(a benchmark peer, not the engine).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .flat import Flat


@njit(cache=True, inline="always")
def _sig_mag(x, a):
    """|ε|^a, by square roots for the paper's a = 3/4 (as the engine does)."""
    if a == 0.75:
        r = math.sqrt(x)
        return r * math.sqrt(r)
    return x**a


@njit(parallel=True, cache=True)
def _rhs(t, y, out, force, ends, delta2, h_lo, h_hi, k_e, offs, inc_e, inc_s, theta, theta_hat,
         rho0, vw, psi, sc):
    g_inf, g_dec, t_inf, t_dec, k, lam, a1, a2, a3, a, grav, v_amp, v_freq, d_amp, d_om = sc
    rho_g = (1.0 - g_inf) * math.exp(-g_dec * t) + g_inf
    e_t = math.exp(-t_dec * t)
    vx = v_amp * math.sin(v_freq * t)
    vy = v_amp * math.cos(v_freq * t)
    ds = d_amp * math.sin(d_om * t)  # d_i = A (sin, cos)(ωt + ψ_i) by the angle sums
    dc = d_amp * math.cos(d_om * t)
    for e in prange(ends.shape[0]):
        i, j = ends[e, 0], ends[e, 1]
        dx = y[i, 0] - y[j, 0]
        dy = y[i, 1] - y[j, 1]
        lam_e = (dx * dx + dy * dy - delta2[e]) / rho_g
        lo, hi = h_lo[e], h_hi[e]
        xi = 0.5 * math.log(hi * (lam_e + lo) / (lo * (hi - lam_e)))
        p = (1.0 / (lam_e + lo) + 1.0 / (hi - lam_e)) / rho_g
        w = k_e[e] * p * xi
        force[e, 0] = w * dx
        force[e, 1] = w * dy
    for i in prange(y.shape[0]):
        sx = vw[i] * vx
        sy = vw[i] * vy
        for c in range(offs[i], offs[i + 1]):
            sx -= inc_s[c] * force[inc_e[c], 0]
            sy -= inc_s[c] * force[inc_e[c], 1]
        q1, q2, w1, w2 = y[i, 2], y[i, 3], y[i, 4], y[i, 5]
        rho_1 = (rho0[i, 0] - t_inf) * e_t + t_inf
        rho_2 = (rho0[i, 1] - t_inf) * e_t + t_inf
        l_1 = ((y[i, 8] - sx) + lam * (y[i, 6] - y[i, 0])) / rho_1
        l_2 = ((y[i, 9] - sy) + lam * (y[i, 7] - y[i, 1])) / rho_2
        u1 = (-(k / rho_1) * 0.5 * math.log((1.0 + l_1) / (1.0 - l_1))
              / ((1.0 + l_1) * (1.0 - l_1)) - y[i, 10])
        u2 = (-(k / rho_2) * 0.5 * math.log((1.0 + l_2) / (1.0 - l_2))
              / ((1.0 + l_2) * (1.0 - l_2)) - y[i, 11])
        eps1 = q1 - y[i, 6]
        eps2 = q2 - y[i, 7]
        se1 = math.copysign(_sig_mag(abs(eps1), a), eps1)
        se2 = math.copysign(_sig_mag(abs(eps2), a), eps2)
        th, tn = theta[i], theta_hat[i]
        c2 = math.cos(q2)
        s2 = math.sin(q2)
        n11 = tn[0] + tn[1] + 2.0 * tn[2] * c2
        n12 = tn[1] + tn[2] * c2
        tau1 = n11 * u1 + n12 * u2
        tau2 = n12 * u1 + tn[1] * u2
        h = th[2] * s2
        c12 = math.cos(q1 + q2)
        cp, sp = psi[i, 0], psi[i, 1]
        r1 = tau1 + (ds * cp + dc * sp) - (-h * w2 * w1 - h * (w1 + w2) * w2) \
            - (th[3] * grav * math.cos(q1) + th[4] * grav * c12)
        r2 = tau2 + (dc * cp - ds * sp) - h * w1 * w1 - th[4] * grav * c12
        m11 = th[0] + th[1] + 2.0 * th[2] * c2
        m12 = th[1] + th[2] * c2
        m22 = th[1]
        det = m11 * m22 - m12 * m12
        out[i, 0] = sx
        out[i, 1] = sy
        out[i, 2] = w1
        out[i, 3] = w2
        out[i, 4] = (m22 * r1 - m12 * r2) / det
        out[i, 5] = (m11 * r2 - m12 * r1) / det
        out[i, 6] = y[i, 8] + a1 * se1
        out[i, 7] = y[i, 9] + a1 * se2
        out[i, 8] = y[i, 10] + a2 * se1 + u1
        out[i, 9] = y[i, 11] + a2 * se2 + u2
        out[i, 10] = a3 * se1
        out[i, 11] = a3 * se2


@njit(parallel=True, cache=True)
def _axpy(out, y, c, k):
    """out = y + c k, in place (a parallel loop, no temporaries)."""
    for i in prange(y.shape[0]):
        for j in range(12):
            out[i, j] = y[i, j] + c * k[i, j]


@njit(parallel=True, cache=True)
def _combine(y, dt, k1, k2, k3, k4):
    """y += dt/6 (k1 + 2 k2 + 2 k3 + k4), in place."""
    for i in prange(y.shape[0]):
        for j in range(12):
            y[i, j] += (dt / 6.0) * (k1[i, j] + 2.0 * k2[i, j] + 2.0 * k3[i, j] + k4[i, j])


#: Below this many agents the peer runs its loops serially (threads cost more than they buy):
#: the engine's switch as first measured. The benchmark's sizes (10², 10³, then 10⁴ up) lie
#: on the same side of this and of the engine's switches: both serial, or both parallel.
SERIAL_BELOW = 1536
_rhs_serial = njit(cache=True)(_rhs.py_func)


def _make_advance(rhs, axpy, combine):
    @njit
    def advance(y, t0, dt, count, force, ends, delta2, h_lo, h_hi, k_e, offs, inc_e, inc_s,
                theta, theta_hat, rho0, vw, psi, sc):
        return _rk4(rhs, axpy, combine, y, t0, dt, count, force, ends, delta2, h_lo, h_hi,
                    k_e, offs, inc_e, inc_s, theta, theta_hat, rho0, vw, psi, sc)
    return advance


@njit(cache=True)
def _rk4(_rhs, axpy, combine, y, t0, dt, count, force, ends, delta2, h_lo, h_hi, k_e, offs,
         inc_e, inc_s, theta, theta_hat, rho0, vw, psi, sc):
    k1 = np.empty_like(y)
    k2 = np.empty_like(y)
    k3 = np.empty_like(y)
    k4 = np.empty_like(y)
    z = np.empty_like(y)
    args = (force, ends, delta2, h_lo, h_hi, k_e, offs, inc_e, inc_s, theta, theta_hat, rho0,
            vw, psi, sc)
    for s in range(count):
        t = t0 + s * dt
        _rhs(t, y, k1, *args)
        axpy(z, y, 0.5 * dt, k1)
        _rhs(t + 0.5 * dt, z, k2, *args)
        axpy(z, y, 0.5 * dt, k2)
        _rhs(t + 0.5 * dt, z, k3, *args)
        axpy(z, y, dt, k3)
        _rhs(t + dt, z, k4, *args)
        combine(y, dt, k1, k2, k3, k4)
        if not np.isfinite(y[:, 2]).all():
            return y, s
    return y, count


_advance_parallel = _make_advance(_rhs, _axpy, _combine)
_advance_serial = _make_advance(_rhs_serial, njit(cache=True)(_axpy.py_func),
                                njit(cache=True)(_combine.py_func))


class NumbaPeer:
    """RK4 of the whole loop in numba; `rhs` for the check, `advance` for the benchmark."""

    name = "numba"

    def __init__(self, flat: Flat) -> None:
        self.f = flat
        self.force = np.zeros((flat.ends.shape[0], 2))
        self.cpsi = np.stack([np.cos(flat.psi), np.sin(flat.psi)], axis=1)  # [n, 2]
        self.parallel = flat.n >= SERIAL_BELOW
        self._rhs = _rhs if self.parallel else _rhs_serial
        self._adv = _advance_parallel if self.parallel else _advance_serial

    def _args(self) -> tuple:
        f = self.f
        return (self.force, f.ends, f.delta2, f.h_lo, f.h_hi, f.k_e, f.offs, f.inc_e, f.inc_s,
                f.theta, f.theta_hat, f.rho0, f.vw, self.cpsi, f.scalars)

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """dy/dt [n, 12] at time t (s)."""
        out = np.empty_like(y)
        self._rhs(float(t), np.ascontiguousarray(y, dtype=np.float64), out, *self._args())
        return out

    def advance(self, y: np.ndarray, t0: float, dt: float, count: int) -> np.ndarray:
        """``count`` RK4 steps of dt from t0; raises on a non-finite state."""
        y, done = self._adv(np.ascontiguousarray(y, dtype=np.float64), float(t0), float(dt),
                            int(count), *self._args())
        if done < count:
            raise FloatingPointError(f"numba peer: non-finite state at step {done}")
        return y
