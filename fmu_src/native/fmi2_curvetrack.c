/* CurvedTrack native runtime: the FMI 2.0 plumbing (co-simulation and model exchange).
 *
 * The equations are in curvetrack_model.c. Variables (value references, all Real unless
 * noted), for m = 2n channels of n contacts, channel order vertical_1, lateral_1, ...:
 *   0 .. m-1            force_<c>        input, N (wheel on rail; down / outward positive)
 *   m .. 2m-1           disp_<c>         output, m
 *   2m .. 3m-1          vel_<c>          output, m/s
 *   3m .. 3m+m*m-1      compliance_a__b  output, m/N (one-step compliance; D in ME)
 *   P = 3m+m*m          radius_m, fastener_spacing_m, contact_position_i_m (n),
 *                       fit_order: calculated parameters
 *   S = P+3+n           the n_x continuous states, then their n_x derivatives
 *   Boolean 0           start_in_equilibrium (parameter)
 * A refused call returns fmi2Error (fmi2Discard for a step size <= 0) with a logged
 * message and changes nothing; the instance stays usable.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "curvetrack_model.h"
#include "fmi2Functions.h"

typedef enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_EVENT, ST_CONT, ST_TERMINATED } phase;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[256];
    fmi2Type type;
    int logging;
    ct_model model;
    ct_stepper st;
    phase ph;
    int start_eq;
    double time;
    int n; /* contacts */
} inst_t;

typedef struct {
    phase ph;
    int start_eq;
    double time;
    size_t n;
    double data[1]; /* ct_stepper_state_size doubles */
} saved_t;

static void say(inst_t *c, fmi2Status status, const char *category, const char *fmt, ...)
{
    char msg[1024];
    va_list ap;
    if (c == NULL || c->cb.logger == NULL || (status == fmi2OK && !c->logging)) {
        return;
    }
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", msg);
}

#define REFUSE(c, status, ...)                                   \
    do {                                                         \
        say((c), (status), "logStatusError", __VA_ARGS__);       \
        return (status);                                         \
    } while (0)

static int m_of(const inst_t *c) { return c->model.m; }
static fmi2ValueReference P_of(const inst_t *c) { return (fmi2ValueReference)(3 * m_of(c) + m_of(c) * m_of(c)); }
static fmi2ValueReference S_of(const inst_t *c) { return P_of(c) + 3 + (fmi2ValueReference)c->n; }
static fmi2ValueReference end_of(const inst_t *c) { return S_of(c) + 2 * (fmi2ValueReference)c->model.n_states; }

/* File path from a file: URI (file:///a/b, file:/a/b, or a plain path), %XX decoded. */
static int uri_to_path(const char *uri, char *out, size_t len)
{
    size_t i = 0;
    const char *p = uri;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) {
            p += 9;
        }
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    for (; *p && i + 1 < len; p++) {
        if (*p == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            out[i++] = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            out[i++] = *p;
        }
    }
    out[i] = '\0';
    return *p == '\0' ? 0 : -1;
}

/* ------------------------------------------------------------------ common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c_, fmi2Boolean on, size_t n, const fmi2String cats[])
{
    inst_t *c = (inst_t *)c_;
    (void)n;
    (void)cats;
    if (c == NULL) {
        return fmi2Error;
    }
    c->logging = on ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    inst_t *c;
    char path[4096], err[1024], expect[64];
    (void)visible;
    if (cb == NULL || cb->logger == NULL) {
        return NULL;
    }
    c = calloc(1, sizeof *c);
    if (c == NULL) {
        return NULL;
    }
    c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "CurvedTrack");
    c->type = type;
    c->logging = loggingOn ? 1 : 0;
    c->start_eq = 1;
    if (resources == NULL || uri_to_path(resources, path, sizeof path - 32) != 0) {
        say(c, fmi2Error, "logStatusError", "CurvedTrack: no usable resource location");
        free(c);
        return NULL;
    }
    strcat(path, "/curvetrack_model.txt");
    if (ct_model_load(path, &c->model, err, sizeof err) != 0) {
        say(c, fmi2Error, "logStatusError", "CurvedTrack: %s", err);
        free(c);
        return NULL;
    }
    snprintf(expect, sizeof expect, "{curvetrack-model-%08lx}", c->model.crc);
    if (guid == NULL || strcmp(guid, expect) != 0) {
        say(c, fmi2Error, "logStatusError",
            "CurvedTrack: GUID %s does not match the model file (expected %s)",
            guid ? guid : "(null)", expect);
        ct_model_free(&c->model);
        free(c);
        return NULL;
    }
    c->n = c->model.n_contacts;
    if (ct_stepper_init(&c->st, &c->model) != 0) {
        say(c, fmi2Error, "logStatusError", "CurvedTrack: out of memory");
        ct_model_free(&c->model);
        free(c);
        return NULL;
    }
    c->ph = ST_INSTANTIATED;
    return c;
}

void fmi2FreeInstance(fmi2Component c_)
{
    inst_t *c = (inst_t *)c_;
    if (c == NULL) {
        return;
    }
    ct_stepper_free(&c->st);
    ct_model_free(&c->model);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c_, fmi2Boolean tolDefined, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop)
{
    inst_t *c = (inst_t *)c_;
    (void)tolDefined;
    (void)tol;
    (void)stopDefined;
    (void)stop;
    if (c == NULL) {
        return fmi2Error;
    }
    if (c->ph != ST_INSTANTIATED) {
        REFUSE(c, fmi2Error, "CurvedTrack: fmi2SetupExperiment is only allowed after fmi2Instantiate");
    }
    if (!isfinite(start)) {
        REFUSE(c, fmi2Error, "CurvedTrack: startTime = %g must be finite", start);
    }
    c->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c_)
{
    inst_t *c = (inst_t *)c_;
    if (c == NULL) {
        return fmi2Error;
    }
    if (c->ph != ST_INSTANTIATED) {
        REFUSE(c, fmi2Error, "CurvedTrack: fmi2EnterInitializationMode called twice or too late");
    }
    c->ph = ST_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c_)
{
    inst_t *c = (inst_t *)c_;
    if (c == NULL) {
        return fmi2Error;
    }
    if (c->ph != ST_INIT) {
        REFUSE(c, fmi2Error, "CurvedTrack: fmi2ExitInitializationMode outside initialization mode");
    }
    ct_stepper_reset(&c->st, c->start_eq ? c->st.u : NULL);
    c->ph = c->type == fmi2CoSimulation ? ST_STEP : ST_EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c_)
{
    inst_t *c = (inst_t *)c_;
    if (c == NULL) {
        return fmi2Error;
    }
    c->ph = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c_)
{
    inst_t *c = (inst_t *)c_;
    if (c == NULL) {
        return fmi2Error;
    }
    ct_stepper_reset(&c->st, NULL);
    c->start_eq = 1;
    c->time = 0.0;
    c->ph = ST_INSTANTIATED;
    return fmi2OK;
}

/* ------------------------------------------------------------------ variables */

static void equilibrium_preview(inst_t *c)
{
    /* Outputs read during initialisation already show the starting state. */
    if (c->ph == ST_INIT || c->ph == ST_INSTANTIATED) {
        double u[CT_MAX_CHANNELS];
        memcpy(u, c->st.u, sizeof(double) * (size_t)m_of(c));
        ct_stepper_reset(&c->st, c->start_eq ? u : NULL);
    }
}

static int me_mode(const inst_t *c) { return c->type == fmi2ModelExchange; }

fmi2Status fmi2GetReal(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    inst_t *c = (inst_t *)c_;
    double y[CT_MAX_CHANNELS], v[CT_MAX_CHANNELS], C[CT_MAX_CHANNELS * CT_MAX_CHANNELS];
    double *xs = NULL;
    int have_y = 0, have_v = 0, have_C = 0, have_x = 0;
    size_t i;
    const int m = c ? m_of(c) : 0;
    fmi2Status status = fmi2OK;
    if (c == NULL) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        REFUSE(c, fmi2Error, "CurvedTrack: fmi2GetReal with NULL arrays");
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= end_of(c)) {
            REFUSE(c, fmi2Error, "CurvedTrack: valueReference %u is not a Real variable "
                   "(valid: 0..%u)", (unsigned)vr[i], (unsigned)end_of(c) - 1);
        }
    }
    equilibrium_preview(c);
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference r = vr[i];
        if (r < (fmi2ValueReference)m) {
            value[i] = c->st.u[r];
        } else if (r < (fmi2ValueReference)(2 * m)) {
            if (!have_y) {
                if (me_mode(c)) {
                    ct_me_outputs(&c->st, y, NULL);
                } else {
                    ct_stepper_outputs(&c->st, y, NULL);
                }
                have_y = 1;
            }
            value[i] = y[r - m];
        } else if (r < (fmi2ValueReference)(3 * m)) {
            if (!have_v) {
                if (me_mode(c)) {
                    ct_me_outputs(&c->st, NULL, v);
                } else {
                    ct_stepper_outputs(&c->st, NULL, v);
                }
                have_v = 1;
            }
            value[i] = v[r - 2 * m];
        } else if (r < P_of(c)) {
            if (!have_C) {
                if (me_mode(c)) {
                    memcpy(C, c->model.D, sizeof(double) * (size_t)(m * m));
                } else {
                    ct_stepper_compliance(&c->st, C);
                }
                have_C = 1;
            }
            value[i] = C[r - 3 * m];
        } else if (r == P_of(c)) {
            value[i] = c->model.radius;
        } else if (r == P_of(c) + 1) {
            value[i] = c->model.spacing;
        } else if (r < S_of(c) - 1) {
            value[i] = c->model.contacts[r - P_of(c) - 2];
        } else if (r == S_of(c) - 1) {
            value[i] = c->model.fit_order;
        } else {
            const size_t nx = (size_t)c->model.n_states;
            if (!have_x) {
                xs = malloc(sizeof(double) * 2 * nx);
                if (xs == NULL) {
                    REFUSE(c, fmi2Error, "CurvedTrack: out of memory");
                }
                ct_me_get_states(&c->st, xs);
                ct_me_derivatives(&c->st, xs + nx);
                have_x = 1;
            }
            value[i] = xs[r - S_of(c)];
        }
    }
    free(xs);
    return status;
}

fmi2Status fmi2SetReal(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    inst_t *c = (inst_t *)c_;
    static const char *dir[2] = {"vertical", "lateral"};
    size_t i;
    if (c == NULL) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        REFUSE(c, fmi2Error, "CurvedTrack: fmi2SetReal with NULL arrays");
    }
    /* Check everything first: a refused call changes nothing. */
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= (fmi2ValueReference)m_of(c)) {
            REFUSE(c, fmi2Error,
                   "CurvedTrack: valueReference %u cannot be set: only the forces (0..%d) are "
                   "inputs; the build parameters describe the FMU (rebuild it with curvetrack "
                   "build-fmu to change them)", (unsigned)vr[i], m_of(c) - 1);
        }
        if (!isfinite(value[i])) {
            REFUSE(c, fmi2Error,
                   "CurvedTrack: input force_%s_%u = %g is not finite; forces must be finite "
                   "numbers in N (the previous value is kept)",
                   dir[vr[i] % 2], (unsigned)(vr[i] / 2 + 1), value[i]);
        }
    }
    for (i = 0; i < nvr; i++) {
        c->st.u[vr[i]] = value[i];
    }
    return fmi2OK;
}

/* The model has Real and Boolean variables only: any other access is refused. */
static fmi2Status no_variables(inst_t *c, size_t nvr, const char *kind)
{
    if (nvr == 0) {
        return fmi2OK;
    }
    REFUSE(c, fmi2Error, "CurvedTrack: the model has no %s variables", kind);
}

fmi2Status fmi2GetInteger(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    (void)vr;
    (void)value;
    return no_variables((inst_t *)c_, nvr, "Integer");
}

fmi2Status fmi2SetInteger(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    (void)vr;
    (void)value;
    return no_variables((inst_t *)c_, nvr, "Integer");
}

fmi2Status fmi2GetBoolean(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    inst_t *c = (inst_t *)c_;
    size_t i;
    if (c == NULL) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] != 0) {
            REFUSE(c, fmi2Error, "CurvedTrack: Boolean valueReference %u does not exist (valid: 0)",
                   (unsigned)vr[i]);
        }
    }
    for (i = 0; i < nvr; i++) {
        value[i] = c->start_eq ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    inst_t *c = (inst_t *)c_;
    size_t i;
    if (c == NULL) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] != 0) {
            REFUSE(c, fmi2Error, "CurvedTrack: Boolean valueReference %u does not exist (valid: 0)",
                   (unsigned)vr[i]);
        }
    }
    if (nvr > 0 && c->ph != ST_INSTANTIATED && c->ph != ST_INIT) {
        REFUSE(c, fmi2Error, "CurvedTrack: start_in_equilibrium can only be set before "
               "fmi2ExitInitializationMode");
    }
    for (i = 0; i < nvr; i++) {
        c->start_eq = value[i] ? 1 : 0;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)vr;
    (void)value;
    return no_variables((inst_t *)c_, nvr, "String");
}

fmi2Status fmi2SetString(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)vr;
    (void)value;
    return no_variables((inst_t *)c_, nvr, "String");
}

/* ------------------------------------------------------------------ FMU state */

static saved_t *save(inst_t *c)
{
    size_t n = ct_stepper_state_size(&c->st);
    saved_t *s = malloc(sizeof(saved_t) + sizeof(double) * n);
    if (s == NULL) {
        return NULL;
    }
    s->ph = c->ph;
    s->start_eq = c->start_eq;
    s->time = c->time;
    s->n = n;
    ct_stepper_get_state(&c->st, s->data);
    return s;
}

fmi2Status fmi2GetFMUstate(fmi2Component c_, fmi2FMUstate *state)
{
    inst_t *c = (inst_t *)c_;
    saved_t *s;
    if (c == NULL || state == NULL) {
        return fmi2Error;
    }
    s = save(c);
    if (s == NULL) {
        REFUSE(c, fmi2Error, "CurvedTrack: out of memory");
    }
    free(*state);
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c_, fmi2FMUstate state)
{
    inst_t *c = (inst_t *)c_;
    const saved_t *s = (const saved_t *)state;
    if (c == NULL) {
        return fmi2Error;
    }
    if (s == NULL || s->n != ct_stepper_state_size(&c->st)) {
        REFUSE(c, fmi2Error, "CurvedTrack: the FMU state does not belong to this model");
    }
    c->ph = s->ph;
    c->start_eq = s->start_eq;
    c->time = s->time;
    ct_stepper_set_state(&c->st, s->data);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c_, fmi2FMUstate *state)
{
    (void)c_;
    if (state != NULL) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c_, fmi2FMUstate state, size_t *size)
{
    const saved_t *s = (const saved_t *)state;
    if (c_ == NULL || s == NULL || size == NULL) {
        return fmi2Error;
    }
    *size = sizeof(saved_t) + sizeof(double) * s->n;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c_, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    const saved_t *s = (const saved_t *)state;
    if (c_ == NULL || s == NULL || size < sizeof(saved_t) + sizeof(double) * s->n) {
        REFUSE((inst_t *)c_, fmi2Error, "CurvedTrack: serialisation buffer too small");
    }
    memcpy(bytes, s, sizeof(saved_t) + sizeof(double) * s->n);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c_, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    inst_t *c = (inst_t *)c_;
    saved_t head;
    size_t n;
    if (c == NULL || state == NULL || bytes == NULL || size < sizeof(saved_t)) {
        REFUSE(c, fmi2Error, "CurvedTrack: serialised state is truncated");
    }
    memcpy(&head, bytes, sizeof head);
    n = ct_stepper_state_size(&c->st);
    if (head.n != n || size != sizeof(saved_t) + sizeof(double) * n) {
        REFUSE(c, fmi2Error, "CurvedTrack: serialised state does not belong to this model");
    }
    free(*state);
    *state = malloc(size);
    if (*state == NULL) {
        REFUSE(c, fmi2Error, "CurvedTrack: out of memory");
    }
    memcpy(*state, bytes, size);
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c_, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[])
{
    (void)u;
    (void)nu;
    (void)z;
    (void)nz;
    (void)dv;
    (void)dz;
    REFUSE((inst_t *)c_, fmi2Error, "CurvedTrack: directional derivatives are not provided "
           "(providesDirectionalDerivative = false); use the compliance outputs");
}

/* ------------------------------------------------------------------ model exchange */

static fmi2Status me_only(inst_t *c, const char *fn)
{
    if (c == NULL) {
        return fmi2Error;
    }
    if (c->type != fmi2ModelExchange) {
        REFUSE(c, fmi2Error, "CurvedTrack: %s is a model-exchange function; this instance is "
               "co-simulation", fn);
    }
    return fmi2OK;
}

/* A model-exchange call passing one value per continuous state: the array must be there
   and have the model's length. */
static fmi2Status me_state_vector(inst_t *c, const char *fn, const void *x, size_t nx)
{
    if (me_only(c, fn) != fmi2OK) {
        return fmi2Error;
    }
    if (nx != (size_t)c->model.n_states || x == NULL) {
        REFUSE(c, fmi2Error, "CurvedTrack: %s with %u values%s; the model has %d continuous "
               "states", fn, (unsigned)nx, x == NULL ? " and a NULL array" : "",
               c->model.n_states);
    }
    return fmi2OK;
}

fmi2Status fmi2EnterEventMode(fmi2Component c_)
{
    inst_t *c = (inst_t *)c_;
    if (me_only(c, "fmi2EnterEventMode") != fmi2OK) {
        return fmi2Error;
    }
    c->ph = ST_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c_, fmi2EventInfo *info)
{
    inst_t *c = (inst_t *)c_;
    if (me_only(c, "fmi2NewDiscreteStates") != fmi2OK || info == NULL) {
        return fmi2Error;
    }
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c_)
{
    inst_t *c = (inst_t *)c_;
    if (me_only(c, "fmi2EnterContinuousTimeMode") != fmi2OK) {
        return fmi2Error;
    }
    c->ph = ST_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c_, fmi2Boolean noSet, fmi2Boolean *enter, fmi2Boolean *term)
{
    inst_t *c = (inst_t *)c_;
    (void)noSet;
    if (me_only(c, "fmi2CompletedIntegratorStep") != fmi2OK) {
        return fmi2Error;
    }
    if (enter) {
        *enter = fmi2False;
    }
    if (term) {
        *term = fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c_, fmi2Real t)
{
    inst_t *c = (inst_t *)c_;
    if (me_only(c, "fmi2SetTime") != fmi2OK) {
        return fmi2Error;
    }
    if (!isfinite(t)) {
        REFUSE(c, fmi2Error, "CurvedTrack: time = %g must be finite", t);
    }
    c->time = t;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c_, const fmi2Real x[], size_t nx)
{
    inst_t *c = (inst_t *)c_;
    size_t i;
    if (me_state_vector(c, "fmi2SetContinuousStates", x, nx) != fmi2OK) {
        return fmi2Error;
    }
    for (i = 0; i < nx; i++) {
        if (!isfinite(x[i])) {
            REFUSE(c, fmi2Error, "CurvedTrack: continuous state %u = %g is not finite",
                   (unsigned)i, x[i]);
        }
    }
    ct_me_set_states(&c->st, x);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c_, fmi2Real x[], size_t nx)
{
    inst_t *c = (inst_t *)c_;
    if (me_state_vector(c, "fmi2GetContinuousStates", x, nx) != fmi2OK) {
        return fmi2Error;
    }
    equilibrium_preview(c);
    ct_me_get_states(&c->st, x);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c_, fmi2Real dx[], size_t nx)
{
    inst_t *c = (inst_t *)c_;
    if (me_state_vector(c, "fmi2GetDerivatives", dx, nx) != fmi2OK) {
        return fmi2Error;
    }
    ct_me_derivatives(&c->st, dx);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c_, fmi2Real ind[], size_t ni)
{
    (void)ind;
    if (me_only((inst_t *)c_, "fmi2GetEventIndicators") != fmi2OK) {
        return fmi2Error;
    }
    return ni == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c_, fmi2Real x[], size_t nx)
{
    size_t i;
    if (me_state_vector((inst_t *)c_, "fmi2GetNominalsOfContinuousStates", x, nx) != fmi2OK) {
        return fmi2Error;
    }
    for (i = 0; i < nx; i++) {
        x[i] = 1.0;
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------ co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    REFUSE((inst_t *)c_, fmi2Error, "CurvedTrack: input derivatives are not supported "
           "(canInterpolateInputs = false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    REFUSE((inst_t *)c_, fmi2Error, "CurvedTrack: output derivatives are not provided "
           "(maxOutputDerivativeOrder = 0)");
}

fmi2Status fmi2DoStep(fmi2Component c_, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    inst_t *c = (inst_t *)c_;
    (void)noSetPrior;
    if (c == NULL) {
        return fmi2Error;
    }
    if (c->type != fmi2CoSimulation) {
        REFUSE(c, fmi2Error, "CurvedTrack: fmi2DoStep on a model-exchange instance");
    }
    if (c->ph != ST_STEP) {
        REFUSE(c, fmi2Error, "CurvedTrack: fmi2DoStep is only allowed after "
               "fmi2ExitInitializationMode and before fmi2Terminate");
    }
    if (!(h >= 1e-300) || !isfinite(h)) {
        REFUSE(c, fmi2Discard, "CurvedTrack: step size %g s rejected; it must be finite and "
               "> 1e-300 s", h);
    }
    if (!isfinite(t) || fabs(t - c->time) > 1e-9 * (fabs(c->time) + h)) {
        REFUSE(c, fmi2Error, "CurvedTrack: currentCommunicationPoint %.17g s does not follow "
               "the previous step (expected %.17g s)", t, c->time);
    }
    if (ct_stepper_step(&c->st, h) != 0) {
        REFUSE(c, fmi2Error, "CurvedTrack: out of memory");
    }
    c->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c_)
{
    REFUSE((inst_t *)c_, fmi2Error, "CurvedTrack: fmi2DoStep is synchronous; nothing to cancel");
}

static fmi2Status no_status(fmi2Component c_)
{
    REFUSE((inst_t *)c_, fmi2Discard, "CurvedTrack: fmi2DoStep is synchronous; no status to report");
}

fmi2Status fmi2GetStatus(fmi2Component c_, const fmi2StatusKind s, fmi2Status *v)
{
    (void)s;
    (void)v;
    return no_status(c_);
}

fmi2Status fmi2GetRealStatus(fmi2Component c_, const fmi2StatusKind s, fmi2Real *v)
{
    inst_t *c = (inst_t *)c_;
    if (c != NULL && s == fmi2LastSuccessfulTime && v != NULL) {
        *v = c->time;
        return fmi2OK;
    }
    return no_status(c_);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c_, const fmi2StatusKind s, fmi2Integer *v)
{
    (void)s;
    (void)v;
    return no_status(c_);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c_, const fmi2StatusKind s, fmi2Boolean *v)
{
    (void)s;
    (void)v;
    return no_status(c_);
}

fmi2Status fmi2GetStringStatus(fmi2Component c_, const fmi2StatusKind s, fmi2String *v)
{
    (void)s;
    (void)v;
    return no_status(c_);
}
