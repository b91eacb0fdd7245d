/* CurvedTrack native runtime: the coefficients of the first-order hold.
 *
 * For a pole p and a step h, the exact solution of dx/dt = p x + u over the step, with u
 * varying linearly from u(t) to u(t + h), is
 *     x(t + h) = E x(t) + alpha u(t) + beta u(t + h),
 *     E = e^{ph},  alpha + beta = (e^{ph} - 1)/p,  beta h = (e^{ph} - 1 - ph)/p^2
 * (module docstring of fmu_src/track_runtime/hold.py). These functions compute them,
 * exactly or derived from those of a nearby step h0, for arrays of K poles p = pr + i pi
 * (1/s). They work on arrays only (no model, no stepper), in a file of their own so that
 * the derivation's loops, which the compiler runs two poles at a time, keep the promise
 * that their arrays do not overlap (restrict) whatever calls them. */
#ifndef CURVETRACK_HOLD_H
#define CURVETRACK_HOLD_H

#define CT_TAYLOR_MAX 24 /* the series' last power at most (|w| <= 1 needs 19) */
/* The largest |p h0| of a pole whose coefficients are derived by ct_hold_series_last's
   series (h0 the size derived from). */
#define CT_SERIES_PH 4.0625

/* 1/n!, n = 0..CT_TAYLOR_MAX + 1. */
extern const double ct_inv_fact[CT_TAYLOR_MAX + 2];

/* E, alpha and beta of step h (s) for the K poles and, when a1r is not NULL,
   alpha + beta = (e^{ph} - 1)/p. */
void ct_hold_exact(const double *pr, const double *pi, int K, double h, double *Er,
                   double *Ei, double *ar, double *ai, double *br, double *bi, double *a1r,
                   double *a1i);

/* The series' coefficients p^(n-2)/n! of the K poles for n = 2..CT_TAYLOR_MAX, into c:
   the real parts of power n at c[2 n K + k], the imaginary at c[(2 n + 1) K + k] (the
   entries n < 2 zero). A pole so stiff that a power overflows gets 0 from there on and
   ok[k] = 0 (such a pole is computed exactly at any step size the runtime can take).
   c holds 2 (CT_TAYLOR_MAX + 1) K doubles. */
void ct_hold_series_table(const double *pr, const double *pi, int K, double *c, char *ok);

/* The last power of the series q (ct_hold_series_q) for a size h = h0 + dl derived from h0
   with |w| = |p dl| <= wa at every pole and r = |dl| / min(h, h0), for poles with
   |p h0| <= CT_SERIES_PH and |dl| <= h0 / 2. Truncating q after w^(n-2)/n! leaves a
   remainder below 2 wa^(n-1)/(n+1)!, which reaches E = E0 (1 + w + w^2 q) times w^2,
   (e^{ph} - 1)/p = A0 + E0 dl (1 + w q) times |w| r / |phi1(ph)| and beta h (the dl^2 q
   term) times r^2 / |phi2(ph)| (relative errors; phi1 = (e^z - 1)/z,
   phi2 = (e^z - 1 - z)/z^2). On the disc |z| <= CT_SERIES_PH, |phi1| >= 0.2419 and
   |phi2| >= 0.1866 (their minima, at z = -CT_SERIES_PH), so the series ends at the first
   n with 2 wa^(n-1)/(n+1)! max(wa^2, 4.2 wa r, 5.5 r^2) <= 2^-56: each coefficient within
   a quarter of its last bit of the exact value, before rounding. */
int ct_hold_series_last(double wa, double r);

/* q' = sum_{n=3}^{last} w^(n-3) p/n! (0 for last = 2) with w = p dl for K poles, as a
   polynomial in the real dl with the coefficients of ct_hold_series_table
   (2 <= last <= CT_TAYLOR_MAX): the series q = sum_{n=2}^{last} w^(n-2)/n! = q' dl + 1/2
   but its last Horner step, which ct_hold_derived takes. c is the table of stride poles
   (stride >= K), from the first of the K (c + k for poles k .. k + K - 1). */
void ct_hold_series_q(int K, int stride, int last, double dl, const double *restrict c,
                      double *restrict qr, double *restrict qi);

/* E, beta and alpha of step h = h0 + dl (s) from those of h0 (E0, A0 = alpha0 + beta0,
   B0 = beta0 h0) and q' of ct_hold_series_q (q = q' dl + 1/2), with w = p dl and
   M1 = e^w - 1 = w + w^2 q, M1/p = dl (1 + w q): (E - 1)/p = A0 + E0 M1/p,
   E = E0 + p (E0 M1/p), beta h = beta0 h0 + A0 M1/p + dl^2 q. No division by p, so slow
   and stiff poles alike keep their accuracy. With gr not NULL, also gamma g = alpha + E b
   (ct_hold_gamma) for the pending interval's beta b (the step's own, in the same pass). */
void ct_hold_derived(int K, double dl, double h, const double *restrict pr,
                     const double *restrict pi, const double *restrict qr,
                     const double *restrict qi, const double *restrict E0r,
                     const double *restrict E0i, const double *restrict A0r,
                     const double *restrict A0i, const double *restrict B0r,
                     const double *restrict B0i, double *restrict Er, double *restrict Ei,
                     double *restrict br, double *restrict bi, double *restrict ar,
                     double *restrict ai, const double *restrict b_r,
                     const double *restrict b_i, double *restrict gr, double *restrict gi);

/* A derived size's feedthrough sums from an anchor's moments M_n (Rm entries each,
   ct_disc.mom in curvetrack_model.h), d = dl and 1/h = ih:
   gy[o] = (M_0 + ((sum_{n=last}^{2} cy[n] M_{n+2}) + M_1 d)) / h and
   gv[o] = (M_2 + ((sum_{n=last}^{2} cv[n] M_{n+3}) + M_3 d)) / h, each summed from the
   highest power down. */
void ct_hold_moment_sums(int last, const double *restrict cy, const double *restrict cv,
                         const double *restrict mom, int Rm, double dl, double ih,
                         double *restrict gy, double *restrict gv);

/* g = alpha + E b: what multiplies the force at the start of a step of coefficients E,
   alpha after a pending interval whose beta is b (gamma). */
void ct_hold_gamma(int K, const double *restrict Er, const double *restrict Ei,
                   const double *restrict ar, const double *restrict ai,
                   const double *restrict br, const double *restrict bi, double *restrict gr,
                   double *restrict gi);

#endif
