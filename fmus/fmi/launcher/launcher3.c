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
 * Bringing Python up (python_runtime.h), the instance record, logging and FMU states (launcher_shared.c) are the
 * layer this launcher shares with launcher.c; here are the FMI 3.0 functions, from the standard's headers
 * (fmi3Functions.h, shipped by fmpy). What the launcher adds to pythonfmu3 for FMI 3.0:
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
 *     the categories fmi3SetDebugLogging named);
 *   - a NULL array of value references or values (with nvr > 0) is a logged fmi3Error.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h" /* the standard's FMI 3.0 headers (shipped by fmpy) */
#include "launcher_shared.h"

#define EXPORT FMI3_Export
#define STATE_MAGIC 0x71637374617433ULL /* "qcstat3" */
/* keep equal to fmus/fmi/fmi3.py: SETUP_REFERENCE */
#define SETUP_REFERENCE 0x7FFFFFF0u

/* ---- pythonfmu3's FMI functions ------------------------------------------------------------------ */
static struct {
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
} fmu;

#define PYTHONFMU3(name) {"fmi3" #name, (void **)&fmu.name}
static const RuntimeFunction PYTHONFMU3_FUNCTIONS[] = {
    PYTHONFMU3(InstantiateCoSimulation), PYTHONFMU3(FreeInstance), PYTHONFMU3(EnterInitializationMode),
    PYTHONFMU3(ExitInitializationMode), PYTHONFMU3(Terminate), PYTHONFMU3(Reset), PYTHONFMU3(GetFloat64),
    PYTHONFMU3(GetInt32), PYTHONFMU3(GetInt64), PYTHONFMU3(GetUInt64), PYTHONFMU3(GetBoolean), PYTHONFMU3(GetString),
    PYTHONFMU3(SetFloat64), PYTHONFMU3(SetInt32), PYTHONFMU3(SetInt64), PYTHONFMU3(SetUInt64), PYTHONFMU3(SetBoolean),
    PYTHONFMU3(SetString), PYTHONFMU3(GetFMUState), PYTHONFMU3(SetFMUState), PYTHONFMU3(FreeFMUState),
    PYTHONFMU3(SerializedFMUStateSize), PYTHONFMU3(SerializeFMUState), PYTHONFMU3(DeserializeFMUState),
    PYTHONFMU3(DoStep),
};

typedef struct {
    Common common; /* first: the shared layer's part (pythonfmu3's instance, name, token, logging) */
    fmi3InstanceEnvironment host_environment;
    fmi3LogMessageCallback host_log;
} Instance;

/* ---- logging ------------------------------------------------------------------------------------- */
static void host_logger(Common *common, int status, const char *category, const char *text) {
    Instance *inst = (Instance *)common;
    inst->host_log(inst->host_environment, (fmi3Status)status, category, text);
}

/* pythonfmu3 logs through this (its environment is our instance) */
static void proxy_log(fmi3InstanceEnvironment environment, fmi3Status status, fmi3String category,
                      fmi3String message) {
    from_runtime(&((Instance *)environment)->common, (int)status, category, message);
}

/* ---- instances ----------------------------------------------------------------------------------------- */
static void free_instance_record(Instance *inst) {
    common_release(&inst->common);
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
    const char *name = instanceName ? instanceName : "";
    (void)earlyReturnAllowed; /* it never returns early (mightReturnEarlyFromDoStep="false") */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate; /* providesIntermediateUpdate="false" */
    if (logMessage == NULL) return NULL; /* a logger is where the reasons go */
    inst = (Instance *)calloc(1, sizeof *inst);
    if (inst == NULL) return NULL;
    inst->host_environment = instanceEnvironment;
    inst->host_log = logMessage;
    if (!common_init(&inst->common, instanceName, instantiationToken, loggingOn, host_logger)) {
        free(inst);
        return NULL;
    }
    if (eventModeUsed) {
        log_status(&inst->common, STATUS_ERROR, "%s: this FMU has no event mode (hasEventMode=\"false\"): instantiate "
                   "it with eventModeUsed = false", name);
    } else if (nRequiredIntermediateVariables > 0) {
        log_status(&inst->common, STATUS_ERROR, "%s: this FMU provides no intermediate update "
                   "(providesIntermediateUpdate=\"false\")", name);
    } else if (!runtime_enter(&inst->common, resourcePath, PYTHONFMU3_FUNCTIONS,
                              sizeof PYTHONFMU3_FUNCTIONS / sizeof PYTHONFMU3_FUNCTIONS[0], why, sizeof why)) {
        log_status(&inst->common, STATUS_ERROR, "%s", why);
    } else {
        /* pythonfmu3 logs through the proxy with debug logging on; the proxy filters for the host */
        inst->common.inner = fmu.InstantiateCoSimulation(instanceName, instantiationToken, resourcePath, visible,
                                                         fmi3True, fmi3False, fmi3False, NULL, 0, inst, proxy_log,
                                                         NULL);
        runtime_leave();
        if (inst->common.inner != NULL) return inst;
        /* pythonfmu3 logged why */
    }
    free_instance_record(inst);
    return NULL;
}

/* Another interface type: refused with a message (there is no instance to log through). */
static void co_simulation_only(fmi3LogMessageCallback logMessage, fmi3InstanceEnvironment environment,
                               fmi3String instanceName, const char *call) {
    char text[MESSAGE_SIZE];
    if (logMessage == NULL) return;
    snprintf(text, sizeof text, "%s: this FMU supports co-simulation only (%s was called)",
             instanceName ? instanceName : "", call);
    logMessage(environment, fmi3Error, "logStatusError", text);
}

EXPORT fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                                 fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                                 fmi3InstanceEnvironment instanceEnvironment,
                                                 fmi3LogMessageCallback logMessage) {
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    co_simulation_only(logMessage, instanceEnvironment, instanceName, "fmi3InstantiateModelExchange");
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
    co_simulation_only(logMessage, instanceEnvironment, instanceName, "fmi3InstantiateScheduledExecution");
    return NULL;
}

#define INST(c) ((Instance *)(c))
#define COMMON(c) (&((Instance *)(c))->common)
#define INNER(c) (((Instance *)(c))->common.inner)
#define CHECK(c)                                                                                         \
    if ((c) == NULL) return fmi3Error
#define CHECK_ARRAYS(c, call, n, vr, values)                                                             \
    if (arrays_missing(COMMON(c), call, n, vr, values)) return fmi3Error

EXPORT void fmi3FreeInstance(fmi3Instance c) {
    if (c == NULL) return;
    fmu.FreeInstance(INNER(c));
    free_instance_record(INST(c));
}

EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                                      const fmi3String categories[]) {
    CHECK(c);
    return (fmi3Status)set_debug_logging(COMMON(c), loggingOn, nCategories, categories);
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

/* the step loop's calls: the arrays checked, then a tail call into pythonfmu3 */
EXPORT fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                                 size_t nValues) {
    CHECK(c);
    CHECK_ARRAYS(c, "fmi3GetFloat64", nvr, vr, values);
    return fmu.GetFloat64(INNER(c), vr, nvr, values, nValues);
}

EXPORT fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                 const fmi3Float64 values[], size_t nValues) {
    CHECK(c);
    CHECK_ARRAYS(c, "fmi3SetFloat64", nvr, vr, values);
    return fmu.SetFloat64(INNER(c), vr, nvr, values, nValues);
}

EXPORT fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                             fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                             fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                             fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    CHECK(c);
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL ||
        lastSuccessfulTime == NULL) {
        log_status(COMMON(c), STATUS_ERROR, "fmi3DoStep: an output argument is NULL");
        return fmi3Error;
    }
    *eventHandlingNeeded = fmi3False; /* pythonfmu3 writes neither */
    *earlyReturn = fmi3False;
    *terminateSimulation = fmi3False;
    return fmu.DoStep(INNER(c), currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint,
                      eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime);
}

/* the other types pythonfmu3 carries: Int32 (Integer), Int64 (Enumeration), UInt64, Boolean, String */
#define FORWARDED(type)                                                                                         \
    EXPORT fmi3Status fmi3Get##type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3##type values[], \
                                    size_t nValues) {                                                           \
        CHECK(c);                                                                                               \
        CHECK_ARRAYS(c, "fmi3Get" #type, nvr, vr, values);                                                      \
        return fmu.Get##type(INNER(c), vr, nvr, values, nValues);                                               \
    }                                                                                                           \
    EXPORT fmi3Status fmi3Set##type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,                  \
                                    const fmi3##type values[], size_t nValues) {                                \
        CHECK(c);                                                                                               \
        CHECK_ARRAYS(c, "fmi3Set" #type, nvr, vr, values);                                                      \
        return fmu.Set##type(INNER(c), vr, nvr, values, nValues);                                               \
    }

FORWARDED(Int32)
FORWARDED(Int64)
FORWARDED(UInt64)
FORWARDED(Boolean)

EXPORT fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                                size_t nValues) {
    CHECK(c);
    CHECK_ARRAYS(c, "fmi3GetString", nvr, vr, values);
    return fmu.GetString(INNER(c), vr, nvr, values, nValues);
}

EXPORT fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                                size_t nValues) {
    size_t i;
    CHECK(c);
    CHECK_ARRAYS(c, "fmi3SetString", nvr, vr, values);
    for (i = 0; i < nvr; i++)
        if (vr[i] == SETUP_REFERENCE) {
            log_status(COMMON(c), STATUS_ERROR, "fmi3SetString: value reference %u is not a variable of this FMU",
                       vr[i]);
            return fmi3Error;
        }
    return fmu.SetString(INNER(c), vr, nvr, values, nValues);
}

/* ---- what the FMU does not have: a logged error, never pythonfmu3's C++ exception ------------------------ */
static fmi3Status lacks(fmi3Instance c, const char *function, const char *what) {
    CHECK(c);
    log_status(COMMON(c), STATUS_ERROR, "%s: this FMU %s", function, what);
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

/* ---- FMU state: launcher_shared.c's, over pythonfmu3's ---------------------------------------------------- */
static int get_state(void *inner, void **state) { return fmu.GetFMUState(inner, state); }
static int set_state(void *inner, void *state) { return fmu.SetFMUState(inner, state); }
static int free_state(void *inner, void **state) { return fmu.FreeFMUState(inner, state); }
static int state_bytes(void *inner, void *state, size_t *size) { return fmu.SerializedFMUStateSize(inner, state, size); }

static int serialize_state(void *inner, void *state, unsigned char *bytes, size_t size) {
    return fmu.SerializeFMUState(inner, state, (fmi3Byte *)bytes, size);
}

static int deserialize_state(void *inner, const unsigned char *bytes, size_t size, void **state) {
    return fmu.DeserializeFMUState(inner, (const fmi3Byte *)bytes, size, state);
}

static const StateCalls STATES = {
    STATE_MAGIC, "instantiation token", "fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState",
    "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState", "fmi3DeserializeFMUState", get_state, set_state,
    free_state, state_bytes, serialize_state, deserialize_state,
};

EXPORT fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    CHECK(c);
    return (fmi3Status)state_get(COMMON(c), &STATES, state);
}

EXPORT fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    CHECK(c);
    return (fmi3Status)state_set(COMMON(c), &STATES, state);
}

EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    CHECK(c);
    return (fmi3Status)state_free(COMMON(c), &STATES, state);
}

EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
    CHECK(c);
    return (fmi3Status)state_size(COMMON(c), &STATES, state, size);
}

EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte serializedState[], size_t size) {
    CHECK(c);
    return (fmi3Status)state_serialize(COMMON(c), &STATES, state, serializedState, size);
}

EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                          fmi3FMUState *state) {
    CHECK(c);
    return (fmi3Status)state_deserialize(COMMON(c), &STATES, serializedState, size, state);
}

/* ---- for Python masters ------------------------------------------------------------------------------ */
/* As in launcher.c: a marker (a Python master calls such a binary holding the GIL); pythonfmu's hook is
 * launcher_shared.c's. */
EXPORT const char quadcosimLauncher[] = "quadcosim FMU launcher 1 (pythonfmu3 0.3, FMI 3.0)";
