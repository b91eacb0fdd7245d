/* The FMI 2.0 plumbing shared by the native FMUs (co-simulation and model exchange).
 *
 * The model's variables and equations are behind fmi2_model.h; this file owns the call
 * sequence, the logger, time, FMU states and the refusal rules: a refused call returns
 * fmi2Error (fmi2Discard for a step size <= 0) with a logged message and changes nothing,
 * and the instance stays usable.
 */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_model.h"
#include "sealed_file.h"

typedef struct {
    fmi2CallbackFunctions cb;
    char name[256];
    fmi2Type type;
    int logging;
    char guid[128]; /* the model's GUID: FMU states carry it */
    fm_model *model;
    fm_phase ph;
    double start; /* fmi2SetupExperiment's start time */
    double time;
    char err[1024]; /* a model function's message */
} inst_t;

/* An FMU state, also its serialised form: the model's GUID (a state of another model is
   refused; one of another instance of the same FMU is accepted, as FMI 2.0 allows, for
   rollback across instances), the interface (a co-simulation state is refused by a
   model-exchange instance and the other way round: their phases differ, and a model may
   keep other states in each), the phase, time and model state, and a CRC-32 of everything
   before it, so that corrupted or random bytes are refused rather than restored. */
typedef struct {
    unsigned long magic;
    char guid[128];
    int type;
    int ph;
    double time;
    size_t n;
    unsigned long crc; /* of the header above (crc = 0) and the data */
    double data[1];    /* fm_state_size doubles */
} saved_t;

#define STATE_MAGIC 0x43545354UL /* "CTST" */

static size_t saved_size(size_t n) { return offsetof(saved_t, data) + sizeof(double) * n; }

static unsigned long saved_crc(const saved_t *s)
{
    saved_t head;
    memcpy(&head, s, offsetof(saved_t, data));
    head.crc = 0;
    return sf_crc32_update(sf_crc32_update(0, &head, offsetof(saved_t, data)), s->data,
                           sizeof(double) * s->n);
}

/* NULL if s is a state this instance may restore, else why not. */
static const char *state_problem(const inst_t *c, const saved_t *s)
{
    size_t i;
    if (s == NULL || s->magic != STATE_MAGIC) {
        return "it is not an FMU state of this FMU";
    }
    if (memchr(s->guid, '\0', sizeof s->guid) == NULL || strcmp(s->guid, c->guid) != 0) {
        return "it is a state of another model (GUID differs)";
    }
    if (s->n != fm_state_size(c->model)) {
        return "its size does not match this model";
    }
    if (s->crc != saved_crc(s)) {
        return "its checksum does not match (corrupted)";
    }
    if (s->type != (int)c->type) {
        return c->type == fmi2ModelExchange
                   ? "it is a co-simulation instance's state; this instance is model exchange"
                   : "it is a model-exchange instance's state; this instance is co-simulation";
    }
    if (s->ph < FM_INSTANTIATED || s->ph > FM_TERMINATED || !isfinite(s->time)) {
        return "its phase or time is invalid";
    }
    for (i = 0; i < s->n; i++) {
        if (!isfinite(s->data[i])) {
            return "it holds a value that is not finite";
        }
    }
    return NULL;
}

static void say(inst_t *c, fmi2Status status, const char *category, const char *fmt, ...)
{
    char msg[1280];
    int k;
    va_list ap;
    if (c == NULL || c->cb.logger == NULL || (status == fmi2OK && !c->logging)) {
        return;
    }
    k = snprintf(msg, sizeof msg, "%s: ", FM_MODEL_NAME);
    va_start(ap, fmt);
    vsnprintf(msg + k, sizeof msg - (size_t)k, fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", msg);
}

#define REFUSE(c, status, ...)                                   \
    do {                                                         \
        say((c), (status), "logStatusError", __VA_ARGS__);       \
        return (status);                                         \
    } while (0)

/* The FMI 2.0 state machine (sections 3.2.3 and 4.2.4 of the standard): the phases in
   which each function may be called. A call in another phase returns fmi2Error with a
   message naming the call and the phase, and changes nothing. */
#define IN(ph) (1u << (unsigned)(ph))
#define ANY_PHASE \
    (IN(FM_INSTANTIATED) | IN(FM_INIT) | IN(FM_STEP) | IN(FM_EVENT) | IN(FM_CONT) | IN(FM_TERMINATED))
#define RUNNING (IN(FM_STEP) | IN(FM_EVENT) | IN(FM_CONT))
#define READABLE (IN(FM_INIT) | RUNNING | IN(FM_TERMINATED))
#define SETTABLE (IN(FM_INSTANTIATED) | IN(FM_INIT) | RUNNING)
#define ME_READABLE (IN(FM_INIT) | IN(FM_EVENT) | IN(FM_CONT) | IN(FM_TERMINATED))

static const char *const PHASE_NAMES[] = {
    "the instantiated state (before fmi2EnterInitializationMode)",
    "initialization mode",
    "step mode",
    "event mode",
    "continuous-time mode",
    "the terminated state",
};

#define ALLOW(c, fn, mask)                                                                  \
    do {                                                                                    \
        if ((c) == NULL) {                                                                  \
            return fmi2Error;                                                               \
        }                                                                                   \
        if (!(IN((c)->ph) & (mask))) {                                                      \
            REFUSE((c), fmi2Error, "%s is not allowed in %s (FMI 2.0 state machine); "     \
                   "nothing changed", (fn), PHASE_NAMES[(c)->ph]);                          \
        }                                                                                   \
    } while (0)

/* A model function's status, its message logged when it refused. */
static fmi2Status model_said(inst_t *c, fmi2Status status)
{
    if (status != fmi2OK) {
        say(c, status, "logStatusError", "%s", c->err);
    }
    return status;
}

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
    ALLOW((inst_t *)c_, "fmi2SetDebugLogging", ANY_PHASE);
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
    char path[4096];
    size_t room = sizeof path - strlen(FM_RESOURCE_FILE) - 2;
    (void)visible;
    if (cb == NULL || cb->logger == NULL) {
        return NULL;
    }
    if (name == NULL || name[0] == '\0') {
        cb->logger(cb->componentEnvironment, "", fmi2Error, "logStatusError",
                   "%s: fmi2Instantiate refused: instanceName must be a non-empty string",
                   FM_MODEL_NAME);
        return NULL;
    }
    c = calloc(1, sizeof *c);
    if (c == NULL) {
        return NULL;
    }
    c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name);
    snprintf(c->guid, sizeof c->guid, "%s", guid ? guid : "");
    c->type = type;
    c->logging = loggingOn ? 1 : 0;
    if (type == fmi2ModelExchange && !FM_MODEL_EXCHANGE) {
        say(c, fmi2Error, "logStatusError", "the FMU supports co-simulation only");
        free(c);
        return NULL;
    }
    if (resources == NULL || uri_to_path(resources, path, room) != 0) {
        say(c, fmi2Error, "logStatusError", "no usable resource location");
        free(c);
        return NULL;
    }
    strcat(path, "/");
    strcat(path, FM_RESOURCE_FILE);
    c->model = fm_instantiate(path, guid, type, c->err, sizeof c->err);
    if (c->model == NULL) {
        say(c, fmi2Error, "logStatusError", "%s", c->err);
        free(c);
        return NULL;
    }
    c->ph = FM_INSTANTIATED;
    return c;
}

void fmi2FreeInstance(fmi2Component c_)
{
    inst_t *c = (inst_t *)c_;
    if (c == NULL) {
        return;
    }
    fm_free(c->model);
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
    ALLOW((inst_t *)c_, "fmi2SetupExperiment", IN(FM_INSTANTIATED));
    if (c == NULL) {
        return fmi2Error;
    }
    if (c->ph != FM_INSTANTIATED) {
        REFUSE(c, fmi2Error, "fmi2SetupExperiment is only allowed after fmi2Instantiate");
    }
    if (!isfinite(start)) {
        REFUSE(c, fmi2Error, "startTime = %g must be finite", start);
    }
    c->start = c->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c_)
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2EnterInitializationMode", IN(FM_INSTANTIATED));
    if (c == NULL) {
        return fmi2Error;
    }
    if (c->ph != FM_INSTANTIATED) {
        REFUSE(c, fmi2Error, "fmi2EnterInitializationMode called twice or too late");
    }
    c->ph = FM_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c_)
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2ExitInitializationMode", IN(FM_INIT));
    if (c == NULL) {
        return fmi2Error;
    }
    if (c->ph != FM_INIT) {
        REFUSE(c, fmi2Error, "fmi2ExitInitializationMode outside initialization mode");
    }
    fm_exit_initialization(c->model);
    c->ph = c->type == fmi2CoSimulation ? FM_STEP : FM_EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c_)
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2Terminate", RUNNING);
    if (c == NULL) {
        return fmi2Error;
    }
    c->ph = FM_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c_)
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2Reset", ANY_PHASE);
    if (c == NULL) {
        return fmi2Error;
    }
    fm_reset(c->model);
    c->start = c->time = 0.0;
    c->ph = FM_INSTANTIATED;
    return fmi2OK;
}

/* ------------------------------------------------------------------ variables */

#define CHECK_ARRAYS(c, fn)                                              \
    if (nvr > 0 && (vr == NULL || value == NULL)) {                      \
        REFUSE(c, fmi2Error, "%s with NULL arrays", fn);                 \
    }

fmi2Status fmi2GetReal(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2GetReal", READABLE);
    if (c == NULL) {
        return fmi2Error;
    }
    CHECK_ARRAYS(c, "fmi2GetReal");
    return model_said(c, fm_get_real(c->model, c->ph, c->time - c->start, vr, nvr, value, c->err,
                                     sizeof c->err));
}

fmi2Status fmi2SetReal(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2SetReal", SETTABLE);
    if (c == NULL) {
        return fmi2Error;
    }
    CHECK_ARRAYS(c, "fmi2SetReal");
    return model_said(c, fm_set_real(c->model, c->ph, vr, nvr, value, c->err, sizeof c->err));
}

fmi2Status fmi2GetBoolean(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2GetBoolean", READABLE);
    if (c == NULL) {
        return fmi2Error;
    }
    CHECK_ARRAYS(c, "fmi2GetBoolean");
    return model_said(c, fm_get_boolean(c->model, vr, nvr, value, c->err, sizeof c->err));
}

fmi2Status fmi2SetBoolean(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2SetBoolean", SETTABLE);
    if (c == NULL) {
        return fmi2Error;
    }
    CHECK_ARRAYS(c, "fmi2SetBoolean");
    return model_said(c, fm_set_boolean(c->model, c->ph, vr, nvr, value, c->err, sizeof c->err));
}

/* The models have Real, Boolean and Integer variables only: String access is refused. */
static fmi2Status no_variables(inst_t *c, size_t nvr, const char *kind)
{
    if (c == NULL) {
        return fmi2Error;
    }
    if (nvr == 0) {
        return fmi2OK;
    }
    REFUSE(c, fmi2Error, "the model has no %s variables", kind);
}

fmi2Status fmi2GetInteger(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2GetInteger", READABLE);
    if (c == NULL) {
        return fmi2Error;
    }
    CHECK_ARRAYS(c, "fmi2GetInteger");
    return model_said(c, fm_get_integer(c->model, vr, nvr, value, c->err, sizeof c->err));
}

fmi2Status fmi2SetInteger(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2SetInteger", SETTABLE);
    if (c == NULL) {
        return fmi2Error;
    }
    CHECK_ARRAYS(c, "fmi2SetInteger");
    return model_said(c, fm_set_integer(c->model, vr, nvr, value, c->err, sizeof c->err));
}

fmi2Status fmi2GetString(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)vr;
    (void)value;
    ALLOW((inst_t *)c_, "fmi2GetString", READABLE);
    return no_variables((inst_t *)c_, nvr, "String");
}

fmi2Status fmi2SetString(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)vr;
    (void)value;
    ALLOW((inst_t *)c_, "fmi2SetString", SETTABLE);
    return no_variables((inst_t *)c_, nvr, "String");
}

/* ------------------------------------------------------------------ FMU state */

static saved_t *save(inst_t *c)
{
    size_t n = fm_state_size(c->model);
    saved_t *s = calloc(1, saved_size(n) > sizeof(saved_t) ? saved_size(n) : sizeof(saved_t));
    if (s == NULL) {
        return NULL;
    }
    s->magic = STATE_MAGIC;
    memcpy(s->guid, c->guid, sizeof s->guid);
    s->type = (int)c->type;
    s->ph = (int)c->ph;
    s->time = c->time;
    s->n = n;
    fm_get_state(c->model, s->data);
    s->crc = saved_crc(s);
    return s;
}

fmi2Status fmi2GetFMUstate(fmi2Component c_, fmi2FMUstate *state)
{
    inst_t *c = (inst_t *)c_;
    saved_t *s;
    ALLOW((inst_t *)c_, "fmi2GetFMUstate", ANY_PHASE);
    if (c == NULL || state == NULL) {
        return fmi2Error;
    }
    s = save(c);
    if (s == NULL) {
        REFUSE(c, fmi2Error, "out of memory");
    }
    free(*state);
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c_, fmi2FMUstate state)
{
    inst_t *c = (inst_t *)c_;
    const saved_t *s = (const saved_t *)state;
    const char *why;
    ALLOW((inst_t *)c_, "fmi2SetFMUstate", ANY_PHASE);
    if (c == NULL) {
        return fmi2Error;
    }
    why = state_problem(c, s);
    if (why != NULL) {
        REFUSE(c, fmi2Error, "fmi2SetFMUstate refused: %s; the instance is unchanged", why);
    }
    c->ph = (fm_phase)s->ph;
    c->time = s->time;
    fm_set_state(c->model, s->data);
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
    *size = saved_size(s->n);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c_, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    const saved_t *s = (const saved_t *)state;
    if (c_ == NULL || s == NULL || bytes == NULL || size < saved_size(s->n)) {
        REFUSE((inst_t *)c_, fmi2Error, "serialisation buffer too small");
    }
    memcpy(bytes, s, saved_size(s->n));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c_, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    inst_t *c = (inst_t *)c_;
    saved_t *s;
    const char *why;
    size_t n;
    if (c == NULL) {
        return fmi2Error;
    }
    n = fm_state_size(c->model);
    if (state == NULL || bytes == NULL || size != saved_size(n)) {
        REFUSE(c, fmi2Error, "fmi2DeSerializeFMUstate refused: %u bytes given, a state of "
               "this model has %u", (unsigned)size, (unsigned)saved_size(n));
    }
    s = malloc(size > sizeof(saved_t) ? size : sizeof(saved_t));
    if (s == NULL) {
        REFUSE(c, fmi2Error, "out of memory");
    }
    memcpy(s, bytes, size);
    why = state_problem(c, s);
    if (why != NULL) {
        free(s);
        REFUSE(c, fmi2Error, "fmi2DeSerializeFMUstate refused: %s", why);
    }
    free(*state);
    *state = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c_, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[])
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2GetDirectionalDerivative", READABLE);
    if (c == NULL) {
        return fmi2Error;
    }
    if ((nu > 0 && (u == NULL || dz == NULL)) || (nz > 0 && (z == NULL || dv == NULL))) {
        REFUSE(c, fmi2Error, "fmi2GetDirectionalDerivative with NULL arrays");
    }
    /* FMI 2.0 names the unknowns first (vUnknown_ref, nUnknown) and the knowns second. */
    return model_said(c, fm_directional_derivative(c->model, c->ph, c->time - c->start, u, nu, z,
                                                   nz, dv, dz, c->err, sizeof c->err));
}

/* ------------------------------------------------------------------ model exchange */

static fmi2Status me_only(inst_t *c, const char *fn)
{
    if (c == NULL) {
        return fmi2Error;
    }
    if (c->type != fmi2ModelExchange) {
        REFUSE(c, fmi2Error, "%s is a model-exchange function; this instance is "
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
    if (nx != fm_n_states(c->model) || x == NULL) {
        REFUSE(c, fmi2Error, "%s with %u values%s; the model has %u continuous states", fn,
               (unsigned)nx, x == NULL ? " and a NULL array" : "",
               (unsigned)fm_n_states(c->model));
    }
    return fmi2OK;
}

fmi2Status fmi2EnterEventMode(fmi2Component c_)
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2EnterEventMode", IN(FM_EVENT) | IN(FM_CONT));
    if (me_only(c, "fmi2EnterEventMode") != fmi2OK) {
        return fmi2Error;
    }
    c->ph = FM_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c_, fmi2EventInfo *info)
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2NewDiscreteStates", IN(FM_EVENT));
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
    ALLOW((inst_t *)c_, "fmi2EnterContinuousTimeMode", IN(FM_EVENT));
    if (me_only(c, "fmi2EnterContinuousTimeMode") != fmi2OK) {
        return fmi2Error;
    }
    c->ph = FM_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c_, fmi2Boolean noSet, fmi2Boolean *enter, fmi2Boolean *term)
{
    inst_t *c = (inst_t *)c_;
    (void)noSet;
    ALLOW((inst_t *)c_, "fmi2CompletedIntegratorStep", IN(FM_CONT));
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
    ALLOW((inst_t *)c_, "fmi2SetTime", IN(FM_EVENT) | IN(FM_CONT));
    if (me_only(c, "fmi2SetTime") != fmi2OK) {
        return fmi2Error;
    }
    if (!isfinite(t)) {
        REFUSE(c, fmi2Error, "time = %g must be finite", t);
    }
    c->time = t;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c_, const fmi2Real x[], size_t nx)
{
    inst_t *c = (inst_t *)c_;
    size_t i;
    ALLOW((inst_t *)c_, "fmi2SetContinuousStates", IN(FM_CONT));
    if (me_state_vector(c, "fmi2SetContinuousStates", x, nx) != fmi2OK) {
        return fmi2Error;
    }
    for (i = 0; i < nx; i++) {
        if (!isfinite(x[i])) {
            REFUSE(c, fmi2Error, "continuous state %u = %g is not finite", (unsigned)i, x[i]);
        }
    }
    fm_set_states(c->model, x);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c_, fmi2Real x[], size_t nx)
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2GetContinuousStates", ME_READABLE);
    if (me_state_vector(c, "fmi2GetContinuousStates", x, nx) != fmi2OK) {
        return fmi2Error;
    }
    fm_get_states(c->model, c->ph, x);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c_, fmi2Real dx[], size_t nx)
{
    inst_t *c = (inst_t *)c_;
    ALLOW((inst_t *)c_, "fmi2GetDerivatives", ME_READABLE);
    if (me_state_vector(c, "fmi2GetDerivatives", dx, nx) != fmi2OK) {
        return fmi2Error;
    }
    return model_said(c, fm_derivatives(c->model, c->ph, c->time - c->start, dx, c->err,
                                        sizeof c->err));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c_, fmi2Real ind[], size_t ni)
{
    (void)ind;
    ALLOW((inst_t *)c_, "fmi2GetEventIndicators", ME_READABLE);
    if (me_only((inst_t *)c_, "fmi2GetEventIndicators") != fmi2OK) {
        return fmi2Error;
    }
    return ni == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c_, fmi2Real x[], size_t nx)
{
    ALLOW((inst_t *)c_, "fmi2GetNominalsOfContinuousStates", ME_READABLE);
    if (me_state_vector((inst_t *)c_, "fmi2GetNominalsOfContinuousStates", x, nx) != fmi2OK) {
        return fmi2Error;
    }
    fm_nominals(((inst_t *)c_)->model, x);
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
    REFUSE((inst_t *)c_, fmi2Error, "input derivatives are not supported "
           "(canInterpolateInputs = false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c_, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    REFUSE((inst_t *)c_, fmi2Error, "output derivatives are not provided "
           "(maxOutputDerivativeOrder = 0)");
}

fmi2Status fmi2DoStep(fmi2Component c_, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    inst_t *c = (inst_t *)c_;
    fmi2Status status;
    (void)noSetPrior;
    ALLOW((inst_t *)c_, "fmi2DoStep", IN(FM_STEP));
    if (c == NULL) {
        return fmi2Error;
    }
    if (c->type != fmi2CoSimulation) {
        REFUSE(c, fmi2Error, "fmi2DoStep on a model-exchange instance");
    }
    if (c->ph != FM_STEP) {
        REFUSE(c, fmi2Error, "fmi2DoStep is only allowed after fmi2ExitInitializationMode and "
               "before fmi2Terminate");
    }
    if (!(h >= FM_MIN_STEP && h <= FM_MAX_STEP)) {
        REFUSE(c, fmi2Discard, "step size %g s rejected; it must be in [%g, %g] s", h,
               FM_MIN_STEP, FM_MAX_STEP);
    }
    if (!isfinite(t) || fabs(t - c->time) > 1e-9 * (fabs(c->time) + h)) {
        REFUSE(c, fmi2Error, "currentCommunicationPoint %.17g s does not follow the previous "
               "step (expected %.17g s)", t, c->time);
    }
    status = model_said(c, fm_do_step(c->model, t, h, c->err, sizeof c->err));
    if (status == fmi2OK) {
        c->time = t + h;
    }
    return status;
}

fmi2Status fmi2CancelStep(fmi2Component c_)
{
    REFUSE((inst_t *)c_, fmi2Error, "fmi2DoStep is synchronous; nothing to cancel");
}

static fmi2Status no_status(fmi2Component c_)
{
    REFUSE((inst_t *)c_, fmi2Discard, "fmi2DoStep is synchronous; no status to report");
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
    /* fmi2Terminated is what FMI 2.0 has a master ask after fmi2Discard: these models never
       end the simulation themselves, so the answer is false. */
    if (c_ != NULL && s == fmi2Terminated && v != NULL) {
        *v = fmi2False;
        return fmi2OK;
    }
    return no_status(c_);
}

fmi2Status fmi2GetStringStatus(fmi2Component c_, const fmi2StatusKind s, fmi2String *v)
{
    (void)s;
    (void)v;
    return no_status(c_);
}
