/* CurvedTrack native runtime: the model equations (no FMI here; see curvetrack_fmi.c).
 *
 * The model file (fmu_src/model_file.py, schema curvetrack-model/1) describes
 *     H(s) = D + sum_k W_k / (s - p_k),   y = Re sum_k W_k x_k + D u,   dx_k/dt = p_k x_k + u
 * for m force channels (N) and displacements (m). The stepper advances x exactly for a
 * force that varies linearly over each communication step (first-order hold), as
 * fmu_src/stepper.py does; the two are tested equal.
 *
 * Rolling contacts (schema curvetrack-model/2, fmu_src/rolling.py): the contacts roll at
 * speed v, and the displacement is
 *     u(t) = Re y_0(t) + sum_{n >= 1} Re(2 e^{i n Omega t} y_n(t)),   Omega = 2 pi v / L,
 * with y_n = sum_k W_nk x_nk the complex output of harmonic n's own pole set, plus the
 * quasi-static corrections Re(c_n C_n u_ref) for the forces u_ref of the last reset
 * (curvetrack_core.harmonic_fit.static_corrections). ct_track holds the parts (one for
 * fixed contacts) and applies the modulation.
 */
#ifndef CURVETRACK_MODEL_H
#define CURVETRACK_MODEL_H

#include <stddef.h>

#include "curvetrack_hold.h"

#define CT_MAX_CHANNELS 64
#define CT_MAX_TRACK 64 /* numeric "track" records (the build's Track fields) */
/* Exactly computed step sizes kept (anchors, least recently used out), each derived from;
   as CACHE_SIZE in stepper.py. */
#define CT_CACHE 32
/* Derived step sizes kept (oldest out): the pending interval's and the step's. A derived
   size costs a pass over the poles, less than searching and holding many; four keep their
   coefficients in the CPU's first-level cache. */
#define CT_DERIVED 4
/* A step within this relative distance of a kept step size is taken as that size (the
   model's time scale then differs from the host's by at most 1e-8 for that step): hosts
   pass steps that differ in the last bits (fmpy's (n+1)dt - n dt, up to ~2e-16 n
   relative), which would otherwise be discretised afresh at every call. As
   STEP_RTOL in stepper.py. */
#define CT_STEP_RTOL 1e-8
/* A new step size h is derived from the nearest exactly computed one (an anchor) h0 when
   |h - h0| <= CT_ANCHOR_RHO h0, else computed exactly and kept as a new anchor. Derived:
   e^{p h} = e^{p h0} e^{p (h - h0)}, the second factor (and the hold's phi functions) by
   a Taylor series in w = p (h - h0) truncated below 2^-56 of the coefficients
   (ct_hold_series_last), one series for the poles with |p| CT_ANCHOR_RHO h0 <=
   CT_DERIVE_W (so |w| <= CT_DERIVE_W and |p h| <= CT_SERIES_PH), a series of its own for
   each stiffer stable pole (its truncation bounded with its own phi values), the others
   computed exactly. The feedthrough of a derived size is the same series summed over the
   poles once per anchor (its moments, Re sum_k W_k e^{p_k h0} (p_k h0)^n), so a new size
   costs a pass over the poles, not over the poles times the output rows and channels.
   A derived size is never derived from, so every size is within one series of an exact
   one. The first size is always computed exactly, so a fixed-step run is unchanged; with
   a new size at every call, the last bits depend on which sizes were computed exactly.
   As ANCHOR_RHO (and CT_CACHE as ANCHORS) in fmu_src/track_runtime/hold.py. */
#define CT_ANCHOR_RHO (1.0 / 64)
#define CT_DERIVE_W (CT_SERIES_PH * CT_ANCHOR_RHO / (1.0 + CT_ANCHOR_RHO))

/* Changed supports under rolling contacts (fmu_src/track_runtime/local.py, the
   changed_supports block of fmu_src/track_runtime/model_file.py): n internal channels at
   fixed positions; the moving <-> fixed fit H(xi) = Re sum_k W_k(kind, type, xi)/(s - p_k)
   on a grid, the fixed <-> fixed receptance G and the change dK = a0 + a1 s + S(s), S the
   sleeper poles; Snew the changed support's own poles (its force output). */
#define CT_MAX_SUPPORT_DOFS CT_MAX_CHANNELS /* G is stepped as an n-channel model */
struct ct_model_s;
typedef struct {
    int n, kinds, X, K;
    double xi0, dxi;        /* grid (m) */
    int *j, *kind;          /* per channel: support index (z = j L), DOF kind */
    double *sign;           /* per channel: public sign of its force output */
    double *a0, *a1, *na0, *na1;
    double *pr, *pi;        /* K poles */
    double *Wr, *Wi;        /* [((kind * 2 + type) * X + x) * K + k] */
    struct ct_model_s *G, *S, *Snew; /* m = n; S, Snew NULL when without poles */
} ct_supports;

typedef struct ct_model_s {
    int m;              /* channels (2 per contact) */
    int K;              /* poles (a complex pair counts once) */
    int n_contacts;
    double contacts[CT_MAX_CHANNELS / 2]; /* m from a fastener */
    double radius;      /* m (1e300: straight) */
    double spacing;     /* m */
    int fit_order;
    int n_track;        /* numeric, finite "track" records, in file order */
    double track[CT_MAX_TRACK];
    double *pr, *pi;    /* poles (rad/s), K each */
    double *wr, *wi;    /* W_k[i][j] at [(k * m + i) * m + j] */
    double *D;          /* m x m, m/N */
    /* Model exchange's state basis (the state_basis record), or NULL: pole k has the
       rank[k] states z = Q_k x_k, row j of Q_k at [(k * m + j) * m + c] (rows orthonormal;
       real for a real pole). Without it, rank m and Q_k = I. */
    int *rank;
    double *qr, *qi;
    int n_states;       /* real continuous states: 2 per complex pole, 1 per real, times
                           the pole's rank */
    unsigned long crc;  /* the model file's CRC-32 */
    /* Rolling contacts (schema 2; rolling == 0 and no harmonics otherwise). */
    int rolling;
    double speed;                  /* m/s */
    int n_harmonics;
    int *harmonic_n;               /* n >= 1 of each harmonic */
    struct ct_model_s *harmonics;  /* each: m, K, poles, weights, D = 0 */
    int n_corrections;
    int *correction_n;             /* n >= 0 of each quasi-static correction */
    double *cr, *ci;               /* C_n (m/N), m x m each, row-major */
    ct_supports *sup;              /* changed supports (rolling only), or NULL */
} ct_model;

/* Read and verify a model file. Returns 0, or -1 with a message in err. */
int ct_model_load(const char *path, ct_model *model, char *err, size_t errlen);
void ct_model_free(ct_model *model);

typedef struct {
    double h;
    double *Er, *Ei;     /* exp(p h), K */
    double *ar, *ai;     /* alpha(h), K */
    double *br, *bi;     /* beta(h), K */
    double *gr, *gi;     /* gamma after a pending step of the same h: alpha + E beta, K
                            (computed when first needed: g_ok) */
    int g_ok;
    double *a1r, *a1i;   /* alpha + beta = (e^{ph} - 1)/p, K: what a derived size starts from */
    double *bhr, *bhi;   /* an anchor's beta h, K (NULL for a derived size) */
    double *F;           /* 2R x m: feedthrough of the displacement and velocity */
    /* An anchor (an exactly computed size) only: */
    unsigned long used;  /* when last looked up or derived from (least recently used out) */
    int n_exact;         /* poles with |p| CT_ANCHOR_RHO h > CT_DERIVE_W (or whose series
                            coefficients overflow): when a size is derived from this one,
                            each by its own series (stiff_last) or exactly */
    int *exact;          /* their indices */
    double *xphi;        /* their |phi1(ph)|, |phi2(ph)| (2 n_exact): each one's own series */
    double pser;         /* max |p| h over the other poles */
    int n_mom;           /* feedthrough moments computed so far (0: none), CT_TAYLOR_MAX + 4
                            at most */
    double *mom;         /* [n][R x m]: n = 0..3 Re sum W B0, W A0, W p B0, W p A0 (B0 =
                            beta h, A0 = alpha + beta), n >= 4 Re sum W E0 (p h)^(n-4),
                            over the derived poles */
} ct_disc;

typedef struct {
    const ct_model *model;
    int R;               /* output rows: m (real output) or 2m (real parts, then imaginary) */
    double *xr, *xi;     /* state x[k][j] at [k * m + j] (the state at the current point
                            without the contribution of the current input) */
    double *zr, *zi;     /* model exchange's states z_k = Q_k x_k at [k * m + j], j < rank
                            (NULL without a state basis): set by a solver or from x at a
                            reset, and what the derivatives read, so that they are exactly
                            p z + Q u (x = Q^H z is what the outputs read) */
    double *u;           /* forces at the current point (N) */
    double *u_prev;      /* forces at the previous point */
    double h;            /* pending interval (0: none, before the first step) */
    double *Ay, *Av;     /* output rows: y_i = Ay[i] . [xr; xi], likewise the velocity */
    double *F0;          /* 2R x m feedthrough before the first step: [D; sum W] */
    double *Wsum;        /* R x m: sum_k W_k (real parts, then imaginary) */
    double *Wsum_me;     /* R x m: sum_k W_k Q_k^H Q_k, model exchange's velocity
                            feedthrough (= Wsum without a state basis) */
    double *bprev;       /* workspace: gamma after a pending interval of another h, 2K */
    double *pbeta;       /* workspace: p beta of a discretisation, 2K */
    double *work;        /* workspace of a derivation: the series q (2K), the feedthrough
                            sums (2R m) */
    double *qc;          /* the series' coefficients p^(n-2)/n! (ct_hold_series_table) */
    char *series_ok;     /* per pole: its coefficients are finite */
    double *pabs;        /* |p_k| (1/s), K */
    /* Output terms that do not depend on the current input (Ay.x, Av.x - D/h u_prev),
       computed when first asked for after x changes: a master may read the outputs
       several times per step while it iterates on the forces. */
    double by[2 * CT_MAX_CHANNELS], bv[2 * CT_MAX_CHANNELS];
    int by_ok, bv_ok;
    ct_disc derived[CT_DERIVED]; /* derived sizes */
    int n_derived, next_slot;
    ct_disc anchors[CT_CACHE];   /* exactly computed sizes */
    int n_anchors;
    double derived_h[CT_DERIVED], anchor_h[CT_CACHE]; /* their h, side by side: the search */
    int order[CT_CACHE];         /* the anchors' slots by increasing h (binary search) */
    int n_ordered;
    unsigned long clock;         /* lookups so far: the anchors' use stamps */
    ct_disc *pend;               /* the pending interval's discretisation (when its h is
                                    s->h; a slot is reused for another h) */
} ct_stepper;

/* complex_output: R = 2m rows, the real and imaginary parts of sum W x + D u. */
int ct_stepper_init(ct_stepper *s, const ct_model *model, int complex_output);
void ct_stepper_free(ct_stepper *s);
/* Zero state (u0 == NULL) or static equilibrium under the constant forces u0. */
void ct_stepper_reset(ct_stepper *s, const double *u0);
void ct_stepper_set_input(ct_stepper *s, const double *u);
/* Displacements (m) and velocities (m/s) at the current point, R each; either may be NULL. */
void ct_stepper_outputs(ct_stepper *s, double *y, double *v);
/* One-step compliance d y / d u (m/N), row-major R x m. */
void ct_stepper_compliance(ct_stepper *s, double *C);
/* Advance by h (s, finite and > 0; checked by the caller), or by a kept step size within
   CT_STEP_RTOL of it. Returns 0, -1 on no memory. */
int ct_stepper_step(ct_stepper *s, double h);

/* Model exchange: continuous states (real), derivatives and outputs at a point. The
   states of pole k are z = Q_k x_k (the model's state basis); setting them sets
   x_k = Q_k^H z, and ct_me_project keeps only that part of a state set otherwise (a
   reset), so that the outputs are always those of the states. */
void ct_me_project(ct_stepper *s);
void ct_me_get_states(const ct_stepper *s, double *x);
void ct_me_set_states(ct_stepper *s, const double *x);
void ct_me_derivatives(const ct_stepper *s, double *dx);
void ct_me_outputs(const ct_stepper *s, double *y, double *v);

/* Serialised state: number of doubles, and copying in and out. */
size_t ct_stepper_state_size(const ct_stepper *s);
void ct_stepper_get_state(const ct_stepper *s, double *buf);
void ct_stepper_set_state(ct_stepper *s, const double *buf);

/* The changed supports' run-time state and the current point (see ct_track). */
typedef struct {
    const ct_supports *sp;
    int m;
    double *Ar, *Ai, *Cr, *Ci;  /* K x n modal states, without the pending end-point term */
    double *br, *bi;            /* the pending interval's beta, K */
    double disc_h;              /* step of the kept modal coefficients below (0: none) */
    double *cEr, *cEi, *calr, *cali, *cbr, *cbi; /* e^{ph}, alpha, beta of disc_h, K */
    ct_stepper G, S, Snew;
    double F[CT_MAX_CHANNELS];
    int inside;                 /* a contact is inside the window */
    double *Rr, *Ri, *dRr, *dRi; /* residues at the contacts and their x slope, n x m x K */
    double *f0, *Phi, *uD0, *MuD, *vD0, *MvD, *uC0, *MC, *vC0, *MvC, *dC;
    double *f, *uD, *vD, *uC, *vC;
    double *work;
} ct_sup_run;

/* The whole track model: part 0 the model itself, parts 1.. the harmonics (rolling). */
typedef struct {
    const ct_model *model;
    int n_parts;
    ct_stepper *parts;
    double omega;  /* rad/s: 2 pi v / L (0 for fixed contacts) */
    double t;      /* s since the last reset: the contacts have rolled v t */
    double u[CT_MAX_CHANNELS];
    double u_ref[CT_MAX_CHANNELS]; /* the forces of the last reset (N) */
    double *ycr, *yci;  /* C_n u_ref for each correction (m each, m): fixed until a reset */
    ct_sup_run *sup;    /* changed supports, or NULL */
} ct_track;

int ct_track_init(ct_track *tr, const ct_model *model);
void ct_track_free(ct_track *tr);
void ct_track_reset(ct_track *tr, const double *u0);
void ct_track_set_input(ct_track *tr, const double *u);
void ct_track_outputs(ct_track *tr, double *y, double *v);
void ct_track_compliance(ct_track *tr, double *C);
int ct_track_step(ct_track *tr, double h);
/* Model exchange at time t since the start (the modulation's phase). */
int ct_track_n_states(const ct_track *tr);
void ct_track_me_project(ct_track *tr);
void ct_track_me_get_states(const ct_track *tr, double *x);
void ct_track_me_set_states(ct_track *tr, const double *x);
void ct_track_me_derivatives(const ct_track *tr, double *dx);
/* force / |p| for each state, in the order of the states. */
void ct_track_me_nominals(const ct_track *tr, double force, double *x);
void ct_track_me_outputs(const ct_track *tr, double t, double *y, double *v);
/* Zero states, forces (current and previous) and reference forces, keeping the time and
   the pending step of every part: what is left of the outputs is then linear in what is
   set next (directional derivatives). */
void ct_track_zero(ct_track *tr);
/* The force of the rail on each changed support DOF at the current point (N or N m). */
void ct_track_support_forces(ct_track *tr, double *out);
size_t ct_track_state_size(const ct_track *tr);
void ct_track_get_state(const ct_track *tr, double *buf);
void ct_track_set_state(ct_track *tr, const double *buf);

#endif
