/* The GUID check of the pythonfmu FMUs (CurvedTrack, TwoAxleVehicle built with pythonfmu).

   pythonfmu 0.7's binary does not pass the GUID a host gives fmi2Instantiate on to the
   Python slave, so a host holding another build's modelDescription.xml would run this
   build unwarned. This library takes the binary's place in the FMU: fmi2Instantiate
   refuses (NULL, with a message) a GUID other than the build's, then loads pythonfmu's
   binary, kept beside it as <modelIdentifier>_pythonfmu.<ext>, and every other function
   passes its arguments straight through to it. It holds no state of its own, so the FMU
   behaves exactly as pythonfmu's in all else, except at exit on Linux, where it releases
   pythonfmu's Python state before pythonfmu's own teardown frees it twice (see
   release_at_exit).

   Compiled by fmu_src/packaging.py at each pythonfmu build, with
     CT_EXPECTED_GUID  the build's GUID (a string literal; without it every instance is
                       refused), and
     CT_TARGET_FILE    the file name of pythonfmu's binary (a string literal).
   C99, for Linux (dlopen, dladdr, pthread_once) and 64-bit Windows (LoadLibraryExW,
   GetModuleHandleExW, InitOnceExecuteOnce; cross-compiled with MinGW-w64), the two
   platforms pythonfmu ships binaries for. */

#ifdef _WIN32
#define _WIN32_WINNT 0x0600 /* InitOnceExecuteOnce: Windows Vista and later */
#include <windows.h>
#else
#define _GNU_SOURCE /* dladdr */
#include <dlfcn.h>
#include <pthread.h>
#endif
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

/* Compiled without a GUID, the check refuses every instance. An empty string stands for
   "none" (no GUID of this project is empty), so no path passes NULL to strcmp. */
#ifdef CT_EXPECTED_GUID
static const char expected_guid[] = CT_EXPECTED_GUID;
#else
static const char expected_guid[] = "";
#endif
#ifndef CT_TARGET_FILE
#define CT_TARGET_FILE "(not configured)"
#endif

/* The functions pythonfmu's binary exports, besides the two answered here. */
#define CT_FORWARDED(X)                                                                     \
    X(fmi2SetDebugLogging)                                                                  \
    X(fmi2Instantiate)                                                                      \
    X(fmi2FreeInstance)                                                                     \
    X(fmi2SetupExperiment)                                                                  \
    X(fmi2EnterInitializationMode)                                                          \
    X(fmi2ExitInitializationMode)                                                           \
    X(fmi2Terminate)                                                                        \
    X(fmi2Reset)                                                                            \
    X(fmi2GetReal)                                                                          \
    X(fmi2GetInteger)                                                                       \
    X(fmi2GetBoolean)                                                                       \
    X(fmi2GetString)                                                                        \
    X(fmi2SetReal)                                                                          \
    X(fmi2SetInteger)                                                                       \
    X(fmi2SetBoolean)                                                                       \
    X(fmi2SetString)                                                                        \
    X(fmi2GetFMUstate)                                                                      \
    X(fmi2SetFMUstate)                                                                      \
    X(fmi2FreeFMUstate)                                                                     \
    X(fmi2SerializedFMUstateSize)                                                           \
    X(fmi2SerializeFMUstate)                                                                \
    X(fmi2DeSerializeFMUstate)                                                              \
    X(fmi2GetDirectionalDerivative)                                                         \
    X(fmi2SetRealInputDerivatives)                                                          \
    X(fmi2GetRealOutputDerivatives)                                                         \
    X(fmi2DoStep)                                                                           \
    X(fmi2CancelStep)                                                                       \
    X(fmi2GetStatus)                                                                        \
    X(fmi2GetRealStatus)                                                                    \
    X(fmi2GetIntegerStatus)                                                                 \
    X(fmi2GetBooleanStatus)                                                                 \
    X(fmi2GetStringStatus)

#define CT_MEMBER(name) name##TYPE *name;
static struct {
    CT_FORWARDED(CT_MEMBER)
    int loaded;               /* every function above found */
    char problem[4096 + 256]; /* why not, when not */
} target;

static const char here = 0; /* an object of this library, to find its file */

#ifdef _WIN32
/* Windows: paths in UTF-16 (a folder name outside the ANSI code page must still work). */

/* The path of pythonfmu's binary: this library's own path with CT_TARGET_FILE as its
   file name. 0 on success, else the reason is in target.problem. */
static int target_path(wchar_t *path, size_t size)
{
    HMODULE self;
    DWORD n;
    size_t dir, i;
    const char *name = CT_TARGET_FILE;
    if (!GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS |
                                GET_MODULE_HANDLE_EX_FLAG_UNCHANGED_REFCOUNT,
                            (LPCWSTR)(const void *)&here, &self)) {
        snprintf(target.problem, sizeof target.problem, "cannot find the FMU's binary folder");
        return 1;
    }
    n = GetModuleFileNameW(self, path, (DWORD)size);
    if (n == 0 || n >= size) {
        snprintf(target.problem, sizeof target.problem, "the FMU's binary folder path is too long");
        return 1;
    }
    for (dir = n; dir > 0 && path[dir - 1] != L'\\' && path[dir - 1] != L'/'; --dir) {
    }
    if (dir + strlen(name) + 1 > size) {
        snprintf(target.problem, sizeof target.problem, "the FMU's binary folder path is too long");
        return 1;
    }
    for (i = 0; name[i] != '\0'; ++i) { /* the file name is ASCII (the build checks it) */
        path[dir + i] = (wchar_t)(unsigned char)name[i];
    }
    path[dir + i] = L'\0';
    return 0;
}

static BOOL CALLBACK load_target(PINIT_ONCE once, PVOID parameter, PVOID *context)
{
    wchar_t path[4096];
    HMODULE handle;
    FARPROC symbol;
    (void)once;
    (void)parameter;
    (void)context;
    if (target_path(path, sizeof path / sizeof path[0]) != 0) {
        return TRUE;
    }
    /* The altered search path: pythonfmu's binary's own dependencies are looked for in its
       folder first, as when a host loads it directly. */
    handle = LoadLibraryExW(path, NULL, LOAD_WITH_ALTERED_SEARCH_PATH);
    if (handle == NULL) {
        snprintf(target.problem, sizeof target.problem,
                 "cannot load %s (Windows error %lu: the binary or a DLL it needs, such as "
                 "the Python runtime's python3.dll, is missing)",
                 CT_TARGET_FILE, (unsigned long)GetLastError());
        return TRUE;
    }
#define CT_LOAD(name)                                                                        \
    symbol = GetProcAddress(handle, #name);                                                  \
    if (symbol == NULL) {                                                                    \
        snprintf(target.problem, sizeof target.problem, "%s has no %s", CT_TARGET_FILE, #name); \
        return TRUE;                                                                         \
    }                                                                                        \
    memcpy(&target.name, &symbol, sizeof target.name);
    CT_FORWARDED(CT_LOAD)
#undef CT_LOAD
    target.loaded = 1;
    return TRUE;
}

static INIT_ONCE target_once = INIT_ONCE_STATIC_INIT;

static void load_target_once(void) { InitOnceExecuteOnce(&target_once, load_target, NULL, NULL); }

#else /* POSIX */

/* The path of pythonfmu's binary: this library's own path with CT_TARGET_FILE as its
   file name. 0 on success, else the reason is in target.problem. */
static int target_path(char *path, size_t size)
{
    Dl_info info;
    const char *slash;
    size_t dir;
    if (dladdr(&here, &info) == 0 || info.dli_fname == NULL) {
        snprintf(target.problem, sizeof target.problem, "cannot find the FMU's binary folder");
        return 1;
    }
    slash = strrchr(info.dli_fname, '/');
    dir = slash == NULL ? 0 : (size_t)(slash - info.dli_fname) + 1;
    if (dir + strlen(CT_TARGET_FILE) + 1 > size) {
        snprintf(target.problem, sizeof target.problem, "the FMU's binary folder path is too long");
        return 1;
    }
    memcpy(path, info.dli_fname, dir);
    strcpy(path + dir, CT_TARGET_FILE);
    return 0;
}

/* pythonfmu 0.7's binary keeps its Python-state object in a static std::shared_ptr. At
   exit, its C++ static destructor frees that object first, and then the binary's
   __attribute__((destructor)) function (run by _dl_fini, later in the same exit) resets
   the destroyed pointer again, which decrements the freed block's reference count: a
   write into freed memory that glibc may later catch as heap corruption ("corrupted
   double-linked list", the host aborted after every instance was freed); valgrind shows
   it at every exit of a host that made an instance. The binary exports that reset as
   finalizePythonInterpreter. Called before the static destructor, it releases the
   object while the pointer is intact and leaves it empty, so that both later steps find
   nothing to free. exit() runs handlers in the reverse order of their registration, so a
   handler registered after the binary is loaded (which registers its destructors while it
   loads) runs before them. glibc also runs the handlers a library registered when that
   library is unloaded, so this library pins itself (RTLD_NODELETE): the handler runs at
   exit only, never at a host's dlclose, and a host that unloads and reloads the FMU keeps pythonfmu's Python state, as
   without this library. (A reload from the same path gets this library back as it was,
   as it gets pythonfmu's binary, which this library never unloads, and the slave module
   Python imported.) */
static void release_at_exit(void *handle)
{
    Dl_info info;
    void (*release)(void);
    void *symbol = dlsym(handle, "finalizePythonInterpreter");
    if (symbol == NULL || dladdr(&here, &info) == 0 || info.dli_fname == NULL) {
        return; /* another pythonfmu binary, or this library cannot be pinned: as before */
    }
    if (dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE) == NULL) {
        return;
    }
    /* pythonfmu's binary is never unloaded (load_target keeps it), so its function is
       still there at exit. */
    memcpy(&release, &symbol, sizeof release);
    atexit(release);
}

static void load_target(void)
{
    char path[4096];
    void *handle, *symbol;
    if (target_path(path, sizeof path) != 0) {
        return;
    }
    handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (handle == NULL) {
        snprintf(target.problem, sizeof target.problem, "cannot load %s: %s", path, dlerror());
        return;
    }
    /* memcpy: ISO C has no conversion from an object pointer to a function pointer;
       POSIX guarantees that a dlsym result is one. */
#define CT_LOAD(name)                                                                        \
    symbol = dlsym(handle, #name);                                                           \
    if (symbol == NULL) {                                                                    \
        snprintf(target.problem, sizeof target.problem, "%s has no %s", path, #name);       \
        return;                                                                              \
    }                                                                                        \
    memcpy(&target.name, &symbol, sizeof target.name);
    CT_FORWARDED(CT_LOAD)
#undef CT_LOAD
    target.loaded = 1;
    release_at_exit(handle);
}

static pthread_once_t target_once = PTHREAD_ONCE_INIT;

static void load_target_once(void) { pthread_once(&target_once, load_target); }

#endif

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    const int logs = functions != NULL && functions->logger != NULL;
    if (expected_guid[0] == '\0') {
        if (logs) {
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "error",
                              "fmi2Instantiate: this GUID check was compiled without the "
                              "FMU's GUID; instance refused");
        }
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, expected_guid) != 0) {
        if (logs) {
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "error",
                              "fmi2Instantiate: GUID %s is not this FMU's (%s): the host's "
                              "modelDescription.xml belongs to another build; instance refused",
                              fmuGUID == NULL ? "NULL" : fmuGUID, expected_guid);
        }
        return NULL;
    }
    load_target_once();
    if (!target.loaded) {
        if (logs) {
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "error",
                              "fmi2Instantiate: %s", target.problem);
        }
        return NULL;
    }
    return target.fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions,
                                  visible, loggingOn);
}

/* Every other function takes an instance, which only fmi2Instantiate (after loading the
   target) gives: without the target, no instance exists and the call is an error. */
#define CT_CALL(name, args)                                                                  \
    if (!target.loaded) {                                                                    \
        return fmi2Error;                                                                    \
    }                                                                                        \
    return target.name args;

void fmi2FreeInstance(fmi2Component c)
{
    if (target.loaded) {
        target.fmi2FreeInstance(c);
    }
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    CT_CALL(fmi2SetDebugLogging, (c, loggingOn, nCategories, categories))
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    CT_CALL(fmi2SetupExperiment,
            (c, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime))
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { CT_CALL(fmi2EnterInitializationMode, (c)) }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) { CT_CALL(fmi2ExitInitializationMode, (c)) }

fmi2Status fmi2Terminate(fmi2Component c) { CT_CALL(fmi2Terminate, (c)) }

fmi2Status fmi2Reset(fmi2Component c) { CT_CALL(fmi2Reset, (c)) }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    CT_CALL(fmi2GetReal, (c, vr, nvr, value))
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    CT_CALL(fmi2GetInteger, (c, vr, nvr, value))
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    CT_CALL(fmi2GetBoolean, (c, vr, nvr, value))
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    CT_CALL(fmi2GetString, (c, vr, nvr, value))
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    CT_CALL(fmi2SetReal, (c, vr, nvr, value))
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    CT_CALL(fmi2SetInteger, (c, vr, nvr, value))
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    CT_CALL(fmi2SetBoolean, (c, vr, nvr, value))
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    CT_CALL(fmi2SetString, (c, vr, nvr, value))
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    CT_CALL(fmi2GetFMUstate, (c, state))
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    CT_CALL(fmi2SetFMUstate, (c, state))
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    CT_CALL(fmi2FreeFMUstate, (c, state))
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    CT_CALL(fmi2SerializedFMUstateSize, (c, state, size))
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size)
{
    CT_CALL(fmi2SerializeFMUstate, (c, state, bytes, size))
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state)
{
    CT_CALL(fmi2DeSerializeFMUstate, (c, bytes, size, state))
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    CT_CALL(fmi2GetDirectionalDerivative, (c, vUnknown, nUnknown, vKnown, nKnown, dvKnown, dvUnknown))
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    CT_CALL(fmi2SetRealInputDerivatives, (c, vr, nvr, order, value))
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[])
{
    CT_CALL(fmi2GetRealOutputDerivatives, (c, vr, nvr, order, value))
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    CT_CALL(fmi2DoStep,
            (c, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint))
}

fmi2Status fmi2CancelStep(fmi2Component c) { CT_CALL(fmi2CancelStep, (c)) }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    CT_CALL(fmi2GetStatus, (c, s, value))
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    CT_CALL(fmi2GetRealStatus, (c, s, value))
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    CT_CALL(fmi2GetIntegerStatus, (c, s, value))
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    CT_CALL(fmi2GetBooleanStatus, (c, s, value))
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    CT_CALL(fmi2GetStringStatus, (c, s, value))
}
