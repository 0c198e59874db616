/* The closed loop as a vectorised C loop: the machine's limit as a benchmark peer.
 *
 * The same equations as scaling/peers/numba_loop.py (the paper's two-link arms, the
 * log-transform generator, the FTESO, the PPC law; exponential funnels; a sine
 * disturbance), whole-loop RK4 at a fixed step, the state in struct-of-arrays form
 * (y[c * n + i]: component c of agent i, c = 0..11 for φ, q, q̇, x̂_1, x̂_2, x̂_3), OpenMP
 * threads, and `omp simd` loops that the compiler vectorises with glibc's vector maths
 * (built with -O3 -march=native -fopenmp -ffast-math -fno-finite-math-only by
 * scaling/peers/c_loop.py). Nothing of the engine runs here.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define NC 12

typedef struct {
    long n, l;
    const long *ends;        /* [l, 2] */
    const double *delta2, *h_lo, *h_hi, *k_e;  /* [l] */
    const long *offs;        /* [n + 1] CSR offsets of the incidence */
    const long *inc_e;       /* [2 l] incident edge ids */
    const double *inc_s;     /* [2 l] +1 first endpoint, -1 second */
    const double *theta, *theta_hat;  /* [5, n] (struct of arrays) */
    const double *rho0;      /* [2, n] */
    const double *vw;        /* [n] */
    const double *cpsi;      /* [2, n] cos, sin of the disturbance phases */
    const double *sc;        /* the 15 scalars of flat.Flat */
    double *force;           /* [2, l] work */
    double *sig;             /* [2, n] work: ς */
} Problem;

static inline int finite_bits(double x) {
    /* not NaN nor ±inf, from the exponent bits (isfinite is folded to 1 under fast-math) */
    uint64_t u;
    memcpy(&u, &x, sizeof u);
    return ((u >> 52) & 0x7ff) != 0x7ff;
}

static inline double sig_mag(double x, double a) {
    /* |ε|^a by square roots for the paper's a = 3/4, as the engine and the other peers */
    if (a == 0.75) {
        double r = sqrt(x);
        return r * sqrt(r);
    }
    return pow(x, a);
}

void rhs(const Problem *p, double t, const double *restrict y, double *restrict out) {
    const long n = p->n, l = p->l;
    const double *sc = p->sc;
    const double g_inf = sc[0], g_dec = sc[1], t_inf = sc[2], t_dec = sc[3], k = sc[4],
                 lam = sc[5], a1 = sc[6], a2 = sc[7], a3 = sc[8], a = sc[9], grav = sc[10],
                 v_amp = sc[11], v_freq = sc[12], d_amp = sc[13], d_om = sc[14];
    const double rho_g = (1.0 - g_inf) * exp(-g_dec * t) + g_inf;
    const double e_t = exp(-t_dec * t);
    const double vx = v_amp * sin(v_freq * t), vy = v_amp * cos(v_freq * t);
    const double ds = d_amp * sin(d_om * t), dc = d_amp * cos(d_om * t);
    double *restrict fx = p->force, *restrict fy = p->force + l;
    double *restrict sx = p->sig, *restrict sy = p->sig + n;
    const double *restrict px = y, *restrict py = y + n;
    /* every array as a local restrict pointer, so the loops below vectorise */
    const long *restrict ends = p->ends, *restrict offs = p->offs, *restrict inc_e = p->inc_e;
    const double *restrict delta2 = p->delta2, *restrict h_lo = p->h_lo,
                 *restrict h_hi = p->h_hi, *restrict k_e = p->k_e, *restrict inc_s = p->inc_s,
                 *restrict theta = p->theta, *restrict theta_hat = p->theta_hat,
                 *restrict rho0 = p->rho0, *restrict vw = p->vw, *restrict cpsi = p->cpsi;

#pragma omp parallel
    {
#pragma omp for simd schedule(static)
        for (long e = 0; e < l; e++) {
            const long i = ends[2 * e], j = ends[2 * e + 1];
            const double dx = px[i] - px[j], dy = py[i] - py[j];
            const double lam_e = (dx * dx + dy * dy - delta2[e]) / rho_g;
            const double lo = h_lo[e], hi = h_hi[e];
            const double xi = 0.5 * log(hi * (lam_e + lo) / (lo * (hi - lam_e)));
            const double pp = (1.0 / (lam_e + lo) + 1.0 / (hi - lam_e)) / rho_g;
            const double w = k_e[e] * pp * xi;
            fx[e] = w * dx;
            fy[e] = w * dy;
        }
#pragma omp for schedule(static)
        for (long i = 0; i < n; i++) {
            double gx = vw[i] * vx, gy = vw[i] * vy;
            for (long c = offs[i]; c < offs[i + 1]; c++) {
                gx -= inc_s[c] * fx[inc_e[c]];
                gy -= inc_s[c] * fy[inc_e[c]];
            }
            sx[i] = gx;
            sy[i] = gy;
        }
#pragma omp for simd schedule(static)
        for (long i = 0; i < n; i++) {
            const double q1 = y[2 * n + i], q2 = y[3 * n + i];
            const double w1 = y[4 * n + i], w2 = y[5 * n + i];
            const double x11 = y[6 * n + i], x12 = y[7 * n + i];
            const double x21 = y[8 * n + i], x22 = y[9 * n + i];
            const double x31 = y[10 * n + i], x32 = y[11 * n + i];
            const double rho_1 = (rho0[i] - t_inf) * e_t + t_inf;
            const double rho_2 = (rho0[n + i] - t_inf) * e_t + t_inf;
            const double l_1 = ((x21 - sx[i]) + lam * (x11 - px[i])) / rho_1;
            const double l_2 = ((x22 - sy[i]) + lam * (x12 - py[i])) / rho_2;
            const double u1 = -(k / rho_1) * 0.5 * log((1.0 + l_1) / (1.0 - l_1))
                              / ((1.0 + l_1) * (1.0 - l_1)) - x31;
            const double u2 = -(k / rho_2) * 0.5 * log((1.0 + l_2) / (1.0 - l_2))
                              / ((1.0 + l_2) * (1.0 - l_2)) - x32;
            const double eps1 = q1 - x11, eps2 = q2 - x12;
            const double se1 = copysign(sig_mag(fabs(eps1), a), eps1);
            const double se2 = copysign(sig_mag(fabs(eps2), a), eps2);
            const double c2 = cos(q2), s2 = sin(q2), c12 = cos(q1 + q2), c1 = cos(q1);
            const double tn0 = theta_hat[i], tn1 = theta_hat[n + i],
                         tn2 = theta_hat[2 * n + i];
            const double th0 = theta[i], th1 = theta[n + i], th2 = theta[2 * n + i],
                         th3 = theta[3 * n + i], th4 = theta[4 * n + i];
            const double n11 = tn0 + tn1 + 2.0 * tn2 * c2, n12 = tn1 + tn2 * c2;
            const double tau1 = n11 * u1 + n12 * u2, tau2 = n12 * u1 + tn1 * u2;
            const double h = th2 * s2;
            const double cp = cpsi[i], sp = cpsi[n + i];
            const double r1 = tau1 + (ds * cp + dc * sp) - (-h * w2 * w1 - h * (w1 + w2) * w2)
                              - (th3 * grav * c1 + th4 * grav * c12);
            const double r2 = tau2 + (dc * cp - ds * sp) - h * w1 * w1 - th4 * grav * c12;
            const double m11 = th0 + th1 + 2.0 * th2 * c2, m12 = th1 + th2 * c2, m22 = th1;
            const double det = m11 * m22 - m12 * m12;
            out[i] = sx[i];
            out[n + i] = sy[i];
            out[2 * n + i] = w1;
            out[3 * n + i] = w2;
            out[4 * n + i] = (m22 * r1 - m12 * r2) / det;
            out[5 * n + i] = (m11 * r2 - m12 * r1) / det;
            out[6 * n + i] = x21 + a1 * se1;
            out[7 * n + i] = x22 + a1 * se2;
            out[8 * n + i] = x31 + a2 * se1 + u1;
            out[9 * n + i] = x32 + a2 * se2 + u2;
            out[10 * n + i] = a3 * se1;
            out[11 * n + i] = a3 * se2;
        }
    }
}

static void axpy(long m, double *restrict z, const double *restrict y, double c,
                 const double *restrict k) {
#pragma omp parallel for simd schedule(static)
    for (long j = 0; j < m; j++) z[j] = y[j] + c * k[j];
}

/* `count` RK4 steps of dt from t0, in place; returns the steps done (fewer: non-finite). */
long advance(const Problem *p, double *y, double t0, double dt, long count) {
    const long m = NC * p->n;
    double *k1 = malloc(5 * m * sizeof(double));
    if (k1 == NULL) return -1;
    double *k2 = k1 + m, *k3 = k2 + m, *k4 = k3 + m, *z = k4 + m;
    long s = 0;
    for (; s < count; s++) {
        const double t = t0 + s * dt;
        rhs(p, t, y, k1);
        axpy(m, z, y, 0.5 * dt, k1);
        rhs(p, t + 0.5 * dt, z, k2);
        axpy(m, z, y, 0.5 * dt, k2);
        rhs(p, t + 0.5 * dt, z, k3);
        axpy(m, z, y, dt, k3);
        rhs(p, t + dt, z, k4);
        int finite = 1;
#pragma omp parallel for simd schedule(static) reduction(&& : finite)
        for (long j = 0; j < m; j++) {
            y[j] += (dt / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            finite = finite && finite_bits(y[j]);
        }
        if (!finite) break;
    }
    free(k1);
    return s;
}
