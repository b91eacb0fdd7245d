/* A plain Windows host for the GUID check of the pythonfmu FMUs (native/pythonfmu_guid.c,
   built for win64): loads the FMU's binary, prints fmi2GetVersion, then instantiates with
   the GUID given (the word NULL for a null pointer) and prints "instance: yes" or
   "instance: NULL" and every message logged. Cross-compiled with MinGW-w64 and run under
   Wine by tests/test_fmu.py. C99.

   usage: guid_host_win <binary.dll> <guid|NULL> */

#include <windows.h>

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list args;
    (void)env;
    (void)category;
    printf("log [%s] status %d: ", name == NULL ? "" : name, (int)status);
    va_start(args, message);
    vprintf(message, args);
    va_end(args);
    printf("\n");
}

int main(int argc, char **argv)
{
    HMODULE lib;
    FARPROC f;
    fmi2GetVersionTYPE *version;
    fmi2InstantiateTYPE *instantiate;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c;
    if (argc != 3) {
        fprintf(stderr, "usage: %s <binary.dll> <guid|NULL>\n", argv[0]);
        return 2;
    }
    lib = LoadLibraryA(argv[1]);
    if (lib == NULL) {
        printf("cannot load %s: Windows error %lu\n", argv[1], (unsigned long)GetLastError());
        return 1;
    }
    f = GetProcAddress(lib, "fmi2GetVersion");
    memcpy(&version, &f, sizeof version);
    f = GetProcAddress(lib, "fmi2Instantiate");
    memcpy(&instantiate, &f, sizeof instantiate);
    if (version == NULL || instantiate == NULL) {
        printf("the binary lacks fmi2GetVersion or fmi2Instantiate\n");
        return 1;
    }
    printf("version: %s\n", version());
    c = instantiate("wine", fmi2CoSimulation, strcmp(argv[2], "NULL") == 0 ? NULL : argv[2],
                    "file:///C:/", &callbacks, fmi2False, fmi2False);
    printf("instance: %s\n", c == NULL ? "NULL" : "yes");
    fflush(stdout);
    return 0;
}
