/* A plain C FMI 3.0 co-simulation importer, as small as one can be: it loads an FMU's binary, sets Float64
 * start values, steps it and prints one Float64 variable. No Python anywhere in the program: the FMU brings
 * its runtime up. tests/test_fmi3.py compiles it (with the FMI 3.0 headers shipped in pythonfmu3) and runs
 * every FMI 3.0 FMU we build with it.
 *
 * usage: fmi3_host BINARY INSTANTIATION_TOKEN RESOURCE_PATH VALUE_REFERENCE STEPS STEP_SIZE [VR=VALUE ...]
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi3Functions.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    fprintf(stderr, "[%d %s] %s\n", (int)status, category ? category : "", message ? message : "");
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
        fprintf(stderr, "usage: %s BINARY TOKEN RESOURCE_PATH VALUE_REFERENCE STEPS STEP_SIZE [VR=VALUE ...]\n",
                argv[0]);
        return 1;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 2;
    }
    fmi3InstantiateCoSimulationTYPE *instantiate =
        (fmi3InstantiateCoSimulationTYPE *)symbol(lib, "fmi3InstantiateCoSimulation");
    fmi3EnterInitializationModeTYPE *enter = (fmi3EnterInitializationModeTYPE *)symbol(lib, "fmi3EnterInitializationMode");
    fmi3ExitInitializationModeTYPE *leave = (fmi3ExitInitializationModeTYPE *)symbol(lib, "fmi3ExitInitializationMode");
    fmi3DoStepTYPE *do_step = (fmi3DoStepTYPE *)symbol(lib, "fmi3DoStep");
    fmi3GetFloat64TYPE *get_float64 = (fmi3GetFloat64TYPE *)symbol(lib, "fmi3GetFloat64");
    fmi3SetFloat64TYPE *set_float64 = (fmi3SetFloat64TYPE *)symbol(lib, "fmi3SetFloat64");
    fmi3TerminateTYPE *terminate = (fmi3TerminateTYPE *)symbol(lib, "fmi3Terminate");
    fmi3FreeInstanceTYPE *free_instance = (fmi3FreeInstanceTYPE *)symbol(lib, "fmi3FreeInstance");

    fmi3Instance c = instantiate("host", argv[2], argv[3], fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0, NULL,
                                 logger, NULL);
    if (!c) {
        fprintf(stderr, "fmi3InstantiateCoSimulation failed\n");
        return 3;
    }
    for (int i = 7; i < argc; i++) { /* start values */
        char *end;
        fmi3ValueReference start_vr = (fmi3ValueReference)strtoul(argv[i], &end, 10);
        fmi3Float64 start = strtod(end + 1, NULL);
        if (*end != '=' || set_float64(c, &start_vr, 1, &start, 1) > fmi3Warning) {
            fprintf(stderr, "setting %s failed\n", argv[i]);
            return 8;
        }
    }
    fmi3ValueReference vr = (fmi3ValueReference)strtoul(argv[4], NULL, 10);
    long steps = strtol(argv[5], NULL, 10);
    double h = strtod(argv[6], NULL);
    if (enter(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) > fmi3Warning || leave(c) > fmi3Warning) {
        fprintf(stderr, "initialization failed\n");
        return 5;
    }
    for (long k = 0; k < steps; k++) {
        fmi3Boolean event, stop, early;
        fmi3Float64 last;
        if (do_step(c, k * h, h, fmi3True, &event, &stop, &early, &last) > fmi3Warning || stop) {
            fprintf(stderr, "fmi3DoStep failed at t = %g\n", k * h);
            return 6;
        }
    }
    fmi3Float64 value;
    if (get_float64(c, &vr, 1, &value, 1) > fmi3Warning) return 7;
    printf("%.17g\n", value);
    terminate(c);
    free_instance(c);
    return 0;
}
