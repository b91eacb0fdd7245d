/* CurvedTrack native runtime: the coefficients of the first-order hold. See
 * curvetrack_hold.h. C99, libm only. */
#include "curvetrack_hold.h"

#include <math.h>
#include <stddef.h>

const double ct_inv_fact[CT_TAYLOR_MAX + 2] = {
    1.0, 1.0, 1.0 / 2, 1.0 / 6, 1.0 / 24, 1.0 / 120, 1.0 / 720, 1.0 / 5040, 1.0 / 40320,
    1.0 / 362880, 1.0 / 3628800, 1.0 / 39916800, 1.0 / 479001600, 1.0 / 6227020800.0,
    1.0 / 87178291200.0, 1.0 / 1307674368000.0, 1.0 / 20922789888000.0,
    1.0 / 355687428096000.0, 1.0 / 6402373705728000.0, 1.0 / 121645100408832000.0,
    1.0 / 2432902008176640000.0, 1.0 / 51090942171709440000.0,
    1.0 / 1124000727777607680000.0, 1.0 / 25852016738884976640000.0,
    1.0 / 620448401733239439360000.0, 1.0 / 15511210043330985984000000.0};

/* (e^z - 1)/z and (e^z - 1 - z)/z^2 for complex z = a + ib, as fmu_src/track_runtime/hold.py. */
static void phi12(double a, double b, double *p1r, double *p1i, double *p2r, double *p2i)
{
    if (hypot(a, b) < 1e-2) {
        /* Series: sum_{n=0}^{7} z^n/(n+1)! and z^n/(n+2)! (Horner), below |z|^8/9! < 3e-22
           of either; as _series in fmu_src/track_runtime/hold.py. */
        double r1 = ct_inv_fact[8], i1 = 0.0, r2 = ct_inv_fact[9], i2 = 0.0;
        int n;
        for (n = 6; n >= 0; n--) {
            const double t1 = r1 * a - i1 * b + ct_inv_fact[n + 1];
            const double t2 = r2 * a - i2 * b + ct_inv_fact[n + 2];
            i1 = r1 * b + i1 * a;
            i2 = r2 * b + i2 * a;
            r1 = t1;
            r2 = t2;
        }
        *p1r = r1;
        *p1i = i1;
        *p2r = r2;
        *p2i = i2;
    } else {
        /* e^z - 1 without cancellation: expm1(a) cos b - 2 sin^2(b/2) + i e^a sin b. */
        const double sh = sin(b / 2);
        const double er = expm1(a) * cos(b) - 2 * sh * sh, ei = exp(a) * sin(b);
        const double den = a * a + b * b;
        const double q1r = (er * a + ei * b) / den, q1i = (ei * a - er * b) / den;
        const double nr = er - a, ni = ei - b; /* e^z - 1 - z */
        const double z2r = a * a - b * b, z2i = 2 * a * b, d2 = z2r * z2r + z2i * z2i;
        *p1r = q1r;
        *p1i = q1i;
        *p2r = (nr * z2r + ni * z2i) / d2;
        *p2i = (ni * z2r - nr * z2i) / d2;
    }
}

void ct_hold_exact(const double *pr, const double *pi, int K, double h, double *Er,
                   double *Ei, double *ar, double *ai, double *br, double *bi, double *a1r,
                   double *a1i)
{
    int k;
    for (k = 0; k < K; k++) {
        const double a = pr[k] * h, b = pi[k] * h, ea = exp(a);
        double p1r, p1i, p2r, p2i;
        phi12(a, b, &p1r, &p1i, &p2r, &p2i);
        Er[k] = ea * cos(b);
        Ei[k] = ea * sin(b);
        br[k] = h * p2r;
        bi[k] = h * p2i;
        ar[k] = h * p1r - br[k];
        ai[k] = h * p1i - bi[k];
        if (a1r != NULL) {
            a1r[k] = h * p1r;
            a1i[k] = h * p1i;
        }
    }
}

/* The loops over the poles below run two poles per iteration, each through the same
   inline function: at -O2 the compiler then pairs them in vector registers (a loop over
   single poles stays scalar there), with the same arithmetic as one pole at a time. The
   functions must be inlined for that, whatever their size. */
#if defined(__GNUC__)
#define CT_PAIRED static inline __attribute__((always_inline)) void
#else
#define CT_PAIRED static inline void
#endif

int ct_hold_series_last(double wa, double r)
{
    double scale = wa * wa, wn = 2.0 * wa; /* 2 wa^(last-1) */
    int last = 2;
    /* 1/0.2419 and 1/0.1866, rounded up: the bounds of |phi1| and |phi2| (header) */
    scale = 4.2 * wa * r > scale ? 4.2 * wa * r : scale;
    scale = 5.5 * r * r > scale ? 5.5 * r * r : scale;
    while (last < CT_TAYLOR_MAX && wn * ct_inv_fact[last + 1] * scale > 0x1p-56) {
        wn *= wa;
        last++;
    }
    return last;
}

/* q <- q dl + c for pole k. */
CT_PAIRED horner_pole(int k, double dl, const double *restrict cr,
                      const double *restrict ci, double *restrict qr,
                      double *restrict qi)
{
    qr[k] = qr[k] * dl + cr[k];
    qi[k] = qi[k] * dl + ci[k];
}

/* q = l dl + c for pole k (the first step of Horner's scheme). */
CT_PAIRED first_horner_pole(int k, double dl, const double *restrict lr,
                            const double *restrict li, const double *restrict cr,
                            const double *restrict ci, double *restrict qr,
                            double *restrict qi)
{
    qr[k] = lr[k] * dl + cr[k];
    qi[k] = li[k] * dl + ci[k];
}

void ct_hold_series_table(const double *pr, const double *pi, int K, double *c, char *ok)
{
    int k, n;
    for (k = 0; k < K; k++) {
        double tr = 1.0, ti = 0.0; /* p^(n-2) */
        ok[k] = 1;
        c[k] = c[K + k] = c[2 * K + k] = c[3 * K + k] = 0.0;
        for (n = 2; n <= CT_TAYLOR_MAX; n++) {
            const int finite = isfinite(tr) && isfinite(ti);
            ok[k] = (char)(ok[k] && finite);
            c[2 * (size_t)n * K + k] = ok[k] ? tr * ct_inv_fact[n] : 0.0;
            c[(2 * (size_t)n + 1) * K + k] = ok[k] ? ti * ct_inv_fact[n] : 0.0;
            if (ok[k]) {
                const double r = tr * pr[k] - ti * pi[k];
                ti = tr * pi[k] + ti * pr[k];
                tr = r;
            }
        }
    }
}

void ct_hold_series_q(int K, int stride, int last, double dl, const double *restrict c,
                      double *restrict qr, double *restrict qi)
{
    const size_t S = (size_t)stride;
    const double *restrict lr = c + 2 * (size_t)last * S, *restrict li = lr + S;
    const double *restrict nr = lr - 2 * S, *restrict ni = nr + S;
    int k, n;
    if (last < 4) { /* q' = 0 (last 2) or c_3 */
        for (k = 0; k < K; k++) {
            qr[k] = last == 3 ? lr[k] : 0.0;
            qi[k] = last == 3 ? li[k] : 0.0;
        }
        return;
    }
    for (k = 0; k + 1 < K; k += 2) { /* the first step from the last power's coefficient */
        first_horner_pole(k, dl, lr, li, nr, ni, qr, qi);
        first_horner_pole(k + 1, dl, lr, li, nr, ni, qr, qi);
    }
    if (k < K) {
        first_horner_pole(k, dl, lr, li, nr, ni, qr, qi);
    }
    for (n = last - 2; n >= 3; n--) { /* Horner in dl, power by power over the poles */
        const double *restrict cr = c + 2 * (size_t)n * S, *restrict ci = cr + S;
        for (k = 0; k + 1 < K; k += 2) {
            horner_pole(k, dl, cr, ci, qr, qi);
            horner_pole(k + 1, dl, cr, ci, qr, qi);
        }
        if (k < K) {
            horner_pole(k, dl, cr, ci, qr, qi);
        }
    }
}

/* Pole k of ct_hold_derived; ih = 1/h; with_gamma (a constant at each call, so that each
   loop below is compiled for one case) adds g = alpha + E b. */
CT_PAIRED derived_pole(int k, double dl, double ih,
                       const double *restrict pr, const double *restrict pi,
                       const double *restrict qr, const double *restrict qi,
                       const double *restrict E0r, const double *restrict E0i,
                       const double *restrict A0r, const double *restrict A0i,
                       const double *restrict B0r, const double *restrict B0i,
                       double *restrict Er, double *restrict Ei, double *restrict br,
                       double *restrict bi, double *restrict ar, double *restrict ai,
                       int with_gamma, const double *restrict b_r,
                       const double *restrict b_i, double *restrict gr,
                       double *restrict gi)
{
    /* q = q' dl + 1/2, the series' last Horner step (ct_hold_series_q stops before it) */
    const double w_r = pr[k] * dl, w_i = pi[k] * dl, q_r = qr[k] * dl + 0.5, q_i = qi[k] * dl;
    const double wqr = w_r * q_r - w_i * q_i, wqi = w_r * q_i + w_i * q_r; /* w q */
    const double s1r = dl * (1.0 + wqr), s1i = dl * wqi; /* M1/p = dl (1 + w q) */
    const double e0r = E0r[k], e0i = E0i[k], a0r = A0r[k], a0i = A0i[k];
    const double tr = e0r * s1r - e0i * s1i, ti = e0r * s1i + e0i * s1r; /* E0 M1/p */
    const double bhr = B0r[k] + (a0r * s1r - a0i * s1i) + (dl * dl) * q_r;
    const double bhi = B0i[k] + (a0r * s1i + a0i * s1r) + (dl * dl) * q_i;
    const double e_r = e0r + (pr[k] * tr - pi[k] * ti); /* E0 + p E0 M1/p */
    const double e_i = e0i + (pr[k] * ti + pi[k] * tr);
    const double a_r = (a0r + tr) - bhr * ih, a_i = (a0i + ti) - bhi * ih;
    Er[k] = e_r;
    Ei[k] = e_i;
    br[k] = bhr * ih;
    bi[k] = bhi * ih;
    ar[k] = a_r;
    ai[k] = a_i;
    if (with_gamma) { /* as gamma_pole */
        gr[k] = a_r + (e_r * b_r[k] - e_i * b_i[k]);
        gi[k] = a_i + (e_r * b_i[k] + e_i * b_r[k]);
    }
}

void ct_hold_derived(int K, double dl, double h, const double *restrict pr,
                     const double *restrict pi, const double *restrict qr,
                     const double *restrict qi, const double *restrict E0r,
                     const double *restrict E0i, const double *restrict A0r,
                     const double *restrict A0i, const double *restrict B0r,
                     const double *restrict B0i, double *restrict Er, double *restrict Ei,
                     double *restrict br, double *restrict bi, double *restrict ar,
                     double *restrict ai, const double *restrict b_r,
                     const double *restrict b_i, double *restrict gr, double *restrict gi)
{
    const double ih = 1.0 / h;
    int k;
#define CT_DERIVED_POLE(k, g)                                                               \
    derived_pole(k, dl, ih, pr, pi, qr, qi, E0r, E0i, A0r, A0i, B0r, B0i, Er, Ei, br, bi, \
                 ar, ai, g, b_r, b_i, gr, gi)
    if (gr != NULL) {
        for (k = 0; k + 1 < K; k += 2) {
            CT_DERIVED_POLE(k, 1);
            CT_DERIVED_POLE(k + 1, 1);
        }
        if (k < K) {
            CT_DERIVED_POLE(k, 1);
        }
    } else {
        for (k = 0; k + 1 < K; k += 2) {
            CT_DERIVED_POLE(k, 0);
            CT_DERIVED_POLE(k + 1, 0);
        }
        if (k < K) {
            CT_DERIVED_POLE(k, 0);
        }
    }
#undef CT_DERIVED_POLE
}

CT_PAIRED moment_term(int o, double cy, double cv, const double *restrict my,
                      const double *restrict mv, double *restrict gy,
                      double *restrict gv)
{
    gy[o] += cy * my[o];
    gv[o] += cv * mv[o];
}

CT_PAIRED moment_end(int o, int Rm, double dl, double ih, const double *restrict mom,
                     double *restrict gy, double *restrict gv)
{
    gy[o] = (mom[o] + (gy[o] + mom[Rm + o] * dl)) * ih;
    gv[o] = (mom[2 * Rm + o] + (gv[o] + mom[3 * Rm + o] * dl)) * ih;
}

void ct_hold_moment_sums(int last, const double *restrict cy, const double *restrict cv,
                         const double *restrict mom, int Rm, double dl, double ih,
                         double *restrict gy, double *restrict gv)
{
    int n, o;
    for (o = 0; o < Rm; o++) {
        gy[o] = 0.0;
        gv[o] = 0.0;
    }
    for (n = last; n >= 2; n--) { /* two entries per iteration, as the loops above */
        const double *my = mom + (size_t)(n + 2) * Rm, *mv = my + Rm;
        for (o = 0; o + 1 < Rm; o += 2) {
            moment_term(o, cy[n], cv[n], my, mv, gy, gv);
            moment_term(o + 1, cy[n], cv[n], my, mv, gy, gv);
        }
        if (o < Rm) {
            moment_term(o, cy[n], cv[n], my, mv, gy, gv);
        }
    }
    for (o = 0; o + 1 < Rm; o += 2) {
        moment_end(o, Rm, dl, ih, mom, gy, gv);
        moment_end(o + 1, Rm, dl, ih, mom, gy, gv);
    }
    if (o < Rm) {
        moment_end(o, Rm, dl, ih, mom, gy, gv);
    }
}

/* g = alpha + E b for pole k. */
CT_PAIRED gamma_pole(int k, const double *restrict Er, const double *restrict Ei,
                     const double *restrict ar, const double *restrict ai,
                     const double *restrict br, const double *restrict bi,
                     double *restrict gr, double *restrict gi)
{
    gr[k] = ar[k] + (Er[k] * br[k] - Ei[k] * bi[k]);
    gi[k] = ai[k] + (Er[k] * bi[k] + Ei[k] * br[k]);
}

void ct_hold_gamma(int K, const double *restrict Er, const double *restrict Ei,
                   const double *restrict ar, const double *restrict ai,
                   const double *restrict br, const double *restrict bi, double *restrict gr,
                   double *restrict gi)
{
    int k;
    for (k = 0; k + 1 < K; k += 2) {
        gamma_pole(k, Er, Ei, ar, ai, br, bi, gr, gi);
        gamma_pole(k + 1, Er, Ei, ar, ai, br, bi, gr, gi);
    }
    if (k < K) {
        gamma_pole(k, Er, Ei, ar, ai, br, bi, gr, gi);
    }
}
