/* CurvedTrack native runtime: the model's side of the FMI interface (fmi2_model.h); the
 * equations are in curvetrack_model.c, the FMI plumbing in fmi2_plumbing.c.
 *
 * Variables: the table fmu_src/track_variables.py, whose value references curvetrack_vr.h
 * gives as the first one of each group (ct_vr_<group>) for the build's sizes (ct_sizes):
 * the forces (inputs, N), displacements, velocities, one-step compliances, the rolled
 * distance (rolling contacts), the build's and the track's calculated parameters, the
 * Boolean start_in_equilibrium, the Integer fit_order, then the continuous states and
 * their derivatives.
 * Channel order vertical_1, lateral_1, ...
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "curvetrack_model.h"
#include "curvetrack_vr.h"
#include "fmi2_model.h"

const char FM_MODEL_NAME[] = "CurvedTrack";
const char FM_RESOURCE_FILE[] = "curvetrack_model.txt";
const int FM_MODEL_EXCHANGE = 1;

struct fm_model {
    ct_model model;
    ct_track tr;
    ct_sizes sz; /* the variable table's sizes of this build */
    fmi2Type type;
    int start_eq;
};

#define SAY(...) snprintf(err, errlen, __VA_ARGS__)

static int m_of(const fm_model *c) { return c->model.m; }
static fmi2ValueReference vr_bool(const fm_model *c) { return ct_vr_start_in_equilibrium(&c->sz); }
static fmi2ValueReference vr_int(const fm_model *c) { return ct_vr_fit_order(&c->sz); }
static fmi2ValueReference vr_end(const fm_model *c) { return ct_vr_end(&c->sz); }

fm_model *fm_instantiate(const char *path, const char *guid, fmi2Type type, char *err,
                         size_t errlen)
{
    char expect[64];
    fm_model *c = calloc(1, sizeof *c);
    if (c == NULL) {
        SAY("out of memory");
        return NULL;
    }
    c->type = type;
    c->start_eq = 1;
    if (ct_model_load(path, &c->model, err, errlen) != 0) {
        free(c);
        return NULL;
    }
    snprintf(expect, sizeof expect, "{curvetrack-model-%08lx}", c->model.crc);
    if (guid == NULL || strcmp(guid, expect) != 0) {
        SAY("GUID %s does not match the model file (expected %s)", guid ? guid : "(null)",
            expect);
        ct_model_free(&c->model);
        free(c);
        return NULL;
    }
    if (type == fmi2ModelExchange && c->model.sup != NULL) {
        /* The changed supports' modal states are stepped with inputs weighted by the
           contacts' positions; this build is described for co-simulation only. */
        SAY("this CurvedTrack FMU rolls over changed supports and is built for "
            "co-simulation only; instantiate it as fmi2CoSimulation");
        ct_model_free(&c->model);
        free(c);
        return NULL;
    }
    if (ct_track_init(&c->tr, &c->model) != 0) {
        SAY("out of memory");
        ct_model_free(&c->model);
        free(c);
        return NULL;
    }
    c->sz.m = (unsigned)c->model.m;
    c->sz.n = (unsigned)c->model.n_contacts;
    c->sz.r = c->model.rolling ? 1u : 0u;
    c->sz.n_track = (unsigned)c->model.n_track;
    c->sz.n_x = (unsigned)ct_track_n_states(&c->tr);
    c->sz.n_s = c->model.sup != NULL ? (unsigned)c->model.sup->n : 0u;
    return c;
}

void fm_free(fm_model *c)
{
    if (c == NULL) {
        return;
    }
    ct_track_free(&c->tr);
    ct_model_free(&c->model);
    free(c);
}

void fm_reset(fm_model *c)
{
    ct_track_reset(&c->tr, NULL);
    c->start_eq = 1;
}

/* The starting state: static equilibrium under the current forces, or zero. In model
   exchange, the part of it the states represent (the model's state basis), so that the
   outputs are those of the states a solver reads. */
static void start(fm_model *c)
{
    double u[CT_MAX_CHANNELS];
    memcpy(u, c->tr.u, sizeof(double) * (size_t)m_of(c));
    ct_track_reset(&c->tr, c->start_eq ? u : NULL);
    if (c->type == fmi2ModelExchange) {
        ct_track_me_project(&c->tr);
    }
}

void fm_exit_initialization(fm_model *c) { start(c); }

/* Outputs read during initialisation already show the starting state. */
static void equilibrium_preview(fm_model *c, fm_phase ph)
{
    if (ph == FM_INIT || ph == FM_INSTANTIATED) {
        start(c);
    }
}

fmi2Status fm_get_real(fm_model *c, fm_phase ph, double t, const fmi2ValueReference vr[],
                       size_t nvr, fmi2Real value[], char *err, size_t errlen)
{
    double y[CT_MAX_CHANNELS], v[CT_MAX_CHANNELS], C[CT_MAX_CHANNELS * CT_MAX_CHANNELS];
    double *xs = NULL, sforce[CT_MAX_SUPPORT_DOFS];
    int have_y = 0, have_v = 0, have_C = 0, have_x = 0, have_s = 0;
    const int m = m_of(c), me = c->type == fmi2ModelExchange;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= vr_end(c) || vr[i] == vr_bool(c) || vr[i] == vr_int(c)) {
            SAY("valueReference %u is not a Real variable (valid: 0..%u and %u..%u)",
                (unsigned)vr[i], (unsigned)vr_bool(c) - 1, (unsigned)vr_int(c) + 1,
                (unsigned)vr_end(c) - 1);
            return fmi2Error;
        }
    }
    equilibrium_preview(c, ph);
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference r = vr[i];
        if (r < ct_vr_disp(&c->sz)) {
            value[i] = c->tr.u[r];
        } else if (r < ct_vr_vel(&c->sz)) {
            if (!have_y) {
                if (me) {
                    ct_track_me_outputs(&c->tr, t, y, NULL);
                } else {
                    ct_track_outputs(&c->tr, y, NULL);
                }
                have_y = 1;
            }
            value[i] = y[r - ct_vr_disp(&c->sz)];
        } else if (r < ct_vr_compliance(&c->sz)) {
            if (!have_v) {
                if (me) {
                    ct_track_me_outputs(&c->tr, t, NULL, v);
                } else {
                    ct_track_outputs(&c->tr, NULL, v);
                }
                have_v = 1;
            }
            value[i] = v[r - ct_vr_vel(&c->sz)];
        } else if (r < ct_vr_travelled(&c->sz)) {
            if (!have_C) {
                if (me) {
                    memcpy(C, c->model.D, sizeof(double) * (size_t)(m * m));
                } else {
                    ct_track_compliance(&c->tr, C);
                }
                have_C = 1;
            }
            value[i] = C[r - ct_vr_compliance(&c->sz)];
        } else if (r < ct_vr_support_force(&c->sz)) {
            value[i] = c->model.speed * (me ? t : c->tr.t); /* travelled_m */
        } else if (r < ct_vr_build(&c->sz)) {
            if (!have_s) {
                ct_track_support_forces(&c->tr, sforce);
                have_s = 1;
            }
            value[i] = sforce[r - ct_vr_support_force(&c->sz)];
        } else if (r < ct_vr_track(&c->sz)) {
            /* radius, spacing, the contact positions, (rolling) speed */
            const unsigned k = r - ct_vr_build(&c->sz), n = c->sz.n;
            value[i] = k == 0      ? c->model.radius
                       : k == 1    ? c->model.spacing
                       : k < 2 + n ? c->model.contacts[k - 2]
                                   : c->model.speed;
        } else if (r < ct_vr_start_in_equilibrium(&c->sz)) {
            value[i] = c->model.track[r - ct_vr_track(&c->sz)];
        } else {
            const size_t nx = c->sz.n_x;
            if (!have_x) {
                xs = malloc(sizeof(double) * 2 * nx);
                if (xs == NULL) {
                    SAY("out of memory");
                    return fmi2Error;
                }
                ct_track_me_get_states(&c->tr, xs);
                ct_track_me_derivatives(&c->tr, xs + nx);
                have_x = 1;
            }
            value[i] = xs[r - ct_vr_state(&c->sz)];
        }
    }
    free(xs);
    return fmi2OK;
}

fmi2Status fm_set_real(fm_model *c, fm_phase ph, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[], char *err, size_t errlen)
{
    static const char *dir[2] = {"vertical", "lateral"};
    size_t i;
    (void)ph;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= ct_vr_disp(&c->sz)) {
            SAY("valueReference %u cannot be set: only the forces (0..%d) are inputs; the "
                "build parameters describe the FMU (rebuild it with curvetrack build-fmu to "
                "change them)", (unsigned)vr[i], m_of(c) - 1);
            return fmi2Error;
        }
        if (!isfinite(value[i])) {
            SAY("input force_%s_%u = %g is not finite; forces must be finite numbers in N "
                "(the previous value is kept)", dir[vr[i] % 2], (unsigned)(vr[i] / 2 + 1),
                value[i]);
            return fmi2Error;
        }
    }
    {
        double u[CT_MAX_CHANNELS];
        memcpy(u, c->tr.u, sizeof(double) * (size_t)m_of(c));
        for (i = 0; i < nvr; i++) {
            u[vr[i]] = value[i];
        }
        ct_track_set_input(&c->tr, u);
    }
    return fmi2OK;
}

/* Each of vr[] is the one variable of its type at `want` (start_in_equilibrium, the Boolean;
   fit_order, the Integer). */
static fmi2Status only(fmi2ValueReference want, const char *kind, const char *name,
                       const fmi2ValueReference vr[], size_t nvr, char *err, size_t errlen)
{
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != want) {
            SAY("%s valueReference %u does not exist (valid: %u, %s)", kind, (unsigned)vr[i],
                (unsigned)want, name);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

static fmi2Status booleans_exist(const fm_model *c, const fmi2ValueReference vr[], size_t nvr,
                                 char *err, size_t errlen)
{
    return only(vr_bool(c), "Boolean", "start_in_equilibrium", vr, nvr, err, errlen);
}

fmi2Status fm_get_boolean(fm_model *c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[], char *err, size_t errlen)
{
    size_t i;
    if (booleans_exist(c, vr, nvr, err, errlen) != fmi2OK) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        value[i] = c->start_eq ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fm_set_boolean(fm_model *c, fm_phase ph, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[], char *err, size_t errlen)
{
    size_t i;
    if (booleans_exist(c, vr, nvr, err, errlen) != fmi2OK) {
        return fmi2Error;
    }
    if (nvr > 0 && ph != FM_INSTANTIATED && ph != FM_INIT) {
        SAY("start_in_equilibrium can only be set before fmi2ExitInitializationMode");
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        c->start_eq = value[i] ? 1 : 0;
    }
    return fmi2OK;
}

static fmi2Status integers_exist(const fm_model *c, const fmi2ValueReference vr[], size_t nvr,
                                 char *err, size_t errlen)
{
    return only(vr_int(c), "Integer", "fit_order", vr, nvr, err, errlen);
}

fmi2Status fm_get_integer(fm_model *c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[], char *err, size_t errlen)
{
    size_t i;
    if (integers_exist(c, vr, nvr, err, errlen) != fmi2OK) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        value[i] = c->model.fit_order;
    }
    return fmi2OK;
}

fmi2Status fm_set_integer(fm_model *c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[], char *err, size_t errlen)
{
    (void)value;
    if (integers_exist(c, vr, nvr, err, errlen) != fmi2OK) {
        return fmi2Error;
    }
    if (nvr == 0) {
        return fmi2OK;
    }
    SAY("fit_order (valueReference %u) is fixed by the build (calculatedParameter); rebuild "
        "the FMU to change it", (unsigned)vr_int(c));
    return fmi2Error;
}

const int FM_DIRECTIONAL = 1;

/* The model is linear in its states and forces, plus constant terms (the rolling contacts'
   quasi-static corrections for the reference forces): a directional derivative is the
   output of the model with everything zeroed but the seeds (exact, no difference quotient).
   Evaluated on the instance itself, whose state is saved first and restored after. */
fmi2Status fm_directional_derivative(fm_model *c, fm_phase ph, double t,
                                     const fmi2ValueReference unknown[], size_t n_unknown,
                                     const fmi2ValueReference known[], size_t n_known,
                                     const fmi2Real dv[], fmi2Real dz[], char *err, size_t errlen)
{
    const unsigned m = c->sz.m, nx = c->sz.n_x, x0 = ct_vr_state(&c->sz);
    const unsigned d0 = ct_vr_derivative(&c->sz);
    const int me = c->type == fmi2ModelExchange;
    double u[CT_MAX_CHANNELS];
    double *saved, *xs;
    fmi2Status status;
    size_t i;
    if (c->model.sup != NULL) {
        SAY("fmi2GetDirectionalDerivative: this FMU rolls over changed supports and does not "
            "provide directional derivatives (providesDirectionalDerivative is false); use "
            "the compliance outputs");
        return fmi2Error;
    }
    for (i = 0; i < n_known; i++) {
        const fmi2ValueReference r = known[i];
        const int state = me && r >= x0 && r < x0 + nx;
        if (r >= m && !state) {
            SAY("fmi2GetDirectionalDerivative: known valueReference %u is neither a force "
                "input (0..%u)%s", (unsigned)r, m - 1,
                me ? " nor a continuous state" : " (co-simulation: the inputs only)");
            return fmi2Error;
        }
        if (state && ph == FM_INIT) {
            SAY("fmi2GetDirectionalDerivative: during initialisation the states follow from "
                "the forces; valueReference %u (a state) is a known only afterwards",
                (unsigned)r);
            return fmi2Error;
        }
        if (!isfinite(dv[i])) {
            SAY("fmi2GetDirectionalDerivative: seed %g of valueReference %u is not finite",
                dv[i], (unsigned)r);
            return fmi2Error;
        }
    }
    for (i = 0; i < n_unknown; i++) {
        const fmi2ValueReference r = unknown[i];
        const int output = r >= ct_vr_disp(&c->sz) && r < ct_vr_build(&c->sz);
        if (!output && !(me && r >= d0 && r < d0 + nx)) {
            SAY("fmi2GetDirectionalDerivative: unknown valueReference %u is neither an output "
                "(%u..%u)%s", (unsigned)r, (unsigned)ct_vr_disp(&c->sz),
                (unsigned)ct_vr_build(&c->sz) - 1, me ? " nor a state derivative" : "");
            return fmi2Error;
        }
    }
    saved = malloc(sizeof(double) * fm_state_size(c));
    xs = calloc((size_t)nx + 1, sizeof(double));
    if (saved == NULL || xs == NULL) {
        free(saved);
        free(xs);
        SAY("out of memory");
        return fmi2Error;
    }
    fm_get_state(c, saved);
    ct_track_zero(&c->tr);
    memset(u, 0, sizeof u);
    for (i = 0; i < n_known; i++) {
        if (known[i] < m) {
            u[known[i]] += dv[i];
        } else {
            xs[known[i] - x0] += dv[i];
        }
    }
    ct_track_set_input(&c->tr, u);
    if (me) {
        ct_track_me_set_states(&c->tr, xs);
    }
    status = fm_get_real(c, ph, t, unknown, n_unknown, dz, err, errlen);
    for (i = 0; i < n_unknown; i++) {
        /* The compliances and the rolled distance do not depend on states or forces. */
        if (unknown[i] >= ct_vr_compliance(&c->sz) && unknown[i] < ct_vr_build(&c->sz)) {
            dz[i] = 0.0;
        }
    }
    fm_set_state(c, saved);
    free(saved);
    free(xs);
    return status;
}

fmi2Status fm_do_step(fm_model *c, double t, double h, char *err, size_t errlen)
{
    (void)t;
    /* Any h: every part is stepped exactly for forces linear over the step and the
       modulation is taken at the new point, so a step coarse against the fastener-passing
       period needs no sub-steps. */
    if (ct_track_step(&c->tr, h) != 0) {
        SAY("out of memory");
        return fmi2Error;
    }
    return fmi2OK;
}

/* The track's state, then start_in_equilibrium. */
size_t fm_state_size(const fm_model *c) { return ct_track_state_size(&c->tr) + 1; }

void fm_get_state(const fm_model *c, double *buf)
{
    ct_track_get_state(&c->tr, buf);
    buf[ct_track_state_size(&c->tr)] = c->start_eq;
}

void fm_set_state(fm_model *c, const double *buf)
{
    ct_track_set_state(&c->tr, buf);
    c->start_eq = buf[ct_track_state_size(&c->tr)] != 0.0;
}

size_t fm_n_states(const fm_model *c) { return (size_t)ct_track_n_states(&c->tr); }

void fm_get_states(fm_model *c, fm_phase ph, double *x)
{
    equilibrium_preview(c, ph);
    ct_track_me_get_states(&c->tr, x);
}

void fm_set_states(fm_model *c, const double *x) { ct_track_me_set_states(&c->tr, x); }

fmi2Status fm_derivatives(fm_model *c, fm_phase ph, double t, double *dx, char *err,
                          size_t errlen)
{
    (void)t; /* the modulation of the rolling contacts is in the outputs only */
    (void)err;
    (void)errlen;
    equilibrium_preview(c, ph);
    ct_track_me_derivatives(&c->tr, dx);
    return fmi2OK;
}

/* A state is a force integral (N s): a force F held on its channel gives F/|p| at pole p,
   so the nominal is that of a 10 kN wheel-rail force. */
#define CT_NOMINAL_FORCE 1e4

void fm_nominals(const fm_model *c, double *x) { ct_track_me_nominals(&c->tr, CT_NOMINAL_FORCE, x); }
