"""The closed loop in JAX: vectorised edge and agent arithmetic, a scatter-add over the
edges, fixed-step RK4 in a jitted ``lax.fori_loop`` (a benchmark peer, not the engine)."""

from __future__ import annotations

import numpy as np

from .flat import Flat


class JaxPeer:
    """RK4 of the whole loop in JAX (f64, CPU); `rhs` for the check, `advance` for timing."""

    name = "jax"

    def __init__(self, flat: Flat) -> None:
        import jax

        jax.config.update("jax_enable_x64", True)
        import jax.numpy as jnp

        f = flat
        ends = jnp.asarray(f.ends)
        i_e, j_e = ends[:, 0], ends[:, 1]
        delta2, lo, hi, k_e = (jnp.asarray(a) for a in (f.delta2, f.h_lo, f.h_hi, f.k_e))
        theta, theta_hat = jnp.asarray(f.theta), jnp.asarray(f.theta_hat)
        rho0, vw, psi = jnp.asarray(f.rho0), jnp.asarray(f.vw), jnp.asarray(f.psi)
        g_inf, g_dec, t_inf, t_dec, k, lam, a1, a2, a3, a, grav, v_amp, v_freq, d_amp, d_om = (
            float(v) for v in f.scalars)
        n = f.n

        def rhs(t, y):
            phi, q, dq = y[:, 0:2], y[:, 2:4], y[:, 4:6]
            x1, x2, x3 = y[:, 6:8], y[:, 8:10], y[:, 10:12]
            rho_g = (1.0 - g_inf) * jnp.exp(-g_dec * t) + g_inf
            d = phi[i_e] - phi[j_e]
            L = ((d * d).sum(1) - delta2) / rho_g
            xi = 0.5 * jnp.log(hi * (L + lo) / (lo * (hi - L)))
            p = (1.0 / (L + lo) + 1.0 / (hi - L)) / rho_g
            force = (k_e * p * xi)[:, None] * d
            v0 = v_amp * jnp.array([jnp.sin(v_freq * t), jnp.cos(v_freq * t)])
            sigma = (vw[:, None] * v0[None, :]).at[i_e].add(-force).at[j_e].add(force)
            s = (x2 - sigma) + lam * (x1 - phi)
            rho = (rho0 - t_inf) * jnp.exp(-t_dec * t) + t_inf
            Lt = s / rho
            u = -(k / rho) * 0.5 * jnp.log((1.0 + Lt) / (1.0 - Lt)) / ((1.0 + Lt) * (1.0 - Lt)) - x3
            c2, s2 = jnp.cos(q[:, 1]), jnp.sin(q[:, 1])
            n11 = theta_hat[:, 0] + theta_hat[:, 1] + 2.0 * theta_hat[:, 2] * c2
            n12 = theta_hat[:, 1] + theta_hat[:, 2] * c2
            tau = jnp.stack([n11 * u[:, 0] + n12 * u[:, 1],
                             n12 * u[:, 0] + theta_hat[:, 1] * u[:, 1]], 1)
            h = theta[:, 2] * s2
            w1, w2 = dq[:, 0], dq[:, 1]
            cdq = jnp.stack([-h * w2 * w1 - h * (w1 + w2) * w2, h * w1 * w1], 1)
            c12 = jnp.cos(q[:, 0] + q[:, 1])
            g2 = theta[:, 4] * grav * c12
            gq = jnp.stack([theta[:, 3] * grav * jnp.cos(q[:, 0]) + g2, g2], 1)
            arg = d_om * t + psi
            dist = d_amp * jnp.stack([jnp.sin(arg), jnp.cos(arg)], 1)
            r = tau + dist - cdq - gq
            m11 = theta[:, 0] + theta[:, 1] + 2.0 * theta[:, 2] * c2
            m12 = theta[:, 1] + theta[:, 2] * c2
            m22 = theta[:, 1]
            det = m11 * m22 - m12 * m12
            ddq = jnp.stack([m22 * r[:, 0] - m12 * r[:, 1], m11 * r[:, 1] - m12 * r[:, 0]], 1) \
                / det[:, None]
            eps = q - x1
            if a == 0.75:  # the paper's exponent by square roots, as the engine does
                r = jnp.sqrt(jnp.abs(eps))
                se = jnp.sign(eps) * r * jnp.sqrt(r)
            else:
                se = jnp.sign(eps) * jnp.abs(eps) ** a
            return jnp.concatenate([sigma, dq, ddq, x2 + a1 * se, x3 + a2 * se + u, a3 * se], 1)

        def advance(y, t0, dt, count):
            def body(s, y):
                t = t0 + s * dt
                k1 = rhs(t, y)
                k2 = rhs(t + 0.5 * dt, y + (0.5 * dt) * k1)
                k3 = rhs(t + 0.5 * dt, y + (0.5 * dt) * k2)
                k4 = rhs(t + dt, y + dt * k3)
                return y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            return jax.lax.fori_loop(0, count, body, y)

        self._rhs = jax.jit(rhs)
        self._advance = jax.jit(advance, static_argnums=(3,))
        self.n = n

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """dy/dt [n, 12] at time t (s)."""
        return np.asarray(self._rhs(float(t), y))

    def advance(self, y, t0: float, dt: float, count: int):
        """``count`` RK4 steps of dt from t0 (a device array; block on it to time)."""
        out = self._advance(y, float(t0), float(dt), int(count))
        out.block_until_ready()
        return out
