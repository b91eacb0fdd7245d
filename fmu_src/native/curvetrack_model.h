/* CurvedTrack native runtime: the model equations (no FMI here; see curvetrack_fmi.c).
 *
 * The model file (fmu_src/model_file.py, schema curvetrack-model/1) describes
 *     H(s) = D + sum_k W_k / (s - p_k),   y = Re sum_k W_k x_k + D u,   dx_k/dt = p_k x_k + u
 * for m force channels (N) and displacements (m). The stepper advances x exactly for a
 * force that varies linearly over each communication step (first-order hold), as
 * fmu_src/stepper.py does; the two are tested equal.
 */
#ifndef CURVETRACK_MODEL_H
#define CURVETRACK_MODEL_H

#include <stddef.h>

#define CT_MAX_CHANNELS 64
#define CT_CACHE 8 /* discretisations kept (step sizes) */

typedef struct {
    int m;              /* channels (2 per contact) */
    int K;              /* poles (a complex pair counts once) */
    int n_contacts;
    double contacts[CT_MAX_CHANNELS / 2]; /* m from a fastener */
    double radius;      /* m (1e300: straight) */
    double spacing;     /* m */
    int fit_order;
    double *pr, *pi;    /* poles (rad/s), K each */
    double *wr, *wi;    /* W_k[i][j] at [(k * m + i) * m + j] */
    double *D;          /* m x m, m/N */
    int n_states;       /* real continuous states: 2 per complex pole, 1 per real, times m */
    unsigned long crc;  /* the model file's CRC-32 */
} ct_model;

/* Read and verify a model file. Returns 0, or -1 with a message in err. */
int ct_model_load(const char *path, ct_model *model, char *err, size_t errlen);
void ct_model_free(ct_model *model);

typedef struct {
    double h;
    double *Er, *Ei;     /* exp(p h), K */
    double *ar, *ai;     /* alpha(h), K */
    double *br, *bi;     /* beta(h), K */
    double *gr, *gi;     /* gamma after a pending step of the same h: alpha + E beta, K */
    double *F;           /* 2m x m: feedthrough of the displacement and velocity */
} ct_disc;

typedef struct {
    const ct_model *model;
    double *xr, *xi;     /* state x[k][j] at [k * m + j] (the state at the current point
                            without the contribution of the current input) */
    double *u;           /* forces at the current point (N) */
    double *u_prev;      /* forces at the previous point */
    double h;            /* pending interval (0: none, before the first step) */
    double *Ay, *Av;     /* output rows: y_i = Ay[i] . [xr; xi], likewise the velocity */
    double *F0;          /* 2m x m feedthrough before the first step: [D; Re sum W] */
    double *Wsum;        /* m x m: Re sum_k W_k */
    double *bprev;       /* workspace: gamma after a pending interval of another h, 2K */
    /* Output terms that do not depend on the current input (Ay.x, Av.x - D/h u_prev),
       computed when first asked for after x changes: a master may read the outputs
       several times per step while it iterates on the forces. */
    double by[CT_MAX_CHANNELS], bv[CT_MAX_CHANNELS];
    int by_ok, bv_ok;
    ct_disc cache[CT_CACHE];
    int n_cache, next_slot;
} ct_stepper;

int ct_stepper_init(ct_stepper *s, const ct_model *model);
void ct_stepper_free(ct_stepper *s);
/* Zero state (u0 == NULL) or static equilibrium under the constant forces u0. */
void ct_stepper_reset(ct_stepper *s, const double *u0);
void ct_stepper_set_input(ct_stepper *s, const double *u);
/* Displacements (m) and velocities (m/s) at the current point; either may be NULL. */
void ct_stepper_outputs(ct_stepper *s, double *y, double *v);
/* One-step compliance d y / d u (m/N), row-major m x m. */
void ct_stepper_compliance(ct_stepper *s, double *C);
/* Advance by h (s, finite and > 0; checked by the caller). Returns 0, -1 on no memory. */
int ct_stepper_step(ct_stepper *s, double h);

/* Model exchange: continuous states (real), derivatives and outputs at a point. */
void ct_me_get_states(const ct_stepper *s, double *x);
void ct_me_set_states(ct_stepper *s, const double *x);
void ct_me_derivatives(const ct_stepper *s, double *dx);
void ct_me_outputs(const ct_stepper *s, double *y, double *v);

/* Serialised state: number of doubles, and copying in and out. */
size_t ct_stepper_state_size(const ct_stepper *s);
void ct_stepper_get_state(const ct_stepper *s, double *buf);
void ct_stepper_set_state(ct_stepper *s, const double *buf);

#endif
