/* The x86_64-linux binary of every quadcosim FMI 3.0 FMU: brings up the Python runtime, then forwards FMI 3.0
 * co-simulation to pythonfmu3.
 *
 * pythonfmu3 0.3.4's library (beside this one as binaries/x86_64-linux/libpythonfmu-export.so) has the faults
 * of pythonfmu 0.7's that launcher.c works around, and the same fixes apply (python_runtime.h is shared):
 * it leaves 41 CPython symbols undefined and does not link libpython, so a host without Python cannot load it;
 * it keeps a global std::shared_ptr<PyState> that a library destructor resets after the exit handlers
 * destroyed it (its C++ symbols are STB_GNU_UNIQUE: never unloaded), so the launcher resets it
 * (finalizePythonInterpreter) right after every instantiation, when Python already runs and the PyState does
 * nothing. Its calls take the GIL with PyGILState_Ensure, as 0.7's do: a Python host may call them holding it.
 *
 * What the launcher adds to pythonfmu3 for FMI 3.0:
 *   - the start time: pythonfmu3's fmi3EnterInitializationMode drops startTime and stopTime (Python never
 *     hears of them), so the launcher first sets them as a String of the reserved value reference
 *     SETUP_REFERENCE ("start stop" in C99 hexadecimal floats, stop "nan" if undefined; fmus/fmi/fmi3.py);
 *   - the functions pythonfmu3 leaves "not implemented" (Float32, Int8 ... UInt32, Binary, Clock, intervals,
 *     dependencies, ...) throw a C++ exception through C in pythonfmu3, which ends the host: here they log
 *     what the FMU lacks and return fmi3Error; so do model exchange, scheduled execution and event mode
 *     (fmi3InstantiateScheduledExecution throws in pythonfmu3);
 *   - fmi3DoStep's eventHandlingNeeded and earlyReturn, which pythonfmu3 never writes, are set to false;
 *   - FMU states carry the instance's instantiation token, and a state of another FMU is refused, as in
 *     launcher.c; an error the block logs while setting a state makes fmi3SetFMUState return fmi3Error;
 *   - messages: warnings and errors always reach the host's logger, the rest when debug logging is on (for
 *     the categories fmi3SetDebugLogging named).
 */
#include "python_runtime.h" /* bringing Python up: shared with the FMI 2.0 launcher (launcher.c) */

#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>

#include "fmi3Functions.h" /* the standard FMI 3.0 headers, shipped with pythonfmu3 */

#define EXPORT FMI3_Export
#define STATE_MAGIC 0x71637374617433ULL /* "qcstat3" */
#define STATE_HEADER "quadcosim-fmu-state 1 "
/* keep equal to fmus/fmi/fmi3.py: SETUP_REFERENCE */
#define SETUP_REFERENCE 0x7FFFFFF0u

/* ---- pythonfmu3's FMI functions ------------------------------------------------------------------ */
typedef struct {
    fmi3InstantiateCoSimulationTYPE *InstantiateCoSimulation;
    fmi3FreeInstanceTYPE *FreeInstance;
    fmi3EnterInitializationModeTYPE *EnterInitializationMode;
    fmi3ExitInitializationModeTYPE *ExitInitializationMode;
    fmi3TerminateTYPE *Terminate;
    fmi3ResetTYPE *Reset;
    fmi3GetFloat64TYPE *GetFloat64;
    fmi3GetInt32TYPE *GetInt32;
    fmi3GetInt64TYPE *GetInt64;
    fmi3GetUInt64TYPE *GetUInt64;
    fmi3GetBooleanTYPE *GetBoolean;
    fmi3GetStringTYPE *GetString;
    fmi3SetFloat64TYPE *SetFloat64;
    fmi3SetInt32TYPE *SetInt32;
    fmi3SetInt64TYPE *SetInt64;
    fmi3SetUInt64TYPE *SetUInt64;
    fmi3SetBooleanTYPE *SetBoolean;
    fmi3SetStringTYPE *SetString;
    fmi3GetFMUStateTYPE *GetFMUState;
    fmi3SetFMUStateTYPE *SetFMUState;
    fmi3FreeFMUStateTYPE *FreeFMUState;
    fmi3SerializedFMUStateSizeTYPE *SerializedFMUStateSize;
    fmi3SerializeFMUStateTYPE *SerializeFMUState;
    fmi3DeserializeFMUStateTYPE *DeserializeFMUState;
    fmi3DoStepTYPE *DoStep;
    void (*finalizePythonInterpreter)(void);
} PythonFmu3;

static pthread_mutex_t runtime_lock = PTHREAD_MUTEX_INITIALIZER; /* as in launcher.c */
static int runtime_ready;
static int instantiating; /* pythonfmu3 instantiations in progress: its PyState may not be reset then */
static PythonFmu3 fmu;

typedef struct {
    fmi3Instance inner; /* pythonfmu3's instance */
    fmi3InstanceEnvironment host_environment;
    fmi3LogMessageCallback host_log;
    char *guid; /* the instantiation token */
    int logging_on;
    size_t n_categories;
    char **categories;
    fmi3Status logged; /* worst status pythonfmu3 logged during the current call */
} Instance;

typedef struct {
    uint64_t magic;
    char *guid; /* of the FMU whose instance made it */
    fmi3FMUState inner; /* pythonfmu3's state */
} State;

/* ---- logging ------------------------------------------------------------------------------------- */
static void log_to(fmi3LogMessageCallback log, fmi3InstanceEnvironment environment, fmi3Status status,
                   const char *format, ...) {
    char text[MESSAGE_SIZE];
    va_list args;
    static const char *category[] = {"logAll", "logStatusWarning", "logStatusDiscard", "logStatusError",
                                     "logStatusFatal"};
    if (log == NULL) return;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    log(environment, status, category[status], text);
}

#define LOG_ERROR(inst, ...) log_to((inst)->host_log, (inst)->host_environment, fmi3Error, __VA_ARGS__)

static int category_enabled(const Instance *inst, fmi3String category) {
    size_t i;
    if (inst->n_categories == 0) return 1;
    for (i = 0; i < inst->n_categories; i++)
        if (category != NULL && strcmp(inst->categories[i], category) == 0) return 1;
    return 0;
}

/* pythonfmu3 logs through this (its environment is our instance) */
static void proxy_log(fmi3InstanceEnvironment environment, fmi3Status status, fmi3String category,
                      fmi3String message) {
    Instance *inst = (Instance *)environment;
    if (status > inst->logged) inst->logged = status;
    if (status >= fmi3Warning || (inst->logging_on && category_enabled(inst, category)))
        inst->host_log(inst->host_environment, status, category ? category : "", message ? message : "");
}

/* ---- bringing the runtime up ----------------------------------------------------------------------- */
typedef struct {
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment environment;
} Warner;

static void warn_host(void *context, const char *text) {
    Warner *w = (Warner *)context;
    log_to(w->log, w->environment, fmi3Warning, "%s", text);
}

#define RESOLVE(name)                                                                                    \
    do {                                                                                                 \
        *(void **)(&fmu.name) = dlsym(lib, "fmi3" #name);                                                \
        if (fmu.name == NULL) {                                                                          \
            snprintf(why, why_size, "%s/%s has no fmi3" #name, dir, PYTHONFMU_FILE);                     \
            return 0;                                                                                    \
        }                                                                                                \
    } while (0)

static int load_pythonfmu3(char *why, size_t why_size) {
    char dir[PATH_SIZE];
    void *lib = open_pythonfmu(dir, sizeof dir, why, why_size);
    if (lib == NULL) return 0;
    RESOLVE(InstantiateCoSimulation);
    RESOLVE(FreeInstance);
    RESOLVE(EnterInitializationMode);
    RESOLVE(ExitInitializationMode);
    RESOLVE(Terminate);
    RESOLVE(Reset);
    RESOLVE(GetFloat64);
    RESOLVE(GetInt32);
    RESOLVE(GetInt64);
    RESOLVE(GetUInt64);
    RESOLVE(GetBoolean);
    RESOLVE(GetString);
    RESOLVE(SetFloat64);
    RESOLVE(SetInt32);
    RESOLVE(SetInt64);
    RESOLVE(SetUInt64);
    RESOLVE(SetBoolean);
    RESOLVE(SetString);
    RESOLVE(GetFMUState);
    RESOLVE(SetFMUState);
    RESOLVE(FreeFMUState);
    RESOLVE(SerializedFMUStateSize);
    RESOLVE(SerializeFMUState);
    RESOLVE(DeserializeFMUState);
    RESOLVE(DoStep);
    *(void **)(&fmu.finalizePythonInterpreter) = dlsym(lib, "finalizePythonInterpreter");
    if (fmu.finalizePythonInterpreter == NULL) {
        snprintf(why, why_size, "%s/%s has no finalizePythonInterpreter (not pythonfmu3's library)", dir,
                 PYTHONFMU_FILE);
        return 0;
    }
    return 1;
}

/* Called with runtime_lock held. Returns 0 with the reason in `why`. */
static int bring_up_runtime(fmi3LogMessageCallback log, fmi3InstanceEnvironment environment,
                            fmi3String resource_path, char *why, size_t why_size) {
    char resources[PATH_SIZE];
    Warner warner = {log, environment};
    if (runtime_ready) return 1;
    if (!resource_directory(resource_path, resources, sizeof resources)) {
        snprintf(why, why_size, "the resource path %s is not an absolute path of a directory",
                 resource_path ? resource_path : "(null)");
        return 0;
    }
    if (!bring_up_python(resources, warn_host, &warner, why, why_size)) return 0;
    if (!load_pythonfmu3(why, why_size)) return 0;
    runtime_ready = 1;
    return 1;
}

/* ---- instances ----------------------------------------------------------------------------------------- */
static char *copy_string(const char *s) { return strdup(s ? s : ""); }

static void free_categories(Instance *inst) {
    size_t i;
    for (i = 0; i < inst->n_categories; i++) free(inst->categories[i]);
    free(inst->categories);
    inst->categories = NULL;
    inst->n_categories = 0;
}

static void free_instance_record(Instance *inst) {
    free_categories(inst);
    free(inst->guid);
    free(inst);
}

EXPORT const char *fmi3GetVersion(void) { return fmi3Version; }

EXPORT fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                                fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                                fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                                const fmi3ValueReference requiredIntermediateVariables[],
                                                size_t nRequiredIntermediateVariables,
                                                fmi3InstanceEnvironment instanceEnvironment,
                                                fmi3LogMessageCallback logMessage,
                                                fmi3IntermediateUpdateCallback intermediateUpdate) {
    char why[MESSAGE_SIZE];
    Instance *inst;
    int ready;
    (void)earlyReturnAllowed; /* it never returns early (mightReturnEarlyFromDoStep="false") */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate; /* providesIntermediateUpdate="false" */
    if (logMessage == NULL) return NULL; /* a logger is where the reasons go */
    if (eventModeUsed) {
        log_to(logMessage, instanceEnvironment, fmi3Error,
               "%s: this FMU has no event mode (hasEventMode=\"false\"): instantiate it with eventModeUsed = false",
               instanceName ? instanceName : "");
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        log_to(logMessage, instanceEnvironment, fmi3Error,
               "%s: this FMU provides no intermediate update (providesIntermediateUpdate=\"false\")",
               instanceName ? instanceName : "");
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof *inst);
    if (inst == NULL) return NULL;
    inst->host_environment = instanceEnvironment;
    inst->host_log = logMessage;
    inst->guid = copy_string(instantiationToken);
    inst->logging_on = loggingOn;

    pthread_mutex_lock(&runtime_lock);
    ready = bring_up_runtime(logMessage, instanceEnvironment, resourcePath, why, sizeof why);
    if (ready) instantiating++;
    pthread_mutex_unlock(&runtime_lock);
    if (!ready) {
        log_to(logMessage, instanceEnvironment, fmi3Error, "%s", why);
        free_instance_record(inst);
        return NULL;
    }
    /* pythonfmu3 logs through the proxy with debug logging on; the proxy filters for the host */
    inst->inner = fmu.InstantiateCoSimulation(instanceName, instantiationToken, resourcePath, visible, fmi3True,
                                              fmi3False, fmi3False, NULL, 0, inst, proxy_log, NULL);
    pthread_mutex_lock(&runtime_lock);
    if (--instantiating == 0) fmu.finalizePythonInterpreter(); /* pythonfmu3's idle PyState: see the top */
    pthread_mutex_unlock(&runtime_lock);
    if (inst->inner == NULL) { /* pythonfmu3 logged why */
        free_instance_record(inst);
        return NULL;
    }
    return inst;
}

EXPORT fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                                 fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                                 fmi3InstanceEnvironment instanceEnvironment,
                                                 fmi3LogMessageCallback logMessage) {
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    log_to(logMessage, instanceEnvironment, fmi3Error, "%s: this FMU supports co-simulation only (fmi3Instantiate"
           "ModelExchange was called)", instanceName ? instanceName : "");
    return NULL;
}

EXPORT fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                                      fmi3String resourcePath, fmi3Boolean visible,
                                                      fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                                      fmi3LogMessageCallback logMessage,
                                                      fmi3ClockUpdateCallback clockUpdate,
                                                      fmi3LockPreemptionCallback lockPreemption,
                                                      fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    log_to(logMessage, instanceEnvironment, fmi3Error, "%s: this FMU supports co-simulation only (fmi3Instantiate"
           "ScheduledExecution was called)", instanceName ? instanceName : "");
    return NULL;
}

#define INST(c) ((Instance *)(c))
#define INNER(c) (((Instance *)(c))->inner)
#define CHECK(c)                                                                                         \
    if ((c) == NULL) return fmi3Error

EXPORT void fmi3FreeInstance(fmi3Instance c) {
    if (c == NULL) return;
    fmu.FreeInstance(INNER(c));
    free_instance_record(INST(c));
}

EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                                      const fmi3String categories[]) {
    Instance *inst = INST(c);
    size_t i;
    CHECK(c);
    free_categories(inst);
    inst->logging_on = loggingOn;
    if (nCategories > 0 && categories != NULL) {
        inst->categories = (char **)calloc(nCategories, sizeof(char *));
        if (inst->categories == NULL) return fmi3Error;
        for (i = 0; i < nCategories; i++) inst->categories[i] = copy_string(categories[i]);
        inst->n_categories = nCategories;
    }
    return fmi3OK;
}

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                              fmi3Float64 startTime, fmi3Boolean stopTimeDefined,
                                              fmi3Float64 stopTime) {
    char setup[128];
    fmi3String text = setup;
    fmi3ValueReference vr = SETUP_REFERENCE;
    fmi3Status status;
    CHECK(c);
    if (stopTimeDefined) snprintf(setup, sizeof setup, "%a %a", startTime, stopTime);
    else snprintf(setup, sizeof setup, "%a nan", startTime);
    status = fmu.SetString(INNER(c), &vr, 1, &text, 1); /* pythonfmu3 would drop the start time: see the top */
    if (status > fmi3Warning) return status;
    return fmu.EnterInitializationMode(INNER(c), toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
}

EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    CHECK(c);
    return fmu.ExitInitializationMode(INNER(c));
}

EXPORT fmi3Status fmi3Terminate(fmi3Instance c) {
    CHECK(c);
    return fmu.Terminate(INNER(c));
}

EXPORT fmi3Status fmi3Reset(fmi3Instance c) {
    CHECK(c);
    return fmu.Reset(INNER(c));
}

/* the step loop's calls: one load and a tail call into pythonfmu3 */
EXPORT fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                                 size_t nValues) {
    CHECK(c);
    return fmu.GetFloat64(INNER(c), vr, nvr, values, nValues);
}

EXPORT fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                 const fmi3Float64 values[], size_t nValues) {
    CHECK(c);
    return fmu.SetFloat64(INNER(c), vr, nvr, values, nValues);
}

EXPORT fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                             fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                             fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                             fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    CHECK(c);
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL ||
        lastSuccessfulTime == NULL) {
        LOG_ERROR(INST(c), "fmi3DoStep: an output argument is NULL");
        return fmi3Error;
    }
    *eventHandlingNeeded = fmi3False; /* pythonfmu3 writes neither */
    *earlyReturn = fmi3False;
    *terminateSimulation = fmi3False;
    return fmu.DoStep(INNER(c), currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint,
                      eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime);
}

EXPORT fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                               size_t nValues) {
    CHECK(c);
    return fmu.GetInt32(INNER(c), vr, nvr, values, nValues);
}

EXPORT fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                               size_t nValues) {
    CHECK(c);
    return fmu.SetInt32(INNER(c), vr, nvr, values, nValues);
}

EXPORT fmi3Status fmi3GetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int64 values[],
                               size_t nValues) {
    CHECK(c);
    return fmu.GetInt64(INNER(c), vr, nvr, values, nValues);
}

EXPORT fmi3Status fmi3SetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int64 values[],
                               size_t nValues) {
    CHECK(c);
    return fmu.SetInt64(INNER(c), vr, nvr, values, nValues);
}

EXPORT fmi3Status fmi3GetUInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 values[],
                                size_t nValues) {
    CHECK(c);
    return fmu.GetUInt64(INNER(c), vr, nvr, values, nValues);
}

EXPORT fmi3Status fmi3SetUInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 values[],
                                size_t nValues) {
    CHECK(c);
    return fmu.SetUInt64(INNER(c), vr, nvr, values, nValues);
}

EXPORT fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                                 size_t nValues) {
    CHECK(c);
    return fmu.GetBoolean(INNER(c), vr, nvr, values, nValues);
}

EXPORT fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                 const fmi3Boolean values[], size_t nValues) {
    CHECK(c);
    return fmu.SetBoolean(INNER(c), vr, nvr, values, nValues);
}

EXPORT fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                                size_t nValues) {
    CHECK(c);
    return fmu.GetString(INNER(c), vr, nvr, values, nValues);
}

EXPORT fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                                size_t nValues) {
    size_t i;
    CHECK(c);
    for (i = 0; i < nvr; i++)
        if (vr[i] == SETUP_REFERENCE) {
            LOG_ERROR(INST(c), "fmi3SetString: value reference %u is not a variable of this FMU", vr[i]);
            return fmi3Error;
        }
    return fmu.SetString(INNER(c), vr, nvr, values, nValues);
}

/* ---- what the FMU does not have: a logged error, never pythonfmu3's C++ exception ------------------------ */
static fmi3Status lacks(fmi3Instance c, const char *function, const char *what) {
    CHECK(c);
    LOG_ERROR(INST(c), "%s: this FMU %s", function, what);
    return fmi3Error;
}

#define NO_VARIABLES_OF(type)                                                                                   \
    EXPORT fmi3Status fmi3Get##type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3##type values[], \
                                    size_t nValues) {                                                           \
        (void)vr, (void)nvr, (void)values, (void)nValues;                                                       \
        return lacks(c, "fmi3Get" #type, "has no " #type " variables");                                        \
    }                                                                                                           \
    EXPORT fmi3Status fmi3Set##type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,                  \
                                    const fmi3##type values[], size_t nValues) {                                \
        (void)vr, (void)nvr, (void)values, (void)nValues;                                                       \
        return lacks(c, "fmi3Set" #type, "has no " #type " variables");                                        \
    }

NO_VARIABLES_OF(Float32)
NO_VARIABLES_OF(Int8)
NO_VARIABLES_OF(UInt8)
NO_VARIABLES_OF(Int16)
NO_VARIABLES_OF(UInt16)
NO_VARIABLES_OF(UInt32)

EXPORT fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                                fmi3Binary values[], size_t nValues) {
    (void)vr, (void)nvr, (void)valueSizes, (void)values, (void)nValues;
    return lacks(c, "fmi3GetBinary", "has no Binary variables");
}

EXPORT fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                                const fmi3Binary values[], size_t nValues) {
    (void)vr, (void)nvr, (void)valueSizes, (void)values, (void)nValues;
    return lacks(c, "fmi3SetBinary", "has no Binary variables");
}

EXPORT fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr, (void)nvr, (void)values;
    return lacks(c, "fmi3GetClock", "has no clocks");
}

EXPORT fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr, (void)nvr, (void)values;
    return lacks(c, "fmi3SetClock", "has no clocks");
}

EXPORT fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                                      size_t *nDependencies) {
    (void)valueReference, (void)nDependencies;
    return lacks(c, "fmi3GetNumberOfVariableDependencies", "declares its dependencies in modelDescription.xml only");
}

EXPORT fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                              size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                              size_t elementIndicesOfIndependents[],
                                              fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return lacks(c, "fmi3GetVariableDependencies", "declares its dependencies in modelDescription.xml only");
}

EXPORT fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                               const fmi3ValueReference knowns[], size_t nKnowns,
                                               const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                               size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return lacks(c, "fmi3GetDirectionalDerivative", "provides no directional derivatives");
}

EXPORT fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                           const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                           size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return lacks(c, "fmi3GetAdjointDerivative", "provides no adjoint derivatives");
}

EXPORT fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    return lacks(c, "fmi3EnterConfigurationMode", "has no structural parameters");
}

EXPORT fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    return lacks(c, "fmi3ExitConfigurationMode", "has no structural parameters");
}

EXPORT fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                         fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    return lacks(c, "fmi3GetIntervalDecimal", "has no clocks");
}

EXPORT fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                          fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                          fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    return lacks(c, "fmi3GetIntervalFraction", "has no clocks");
}

EXPORT fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                      fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return lacks(c, "fmi3GetShiftDecimal", "has no clocks");
}

EXPORT fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                       fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return lacks(c, "fmi3GetShiftFraction", "has no clocks");
}

EXPORT fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                         const fmi3Float64 intervals[]) {
    (void)vr, (void)nvr, (void)intervals;
    return lacks(c, "fmi3SetIntervalDecimal", "has no clocks");
}

EXPORT fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                          const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return lacks(c, "fmi3SetIntervalFraction", "has no clocks");
}

EXPORT fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                      const fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return lacks(c, "fmi3SetShiftDecimal", "has no clocks");
}

EXPORT fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                       const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return lacks(c, "fmi3SetShiftFraction", "has no clocks");
}

EXPORT fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    return lacks(c, "fmi3EvaluateDiscreteStates", "has no event mode");
}

EXPORT fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                           fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsChanged,
                                           fmi3Boolean *valuesChanged, fmi3Boolean *nextEventTimeDefined,
                                           fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate, (void)terminateSimulation, (void)nominalsChanged, (void)valuesChanged;
    (void)nextEventTimeDefined, (void)nextEventTime;
    return lacks(c, "fmi3UpdateDiscreteStates", "has no event mode");
}

EXPORT fmi3Status fmi3EnterEventMode(fmi3Instance c) { return lacks(c, "fmi3EnterEventMode", "has no event mode"); }

EXPORT fmi3Status fmi3EnterStepMode(fmi3Instance c) { return lacks(c, "fmi3EnterStepMode", "has no event mode"); }

EXPORT fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                           const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    return lacks(c, "fmi3GetOutputDerivatives", "provides no output derivatives (maxOutputDerivativeOrder=\"0\")");
}

EXPORT fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                             fmi3Float64 activationTime) {
    (void)clockReference, (void)activationTime;
    return lacks(c, "fmi3ActivateModelPartition", "supports co-simulation only");
}

/* model exchange: never instantiated, so never called with a valid instance */
#define CO_SIMULATION_ONLY(call) return lacks(c, call, "supports co-simulation only")

EXPORT fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { CO_SIMULATION_ONLY("fmi3EnterContinuousTimeMode"); }

EXPORT fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                              fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    CO_SIMULATION_ONLY("fmi3CompletedIntegratorStep");
}

EXPORT fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    (void)time;
    CO_SIMULATION_ONLY("fmi3SetTime");
}

EXPORT fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[],
                                          size_t nContinuousStates) {
    (void)continuousStates, (void)nContinuousStates;
    CO_SIMULATION_ONLY("fmi3SetContinuousStates");
}

EXPORT fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[],
                                                    size_t nContinuousStates) {
    (void)derivatives, (void)nContinuousStates;
    CO_SIMULATION_ONLY("fmi3GetContinuousStateDerivatives");
}

EXPORT fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators, (void)nEventIndicators;
    CO_SIMULATION_ONLY("fmi3GetEventIndicators");
}

EXPORT fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    (void)continuousStates, (void)nContinuousStates;
    CO_SIMULATION_ONLY("fmi3GetContinuousStates");
}

EXPORT fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[],
                                                    size_t nContinuousStates) {
    (void)nominals, (void)nContinuousStates;
    CO_SIMULATION_ONLY("fmi3GetNominalsOfContinuousStates");
}

EXPORT fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators) {
    (void)nEventIndicators;
    CO_SIMULATION_ONLY("fmi3GetNumberOfEventIndicators");
}

EXPORT fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates) {
    (void)nContinuousStates;
    CO_SIMULATION_ONLY("fmi3GetNumberOfContinuousStates");
}

/* ---- FMU state (as launcher.c's) ------------------------------------------------------------------- */
static fmi3Status worse(fmi3Status a, fmi3Status b) { return a > b ? a : b; }

static State *own_state(Instance *inst, fmi3FMUState state, const char *what) {
    State *s = (State *)state;
    if (s == NULL || s->magic != STATE_MAGIC) {
        LOG_ERROR(inst, "%s: not an FMU state made by fmi3GetFMUState or fmi3DeserializeFMUState of this FMU", what);
        return NULL;
    }
    if (strcmp(s->guid, inst->guid) != 0) {
        LOG_ERROR(inst, "%s: the state belongs to another FMU (instantiation token %s; this FMU's is %s): refused",
                  what, s->guid, inst->guid);
        return NULL;
    }
    return s;
}

static fmi3Status wrap_state(Instance *inst, fmi3FMUState inner, fmi3FMUState *state) {
    State *s = (State *)*state;
    if (s != NULL) {
        fmu.FreeFMUState(inst->inner, &s->inner);
    } else {
        s = (State *)calloc(1, sizeof *s);
        if (s == NULL || (s->guid = copy_string(inst->guid)) == NULL) {
            free(s);
            fmu.FreeFMUState(inst->inner, &inner);
            LOG_ERROR(inst, "out of memory for an FMU state");
            return fmi3Error;
        }
        s->magic = STATE_MAGIC;
    }
    s->inner = inner;
    *state = s;
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    Instance *inst = INST(c);
    fmi3FMUState inner = NULL;
    fmi3Status status;
    CHECK(c);
    if (state == NULL) return fmi3Error;
    if (*state != NULL && own_state(inst, *state, "fmi3GetFMUState") == NULL) return fmi3Error;
    inst->logged = fmi3OK;
    status = fmu.GetFMUState(inst->inner, &inner);
    if (status > fmi3Warning) return status;
    if (inst->logged >= fmi3Error) {
        fmu.FreeFMUState(inst->inner, &inner);
        return fmi3Error;
    }
    return worse(status, wrap_state(inst, inner, state));
}

EXPORT fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    Instance *inst = INST(c);
    State *s;
    fmi3Status status;
    CHECK(c);
    s = own_state(inst, state, "fmi3SetFMUState");
    if (s == NULL) return fmi3Error;
    inst->logged = fmi3OK;
    status = fmu.SetFMUState(inst->inner, s->inner);
    if (status < fmi3Error && inst->logged >= fmi3Error) status = fmi3Error; /* the block refused the state */
    return status;
}

EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    Instance *inst = INST(c);
    State *s;
    fmi3Status status;
    CHECK(c);
    if (state == NULL || *state == NULL) return fmi3OK;
    s = (State *)*state;
    if (s->magic != STATE_MAGIC) {
        LOG_ERROR(inst, "fmi3FreeFMUState: not an FMU state of this FMU");
        return fmi3Error;
    }
    status = fmu.FreeFMUState(inst->inner, &s->inner);
    s->magic = 0;
    free(s->guid);
    free(s);
    *state = NULL;
    return status;
}

static size_t header_size(const Instance *inst) { return strlen(STATE_HEADER) + strlen(inst->guid) + 1; }

EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
    Instance *inst = INST(c);
    State *s;
    size_t inner_size = 0;
    fmi3Status status;
    CHECK(c);
    s = own_state(inst, state, "fmi3SerializedFMUStateSize");
    if (s == NULL || size == NULL) return fmi3Error;
    status = fmu.SerializedFMUStateSize(inst->inner, s->inner, &inner_size);
    if (status > fmi3Warning) return status;
    *size = header_size(inst) + inner_size;
    return status;
}

/* "quadcosim-fmu-state 1 {token}\n" then pythonfmu3's bytes. */
EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte serializedState[], size_t size) {
    Instance *inst = INST(c);
    State *s;
    size_t head = 0, inner_size = 0;
    fmi3Status status;
    CHECK(c);
    s = own_state(inst, state, "fmi3SerializeFMUState");
    if (s == NULL || serializedState == NULL) return fmi3Error;
    status = fmu.SerializedFMUStateSize(inst->inner, s->inner, &inner_size); /* pythonfmu3 copies exactly this */
    if (status > fmi3Warning) return status;
    head = header_size(inst);
    if (size < head + inner_size) {
        LOG_ERROR(inst, "fmi3SerializeFMUState: %zu bytes given, the state needs %zu (fmi3SerializedFMUStateSize)",
                  size, head + inner_size);
        return fmi3Error;
    }
    memcpy(serializedState, STATE_HEADER, strlen(STATE_HEADER));
    memcpy(serializedState + strlen(STATE_HEADER), inst->guid, strlen(inst->guid));
    serializedState[head - 1] = '\n';
    return worse(status, fmu.SerializeFMUState(inst->inner, s->inner, serializedState + head, inner_size));
}

EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                          fmi3FMUState *state) {
    Instance *inst = INST(c);
    size_t prefix = strlen(STATE_HEADER), head;
    const char *bytes = (const char *)serializedState, *guid, *end;
    fmi3FMUState inner = NULL;
    fmi3Status status;
    CHECK(c);
    if (serializedState == NULL || state == NULL) return fmi3Error;
    if (*state != NULL && own_state(inst, *state, "fmi3DeserializeFMUState") == NULL) return fmi3Error;
    if (size < prefix || memcmp(bytes, STATE_HEADER, prefix) != 0 ||
        (end = memchr(bytes + prefix, '\n', size - prefix)) == NULL) {
        LOG_ERROR(inst, "fmi3DeserializeFMUState: the %zu bytes are not a serialized state of a quadcosim FMU "
                        "(they do not start with \"%s{instantiation token}\")", size, STATE_HEADER);
        return fmi3Error;
    }
    guid = bytes + prefix;
    if ((size_t)(end - guid) != strlen(inst->guid) || memcmp(guid, inst->guid, (size_t)(end - guid)) != 0) {
        LOG_ERROR(inst, "fmi3DeserializeFMUState: the state was saved by another FMU (instantiation token %.*s; "
                        "this FMU's is %s): refused", (int)(end - guid > 100 ? 100 : end - guid), guid, inst->guid);
        return fmi3Error;
    }
    head = (size_t)(end - bytes) + 1;
    inst->logged = fmi3OK;
    status = fmu.DeserializeFMUState(inst->inner, serializedState + head, size - head, &inner);
    if (status > fmi3Warning) return status;
    return worse(status, wrap_state(inst, inner, state));
}

/* ---- for Python masters ------------------------------------------------------------------------------ */
/* As in launcher.c: a marker (a Python master calls such a binary holding the GIL) and pythonfmu's hook. */
EXPORT const char quadcosimLauncher[] = "quadcosim FMU launcher 1 (pythonfmu3 0.3, FMI 3.0)";

EXPORT void finalizePythonInterpreter(void) {
    pthread_mutex_lock(&runtime_lock);
    if (runtime_ready && instantiating == 0) fmu.finalizePythonInterpreter();
    pthread_mutex_unlock(&runtime_lock);
}
