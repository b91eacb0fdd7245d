/* A plain C host for the native FMUs: nothing but libc, libm and libdl.
 *
 * usage: host <binary.so> <resources URI> <GUID> <steps> <every> [run|exercise|time] [scale]
 *             [fixed|jitter|cycle9|vary|near|wide] [nx]
 * Both native models have four inputs at value references 0..3 and four outputs at 4..7
 * (CurvedTrack: forces in, displacements out; TwoAxleVehicle: rail displacements in,
 * contact forces out). Steps the co-simulation at h = 2e-5 s with inputs
 *   u_1,3 = scale (6e4 + 5e3 sin(0.01 k i)),  u_2,4 = scale (1e4 + 1e3 cos(0.013 k i))
 * (i = 1, 2; scale 1 for the track's forces in N, 1e-9 for the vehicle's rail
 * displacements in m) and prints "k y_1 ... y_4" every <every> steps (%.17g). With "exercise" it also
 * refuses bad inputs, round-trips the FMU state and runs a second instance, checking that
 * each refusal returns the documented status and changes nothing. With "time" it prints
 * the mean wall time of fmi2Instantiate (+ fmi2FreeInstance) over 50 instances and of one
 * step of the loop (set 4 forces, get 4 displacements, doStep; the sin/cos of the input
 * signal included, the step sizes computed before). The last argument is the pattern of
 * step sizes (default fixed, h):
 * jitter, the steps (k+1)h - kh that fmpy passes (equal to h but in the last bits); cycle9,
 * nine sizes h (1 + 0.1 (k mod 9)) in turn; vary, h (1 + 0.25 sin(0.7 k)), a new size at
 * every call as a variable-step host asks; near, h (1 +- s m/7) with s 3e-7, 3e-6, 1e-4,
 * 3e-3 in turn and m = 1..7, sizes close to h but none within 1e-8 of another; wide,
 * h exp(2 sin(0.003 k) + 0.5 sin(0.7 k)), new sizes over a factor 150, more than the
 * runtime keeps exactly. With "exercise" and nx (the number of continuous states of the
 * modelDescription) it also runs a model-exchange instance: 200 explicit Euler steps of
 * 1e-7 s through the continuous-state calls, directional derivatives, nominals, an FMU
 * state round trip, and a co-simulation instance's state refused. Exit status 0 on
 * success.
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime */
#include <dlfcn.h>
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    (void)env;
    (void)category;
    va_start(ap, message);
    fprintf(stderr, "[%s] status %d: ", name, (int)status);
    vfprintf(stderr, message, ap);
    fprintf(stderr, "\n");
    va_end(ap);
}

#define LOAD(name)                                                       \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);                  \
    if (name == NULL) {                                                  \
        fprintf(stderr, "missing symbol %s\n", #name);                   \
        return 2;                                                        \
    }

#define CHECK(cond)                                                      \
    if (!(cond)) {                                                       \
        fprintf(stderr, "check failed at line %d: %s\n", __LINE__, #cond); \
        return 1;                                                        \
    }

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The model-exchange round of "exercise" (see the usage above). */
static int exercise_model_exchange(void *lib, const fmi2CallbackFunctions *cb, const char *guid,
                                   const char *uri, size_t nx, fmi2FMUstate cs_state)
{
    fmi2ValueReference in[4] = {0, 1, 2, 3}, out[4] = {4, 5, 6, 7};
    fmi2Real u[4] = {6e4, 1.1e4, 6e4, 1.1e4}, y[4], y2[4], seed = 1.0, dy[4];
    fmi2Boolean enter_event = fmi2False, terminate = fmi2False;
    fmi2EventInfo info;
    fmi2FMUstate s = NULL;
    fmi2Component c;
    double *x = malloc(sizeof(double) * nx), *dx = malloc(sizeof(double) * nx);
    int k;
    LOAD(fmi2Instantiate)
    LOAD(fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode)
    LOAD(fmi2SetReal)
    LOAD(fmi2GetReal)
    LOAD(fmi2NewDiscreteStates)
    LOAD(fmi2EnterContinuousTimeMode)
    LOAD(fmi2SetTime)
    LOAD(fmi2GetContinuousStates)
    LOAD(fmi2SetContinuousStates)
    LOAD(fmi2GetDerivatives)
    LOAD(fmi2GetNominalsOfContinuousStates)
    LOAD(fmi2CompletedIntegratorStep)
    LOAD(fmi2GetDirectionalDerivative)
    LOAD(fmi2GetFMUstate)
    LOAD(fmi2SetFMUstate)
    LOAD(fmi2FreeFMUstate)
    LOAD(fmi2Terminate)
    LOAD(fmi2FreeInstance)
    CHECK(x != NULL && dx != NULL);
    c = fmi2Instantiate("me", fmi2ModelExchange, guid, uri, cb, fmi2False, fmi2False);
    CHECK(c != NULL);
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
    CHECK(fmi2EnterInitializationMode(c) == fmi2OK);
    CHECK(fmi2SetReal(c, in, 4, u) == fmi2OK);
    CHECK(fmi2ExitInitializationMode(c) == fmi2OK);
    memset(&info, 0, sizeof info);
    CHECK(fmi2NewDiscreteStates(c, &info) == fmi2OK);
    CHECK(fmi2EnterContinuousTimeMode(c) == fmi2OK);
    CHECK(fmi2GetNominalsOfContinuousStates(c, x, nx) == fmi2OK);
    CHECK(fmi2GetContinuousStates(c, x, nx - 1) == fmi2Error); /* a wrong count */
    for (k = 0; k < 200; k++) {
        size_t i;
        u[0] = 6e4 + 5e3 * sin(0.05 * k);
        CHECK(fmi2SetTime(c, 1e-7 * k) == fmi2OK);
        CHECK(fmi2SetReal(c, in, 4, u) == fmi2OK);
        CHECK(fmi2GetContinuousStates(c, x, nx) == fmi2OK);
        CHECK(fmi2GetDerivatives(c, dx, nx) == fmi2OK);
        for (i = 0; i < nx; i++) {
            x[i] += 1e-7 * dx[i];
        }
        CHECK(fmi2SetContinuousStates(c, x, nx) == fmi2OK);
        CHECK(fmi2CompletedIntegratorStep(c, fmi2True, &enter_event, &terminate) == fmi2OK);
        CHECK(fmi2GetReal(c, out, 4, y) == fmi2OK);
        CHECK(isfinite(y[0]) && isfinite(y[3]));
    }
    CHECK(fmi2GetDirectionalDerivative(c, out, 4, in, 1, &seed, dy) == fmi2OK);
    CHECK(fmi2GetFMUstate(c, &s) == fmi2OK);
    x[0] += 1.0;
    CHECK(fmi2SetContinuousStates(c, x, nx) == fmi2OK);
    CHECK(fmi2SetFMUstate(c, s) == fmi2OK);
    CHECK(fmi2GetReal(c, out, 4, y2) == fmi2OK);
    CHECK(memcmp(y, y2, sizeof y) == 0);
    CHECK(fmi2SetFMUstate(c, cs_state) == fmi2Error); /* the other interface's state */
    CHECK(fmi2GetReal(c, out, 4, y2) == fmi2OK);
    CHECK(memcmp(y, y2, sizeof y) == 0);
    fmi2FreeFMUstate(c, &s);
    CHECK(fmi2Terminate(c) == fmi2OK);
    fmi2FreeInstance(c);
    free(x);
    free(dx);
    return 0;
}

/* The step of call k relative to h for the patterns with sizes that change. */
static double step_factor(const char *pattern, long k)
{
    static const double near[4] = {3e-7, 3e-6, 1e-4, 3e-3};
    if (strcmp(pattern, "cycle9") == 0) {
        return 1.0 + 0.1 * (double)(k % 9);
    }
    if (strcmp(pattern, "near") == 0) { /* sizes at least 4e-8 apart: none within
                                             CT_STEP_RTOL (1e-8) of another */
        const double sign = (k / 28) % 2 == 0 ? 1.0 : -1.0;
        return 1.0 + sign * near[k % 4] * (double)((k / 4) % 7 + 1) / 7.0;
    }
    if (strcmp(pattern, "wide") == 0) {
        return exp(2.0 * sin(0.003 * (double)k) + 0.5 * sin(0.7 * (double)k));
    }
    return 1.0 + 0.25 * sin(0.7 * (double)k); /* vary */
}

int main(int argc, char **argv)
{
    void *lib;
    fmi2CallbackFunctions cb;
    fmi2Component c, c2;
    fmi2ValueReference in[4] = {0, 1, 2, 3}, out[4] = {4, 5, 6, 7};
    fmi2Real u[4], y[4], y2[4];
    long k, steps, every;
    int exercise, timing;
    double t_start = 0.0, scale, t = 0.0, *ts = NULL, *hs = NULL;
    const double h = 2e-5;
    const char *pattern;

    if (argc < 6) {
        fprintf(stderr, "usage: host lib uri guid steps every [run|exercise|time] [scale]\n");
        return 2;
    }
    steps = atol(argv[4]);
    every = atol(argv[5]);
    exercise = argc > 6 && strcmp(argv[6], "exercise") == 0;
    timing = argc > 6 && strcmp(argv[6], "time") == 0;
    scale = argc > 7 ? atof(argv[7]) : 1.0;
    pattern = argc > 8 ? argv[8] : "fixed";
    /* The environment's locale, as an application sets it (LC_ALL=de_DE.UTF-8 gives a
       decimal comma): the FMU must read its resources the same in any locale. */
    setlocale(LC_ALL, "");
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 2;
    }
    {
        LOAD(fmi2Instantiate)
        LOAD(fmi2SetupExperiment)
        LOAD(fmi2EnterInitializationMode)
        LOAD(fmi2ExitInitializationMode)
        LOAD(fmi2SetReal)
        LOAD(fmi2GetReal)
        LOAD(fmi2DoStep)
        LOAD(fmi2Terminate)
        LOAD(fmi2FreeInstance)
        LOAD(fmi2GetFMUstate)
        LOAD(fmi2SetFMUstate)
        LOAD(fmi2FreeFMUstate)
        LOAD(fmi2SerializedFMUstateSize)
        LOAD(fmi2SerializeFMUstate)
        LOAD(fmi2DeSerializeFMUstate)
        LOAD(fmi2Reset)

        memset(&cb, 0, sizeof cb);
        cb.logger = logger;
        cb.allocateMemory = calloc;
        cb.freeMemory = free;
        if (timing) {
            int r;
            t_start = now();
            for (r = 0; r < 50; r++) {
                c = fmi2Instantiate("host", fmi2CoSimulation, argv[3], argv[2], &cb, fmi2False,
                                    fmi2False);
                CHECK(c != NULL);
                fmi2FreeInstance(c);
            }
            printf("instantiate_s %.6g\n", (now() - t_start) / 50.0);
        }
        c = fmi2Instantiate("host", fmi2CoSimulation, argv[3], argv[2], &cb, fmi2False, fmi2False);
        CHECK(c != NULL);
        CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
        CHECK(fmi2EnterInitializationMode(c) == fmi2OK);
        u[0] = u[2] = 6e4 * scale;
        u[1] = u[3] = (1e4 + 1e3) * scale;
        CHECK(fmi2SetReal(c, in, 4, u) == fmi2OK);
        CHECK(fmi2ExitInitializationMode(c) == fmi2OK);
        /* The steps' start times and sizes, computed before the timed loop (a host's own
           arithmetic is not the FMU's cost). */
        ts = malloc(sizeof(double) * (size_t)steps);
        hs = malloc(sizeof(double) * (size_t)steps);
        CHECK(ts != NULL && hs != NULL);
        for (k = 0; k < steps; k++) {
            if (strcmp(pattern, "fixed") == 0) {
                ts[k] = (double)k * h;
                hs[k] = h;
            } else if (strcmp(pattern, "jitter") == 0) {
                ts[k] = (double)k * h;
                hs[k] = (double)(k + 1) * h - (double)k * h;
            } else {
                ts[k] = t;
                hs[k] = h * step_factor(pattern, k);
                t += hs[k];
            }
        }
        t_start = now();
        for (k = 0; k < steps; k++) {
            int i;
            for (i = 0; i < 2; i++) {
                u[2 * i] = scale * (6e4 + 5e3 * sin(0.01 * (double)k * (i + 1)));
                u[2 * i + 1] = scale * (1e4 + 1e3 * cos(0.013 * (double)k * (i + 1)));
            }
            CHECK(fmi2SetReal(c, in, 4, u) == fmi2OK);
            CHECK(fmi2GetReal(c, out, 4, y) == fmi2OK);
            if (k % every == 0) {
                printf("%ld %.17g %.17g %.17g %.17g\n", k, y[0], y[1], y[2], y[3]);
            }
            if (exercise && k == steps / 2) {
                fmi2FMUstate s = NULL, s2 = NULL;
                size_t size = 0;
                fmi2Byte *bytes;
                fmi2Real bad[2];
                fmi2ValueReference vr2[2] = {0, 1};
                fmi2ValueReference param = 24;
                int r;
                /* Refusals change nothing, any number of times. */
                bad[0] = 1.0;
                bad[1] = NAN;
                for (r = 0; r < 100; r++) {
                    CHECK(fmi2SetReal(c, vr2, 2, bad) == fmi2Error);
                    CHECK(fmi2SetReal(c, &param, 1, bad) == fmi2Error);
                    CHECK(fmi2DoStep(c, (double)k * h, 0.0, fmi2True) == fmi2Discard);
                    CHECK(fmi2DoStep(c, (double)k * h, -1.0, fmi2True) == fmi2Discard);
                    CHECK(fmi2DoStep(c, (double)k * h - 1.0, h, fmi2True) == fmi2Error);
                }
                CHECK(fmi2GetReal(c, out, 4, y2) == fmi2OK);
                CHECK(memcmp(y, y2, sizeof y) == 0);
                /* State: get, step away, restore, compare; serialise round trip. */
                CHECK(fmi2GetFMUstate(c, &s) == fmi2OK);
                CHECK(fmi2DoStep(c, (double)k * h, h, fmi2True) == fmi2OK);
                CHECK(fmi2SetFMUstate(c, s) == fmi2OK);
                CHECK(fmi2GetReal(c, out, 4, y2) == fmi2OK);
                CHECK(memcmp(y, y2, sizeof y) == 0);
                CHECK(fmi2SerializedFMUstateSize(c, s, &size) == fmi2OK);
                bytes = malloc(size);
                CHECK(bytes != NULL);
                CHECK(fmi2SerializeFMUstate(c, s, bytes, size) == fmi2OK);
                CHECK(fmi2DeSerializeFMUstate(c, bytes, size, &s2) == fmi2OK);
                CHECK(fmi2DeSerializeFMUstate(c, bytes, size - 1, &s2) == fmi2Error);
                CHECK(fmi2SetFMUstate(c, s2) == fmi2OK);
                CHECK(fmi2GetReal(c, out, 4, y2) == fmi2OK);
                CHECK(memcmp(y, y2, sizeof y) == 0);
                free(bytes);
                fmi2FreeFMUstate(c, &s);
                fmi2FreeFMUstate(c, &s2);
                /* A second instance beside the first. */
                c2 = fmi2Instantiate("second", fmi2CoSimulation, argv[3], argv[2], &cb,
                                     fmi2False, fmi2False);
                CHECK(c2 != NULL);
                CHECK(fmi2SetupExperiment(c2, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
                CHECK(fmi2EnterInitializationMode(c2) == fmi2OK);
                CHECK(fmi2ExitInitializationMode(c2) == fmi2OK);
                CHECK(fmi2DoStep(c2, 0.0, 3e-5, fmi2True) == fmi2OK);
                CHECK(fmi2Reset(c2) == fmi2OK);
                fmi2FreeInstance(c2);
                CHECK(fmi2Instantiate("bad", fmi2CoSimulation, "{wrong}", argv[2], &cb,
                                      fmi2False, fmi2False) == NULL);
                if (argc > 9) {
                    CHECK(fmi2GetFMUstate(c, &s) == fmi2OK);
                    CHECK(exercise_model_exchange(lib, &cb, argv[3], argv[2],
                                                  (size_t)atol(argv[9]), s) == 0);
                    fmi2FreeFMUstate(c, &s);
                }
            }
            CHECK(fmi2DoStep(c, ts[k], hs[k], fmi2True) == fmi2OK);
        }
        if (timing) {
            printf("step_s %.6g\n", (now() - t_start) / (double)steps);
        }
        free(ts);
        free(hs);
        CHECK(fmi2Terminate(c) == fmi2OK);
        fmi2FreeInstance(c);
    }
    dlclose(lib);
    return 0;
}
