/* A plain C FMI 2.0 co-simulation importer, as small as one can be: it loads an FMU's binary, sets Real
 * start values, steps it and prints one Real variable. No Python anywhere in the program: the FMU brings
 * its runtime up. tests/test_hosts.py compiles it and runs every FMU we build with it.
 *
 * usage: fmi2_host BINARY GUID RESOURCE_URI VALUE_REFERENCE STEPS STEP_SIZE [VR=VALUE ...]
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list args;
    (void)env;
    (void)category;
    va_start(args, message);
    fprintf(stderr, "[%s %d] ", instance, (int)status);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

static void *symbol(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "missing %s\n", name);
        exit(4);
    }
    return f;
}

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: %s BINARY GUID RESOURCE_URI VALUE_REFERENCE STEPS STEP_SIZE [VR=VALUE ...]\n",
                argv[0]);
        return 1;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 2;
    }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)symbol(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)symbol(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)symbol(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave = (fmi2ExitInitializationModeTYPE *)symbol(lib, "fmi2ExitInitializationMode");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)symbol(lib, "fmi2DoStep");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)symbol(lib, "fmi2GetReal");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)symbol(lib, "fmi2SetReal");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)symbol(lib, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)symbol(lib, "fmi2FreeInstance");

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("host", fmi2CoSimulation, argv[2], argv[3], &callbacks, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 3;
    }
    for (int i = 7; i < argc; i++) { /* start values */
        char *end;
        fmi2ValueReference start_vr = (fmi2ValueReference)strtoul(argv[i], &end, 10);
        fmi2Real start = strtod(end + 1, NULL);
        if (*end != '=' || set_real(c, &start_vr, 1, &start) > fmi2Warning) {
            fprintf(stderr, "setting %s failed\n", argv[i]);
            return 8;
        }
    }
    fmi2ValueReference vr = (fmi2ValueReference)strtoul(argv[4], NULL, 10);
    long steps = strtol(argv[5], NULL, 10);
    double h = strtod(argv[6], NULL);
    if (setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning || enter(c) > fmi2Warning ||
        leave(c) > fmi2Warning) {
        fprintf(stderr, "initialization failed\n");
        return 5;
    }
    for (long k = 0; k < steps; k++) {
        if (do_step(c, k * h, h, fmi2True) > fmi2Warning) {
            fprintf(stderr, "fmi2DoStep failed at t = %g\n", k * h);
            return 6;
        }
    }
    fmi2Real value;
    if (get_real(c, &vr, 1, &value) > fmi2Warning) return 7;
    printf("%.17g\n", value);
    terminate(c);
    free_instance(c);
    return 0;
}
