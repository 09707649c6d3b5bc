/* The linux64 binary of every quadcosim FMU: brings up the Python runtime, then forwards FMI 2.0 to pythonfmu.
 *
 * pythonfmu 0.7's library (shipped beside this one as binaries/linux64/libpythonfmu-export.so) leaves the
 * CPython API undefined and does not link libpython: loaded into a process without Python it fails with
 * "undefined symbol: _Py_NoneStruct". This launcher is the FMU's <modelIdentifier>.so. At the first
 * fmi2Instantiate it
 *
 *   1. uses the process's Python if its symbols are already global (a Python host: fmpy, libcosimpy, our
 *      master), so that there is never a second libpython in a process;
 *   2. otherwise loads libpython with RTLD_GLOBAL: $QUADCOSIM_LIBPYTHON if set, else the library recorded
 *      at build time in resources/python_runtime.txt, else its soname through the system's search path;
 *   3. initialises the interpreter if no one has (Py_InitializeEx(0): no signal handlers in the host),
 *      with the recorded Python home, and releases the GIL so any host thread can call in;
 *   4. loads pythonfmu's library (its Py* symbols now resolve) and takes its FMI functions.
 * If that fails, the reason goes to the FMI logger and fmi2Instantiate returns NULL.
 *
 * The exit-time fault of pythonfmu 0.7: its library keeps a global std::shared_ptr<PyState> (made by
 * fmi2Instantiate) and resets it in a library destructor, which runs after the exit handlers destroyed
 * the shared_ptr (the library is never unloaded: its C++ symbols are STB_GNU_UNIQUE), so the reset
 * touches freed memory. The PyState only initialises and finalises Python when Python was not running;
 * here Python always runs before pythonfmu's fmi2Instantiate (step 3), so its PyState does nothing and
 * no instance holds it. The launcher therefore resets it (pythonfmu's finalizePythonInterpreter) right
 * after every fmi2Instantiate (after the last of concurrent ones): nothing is left for the exit-time
 * destructors, whatever the host does.
 * The interpreter the launcher started is never finalised: other FMUs in the process may still use it,
 * and the process's exit reclaims it.
 *
 * FMU states: the launcher wraps pythonfmu's state with the instance's GUID (the one the host passed to
 * fmi2Instantiate, from modelDescription.xml) and writes it in front of the serialized bytes; a state of
 * another FMU is refused with a logged error. pythonfmu's messages reach the host through a logger of
 * the launcher: warnings and errors always, other messages when debug logging is on; an error the block
 * logs while setting a state makes fmi2SetFMUstate return fmi2Error (pythonfmu itself only returns OK
 * or Fatal).
 */
#include "python_runtime.h" /* bringing Python up: shared with the FMI 3.0 launcher (launcher3.c) */

#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>

/* ---- FMI 2.0 types (as fmi2TypesPlatform.h and fmi2FunctionTypes.h define them) ------------------ */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
#define fmi2True 1
#define fmi2False 0
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))

/* ---- pythonfmu's FMI functions ------------------------------------------------------------------ */
typedef struct {
    fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                 fmi2Boolean, fmi2Boolean);
    void (*FreeInstance)(fmi2Component);
    fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
    fmi2Status (*EnterInitializationMode)(fmi2Component);
    fmi2Status (*ExitInitializationMode)(fmi2Component);
    fmi2Status (*Terminate)(fmi2Component);
    fmi2Status (*Reset)(fmi2Component);
    fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
    fmi2Status (*GetInteger)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]);
    fmi2Status (*GetBoolean)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Boolean[]);
    fmi2Status (*GetString)(fmi2Component, const fmi2ValueReference[], size_t, fmi2String[]);
    fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
    fmi2Status (*SetInteger)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[]);
    fmi2Status (*SetBoolean)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Boolean[]);
    fmi2Status (*SetString)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2String[]);
    fmi2Status (*GetFMUstate)(fmi2Component, fmi2FMUstate *);
    fmi2Status (*SetFMUstate)(fmi2Component, fmi2FMUstate);
    fmi2Status (*FreeFMUstate)(fmi2Component, fmi2FMUstate *);
    fmi2Status (*SerializedFMUstateSize)(fmi2Component, fmi2FMUstate, size_t *);
    fmi2Status (*SerializeFMUstate)(fmi2Component, fmi2FMUstate, fmi2Byte[], size_t);
    fmi2Status (*DeSerializeFMUstate)(fmi2Component, const fmi2Byte[], size_t, fmi2FMUstate *);
    fmi2Status (*GetDirectionalDerivative)(fmi2Component, const fmi2ValueReference[], size_t,
                                           const fmi2ValueReference[], size_t, const fmi2Real[], fmi2Real[]);
    fmi2Status (*SetRealInputDerivatives)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[],
                                          const fmi2Real[]);
    fmi2Status (*GetRealOutputDerivatives)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[],
                                           fmi2Real[]);
    fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
    fmi2Status (*CancelStep)(fmi2Component);
    fmi2Status (*GetStatus)(fmi2Component, const fmi2StatusKind, fmi2Status *);
    fmi2Status (*GetRealStatus)(fmi2Component, const fmi2StatusKind, fmi2Real *);
    fmi2Status (*GetIntegerStatus)(fmi2Component, const fmi2StatusKind, fmi2Integer *);
    fmi2Status (*GetBooleanStatus)(fmi2Component, const fmi2StatusKind, fmi2Boolean *);
    fmi2Status (*GetStringStatus)(fmi2Component, const fmi2StatusKind, fmi2String *);
    void (*finalizePythonInterpreter)(void);
} PythonFmu;

#define STATE_MAGIC 0x71637374617465ULL /* "qcstate" */
#define STATE_HEADER "quadcosim-fmu-state 1 "

/* runtime_lock guards bringing the runtime up and `instantiating`; it is never held while pythonfmu runs
 * Python (a caller holding the GIL may wait for it without deadlocking an instantiation on another thread). */
static pthread_mutex_t runtime_lock = PTHREAD_MUTEX_INITIALIZER;
static int runtime_ready;
static int instantiating; /* pythonfmu fmi2Instantiate calls in progress: its PyState may not be reset then */
static PythonFmu fmu;

typedef struct {
    fmi2Component inner; /* pythonfmu's instance */
    fmi2CallbackFunctions host; /* the host's callbacks, copied */
    fmi2CallbackFunctions proxy; /* what pythonfmu logs through (componentEnvironment = this instance) */
    char *name;
    char *guid;
    int logging_on;
    size_t n_categories;
    char **categories;
    fmi2Status logged; /* worst status pythonfmu logged during the current call */
} Instance;

typedef struct {
    uint64_t magic;
    char *guid; /* of the FMU whose instance made it */
    fmi2FMUstate inner; /* pythonfmu's state */
} State;

/* ---- logging ------------------------------------------------------------------------------------- */
/* The FMI logger's message is a printf format: the text goes as the format with each '%' doubled and no
 * arguments, which reads the same in a host that formats it (C) and in one that does not (fmpy). */
static void host_log(const fmi2CallbackFunctions *cb, fmi2String instance, fmi2Status status, fmi2String category,
                     const char *format, ...) {
    char text[MESSAGE_SIZE], escaped[2 * MESSAGE_SIZE];
    size_t i, n = 0;
    va_list args;
    if (cb == NULL || cb->logger == NULL) return;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    for (i = 0; text[i] != '\0' && n + 2 < sizeof escaped; i++) {
        if (text[i] == '%') escaped[n++] = '%';
        escaped[n++] = text[i];
    }
    escaped[n] = '\0';
    cb->logger(cb->componentEnvironment, instance, status, category, escaped);
}

static void log_error(Instance *inst, const char *format, ...) {
    char text[MESSAGE_SIZE];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    host_log(&inst->host, inst->name, fmi2Error, "logStatusError", "%s", text);
}

static int category_enabled(const Instance *inst, fmi2String category) {
    size_t i;
    if (inst->n_categories == 0) return 1;
    for (i = 0; i < inst->n_categories; i++)
        if (category != NULL && strcmp(inst->categories[i], category) == 0) return 1;
    return 0;
}

/* pythonfmu calls its logger with the message as the format and no arguments: it is passed on as text. */
static void proxy_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                         fmi2String message, ...) {
    Instance *inst = (Instance *)env;
    if (status > inst->logged && status != fmi2Pending) inst->logged = status;
    if (status >= fmi2Warning || (inst->logging_on && category_enabled(inst, category)))
        host_log(&inst->host, instance, status, category, "%s", message ? message : "");
}

#define RESOLVE(name)                                                                                    \
    do {                                                                                                 \
        *(void **)(&fmu.name) = dlsym(lib, "fmi2" #name);                                                \
        if (fmu.name == NULL) {                                                                          \
            snprintf(why, why_size, "%s/%s has no fmi2" #name, dir, PYTHONFMU_FILE);                     \
            return 0;                                                                                    \
        }                                                                                                \
    } while (0)

static int load_pythonfmu(char *why, size_t why_size) {
    char dir[PATH_SIZE];
    void *lib = open_pythonfmu(dir, sizeof dir, why, why_size);
    if (lib == NULL) return 0;
    RESOLVE(Instantiate);
    RESOLVE(FreeInstance);
    RESOLVE(SetupExperiment);
    RESOLVE(EnterInitializationMode);
    RESOLVE(ExitInitializationMode);
    RESOLVE(Terminate);
    RESOLVE(Reset);
    RESOLVE(GetReal);
    RESOLVE(GetInteger);
    RESOLVE(GetBoolean);
    RESOLVE(GetString);
    RESOLVE(SetReal);
    RESOLVE(SetInteger);
    RESOLVE(SetBoolean);
    RESOLVE(SetString);
    RESOLVE(GetFMUstate);
    RESOLVE(SetFMUstate);
    RESOLVE(FreeFMUstate);
    RESOLVE(SerializedFMUstateSize);
    RESOLVE(SerializeFMUstate);
    RESOLVE(DeSerializeFMUstate);
    RESOLVE(GetDirectionalDerivative);
    RESOLVE(SetRealInputDerivatives);
    RESOLVE(GetRealOutputDerivatives);
    RESOLVE(DoStep);
    RESOLVE(CancelStep);
    RESOLVE(GetStatus);
    RESOLVE(GetRealStatus);
    RESOLVE(GetIntegerStatus);
    RESOLVE(GetBooleanStatus);
    RESOLVE(GetStringStatus);
    *(void **)(&fmu.finalizePythonInterpreter) = dlsym(lib, "finalizePythonInterpreter");
    if (fmu.finalizePythonInterpreter == NULL) {
        snprintf(why, why_size, "%s/%s has no finalizePythonInterpreter (not pythonfmu 0.7's library)", dir,
                 PYTHONFMU_FILE);
        return 0;
    }
    return 1;
}

typedef struct {
    const fmi2CallbackFunctions *cb;
    fmi2String instance;
} Warner;

static void warn_host(void *context, const char *text) {
    Warner *w = (Warner *)context;
    host_log(w->cb, w->instance, fmi2Warning, "logStatusWarning", "%s", text);
}

/* Steps 1-4 of the header comment; called with runtime_lock held. Returns 0 with the reason in `why`. */
static int bring_up_runtime(const fmi2CallbackFunctions *cb, fmi2String instance, fmi2String resource_uri,
                            char *why, size_t why_size) {
    char resources[PATH_SIZE];
    Warner warner = {cb, instance};
    if (runtime_ready) return 1;
    if (!resource_directory(resource_uri, resources, sizeof resources)) {
        snprintf(why, why_size, "the resource location %s is not a file URI of a directory",
                 resource_uri ? resource_uri : "(null)");
        return 0;
    }
    if (!bring_up_python(resources, warn_host, &warner, why, why_size)) return 0;
    if (!load_pythonfmu(why, why_size)) return 0;
    runtime_ready = 1;
    return 1;
}

/* ---- instances ----------------------------------------------------------------------------------------- */
static char *copy_string(const char *s) {
    char *c = strdup(s ? s : "");
    return c;
}

static void free_categories(Instance *inst) {
    size_t i;
    for (i = 0; i < inst->n_categories; i++) free(inst->categories[i]);
    free(inst->categories);
    inst->categories = NULL;
    inst->n_categories = 0;
}

static void free_instance_record(Instance *inst) {
    free_categories(inst);
    free(inst->name);
    free(inst->guid);
    free(inst);
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }

EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    char why[MESSAGE_SIZE];
    Instance *inst;
    int ready;
    if (functions == NULL || functions->logger == NULL) return NULL; /* FMI requires a logger */
    if (fmuType != fmi2CoSimulation) {
        host_log(functions, instanceName, fmi2Error, "logStatusError",
                 "this FMU supports co-simulation only (fmi2Instantiate was asked for model exchange)");
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof *inst);
    if (inst == NULL) return NULL;
    inst->host = *functions;
    inst->name = copy_string(instanceName);
    inst->guid = copy_string(fmuGUID);
    inst->logging_on = loggingOn != fmi2False;
    inst->proxy.logger = proxy_logger;
    inst->proxy.allocateMemory = functions->allocateMemory;
    inst->proxy.freeMemory = functions->freeMemory;
    inst->proxy.componentEnvironment = inst;

    pthread_mutex_lock(&runtime_lock);
    ready = bring_up_runtime(functions, inst->name, fmuResourceLocation, why, sizeof why);
    if (ready) instantiating++;
    pthread_mutex_unlock(&runtime_lock);
    if (ready) {
        /* pythonfmu logs through the proxy with debug logging on; the proxy filters for the host */
        inst->inner = fmu.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &inst->proxy, visible,
                                      fmi2True);
        pthread_mutex_lock(&runtime_lock);
        if (--instantiating == 0) fmu.finalizePythonInterpreter(); /* pythonfmu's idle PyState: see the top */
        pthread_mutex_unlock(&runtime_lock);
    }
    if (!ready) {
        host_log(functions, inst->name, fmi2Error, "logStatusError", "%s", why);
        free_instance_record(inst);
        return NULL;
    }
    if (inst->inner == NULL) { /* pythonfmu logged why */
        free_instance_record(inst);
        return NULL;
    }
    return inst;
}

#define INNER(c) (((Instance *)(c))->inner)
#define CHECK(c)                                                                                         \
    if ((c) == NULL) return fmi2Error

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst == NULL) return;
    fmu.FreeInstance(inst->inner);
    free_instance_record(inst);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[]) {
    Instance *inst = (Instance *)c;
    size_t i;
    CHECK(c);
    free_categories(inst);
    inst->logging_on = loggingOn != fmi2False;
    if (nCategories > 0 && categories != NULL) {
        inst->categories = (char **)calloc(nCategories, sizeof(char *));
        if (inst->categories == NULL) return fmi2Error;
        for (i = 0; i < nCategories; i++) inst->categories[i] = copy_string(categories[i]);
        inst->n_categories = nCategories;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                      fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    CHECK(c);
    return fmu.SetupExperiment(INNER(c), toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK(c);
    return fmu.EnterInitializationMode(INNER(c));
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK(c);
    return fmu.ExitInitializationMode(INNER(c));
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK(c);
    return fmu.Terminate(INNER(c));
}

EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    CHECK(c);
    return fmu.Reset(INNER(c));
}

/* the step loop's calls: one load and a tail call into pythonfmu */
EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    CHECK(c);
    return fmu.GetReal(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    CHECK(c);
    return fmu.SetReal(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    CHECK(c);
    return fmu.DoStep(INNER(c), currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint);
}

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    CHECK(c);
    return fmu.GetInteger(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    CHECK(c);
    return fmu.GetBoolean(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    CHECK(c);
    return fmu.GetString(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 const fmi2Integer value[]) {
    CHECK(c);
    return fmu.SetInteger(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 const fmi2Boolean value[]) {
    CHECK(c);
    return fmu.SetBoolean(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                const fmi2String value[]) {
    CHECK(c);
    return fmu.SetString(INNER(c), vr, nvr, value);
}

/* ---- FMU state ------------------------------------------------------------------------------------- */
static fmi2Status worse(fmi2Status a, fmi2Status b) { return a > b ? a : b; }

/* A state of this FMU, or NULL after logging why not. */
static State *own_state(Instance *inst, fmi2FMUstate state, const char *what) {
    State *s = (State *)state;
    if (s == NULL || s->magic != STATE_MAGIC) {
        log_error(inst, "%s: not an FMU state made by fmi2GetFMUstate or fmi2DeSerializeFMUstate of this FMU", what);
        return NULL;
    }
    if (strcmp(s->guid, inst->guid) != 0) {
        log_error(inst, "%s: the state belongs to another FMU (GUID %s; this FMU's is %s): refused", what, s->guid,
                  inst->guid);
        return NULL;
    }
    return s;
}

/* Store pythonfmu's state `inner` in *state: a new wrapper, or the caller's own one (FMI lets a host pass
 * a previous state to be overwritten). */
static fmi2Status wrap_state(Instance *inst, fmi2FMUstate inner, fmi2FMUstate *state) {
    State *s = (State *)*state;
    if (s != NULL) {
        fmu.FreeFMUstate(inst->inner, &s->inner);
    } else {
        s = (State *)calloc(1, sizeof *s);
        if (s == NULL || (s->guid = copy_string(inst->guid)) == NULL) {
            free(s);
            fmu.FreeFMUstate(inst->inner, &inner);
            log_error(inst, "out of memory for an FMU state");
            return fmi2Error;
        }
        s->magic = STATE_MAGIC;
    }
    s->inner = inner;
    *state = s;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *inst = (Instance *)c;
    fmi2FMUstate inner = NULL;
    fmi2Status status;
    CHECK(c);
    if (state == NULL) return fmi2Error;
    if (*state != NULL && own_state(inst, *state, "fmi2GetFMUstate") == NULL) return fmi2Error;
    inst->logged = fmi2OK;
    status = fmu.GetFMUstate(inst->inner, &inner);
    if (status > fmi2Warning) return status;
    if (inst->logged >= fmi2Error) {
        fmu.FreeFMUstate(inst->inner, &inner);
        return fmi2Error;
    }
    return worse(status, wrap_state(inst, inner, state));
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    Instance *inst = (Instance *)c;
    State *s;
    fmi2Status status;
    CHECK(c);
    s = own_state(inst, state, "fmi2SetFMUstate");
    if (s == NULL) return fmi2Error;
    inst->logged = fmi2OK;
    status = fmu.SetFMUstate(inst->inner, s->inner);
    if (status < fmi2Error && inst->logged >= fmi2Error) status = fmi2Error; /* the block refused the state */
    return status;
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *inst = (Instance *)c;
    State *s;
    fmi2Status status;
    CHECK(c);
    if (state == NULL || *state == NULL) return fmi2OK;
    s = (State *)*state;
    if (s->magic != STATE_MAGIC) {
        log_error(inst, "fmi2FreeFMUstate: not an FMU state of this FMU");
        return fmi2Error;
    }
    status = fmu.FreeFMUstate(inst->inner, &s->inner);
    s->magic = 0;
    free(s->guid);
    free(s);
    *state = NULL;
    return status;
}

static size_t header_size(const Instance *inst) { return strlen(STATE_HEADER) + strlen(inst->guid) + 1; }

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    Instance *inst = (Instance *)c;
    State *s;
    size_t inner_size = 0;
    fmi2Status status;
    CHECK(c);
    s = own_state(inst, state, "fmi2SerializedFMUstateSize");
    if (s == NULL || size == NULL) return fmi2Error;
    status = fmu.SerializedFMUstateSize(inst->inner, s->inner, &inner_size);
    if (status > fmi2Warning) return status;
    *size = header_size(inst) + inner_size;
    return status;
}

/* "quadcosim-fmu-state 1 {GUID}\n" then pythonfmu's bytes. */
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serializedState[], size_t size) {
    Instance *inst = (Instance *)c;
    State *s;
    size_t head = 0, inner_size = 0;
    fmi2Status status;
    CHECK(c);
    s = own_state(inst, state, "fmi2SerializeFMUstate");
    if (s == NULL || serializedState == NULL) return fmi2Error;
    status = fmu.SerializedFMUstateSize(inst->inner, s->inner, &inner_size); /* pythonfmu copies exactly this */
    if (status > fmi2Warning) return status;
    head = header_size(inst);
    if (size < head + inner_size) {
        log_error(inst, "fmi2SerializeFMUstate: %zu bytes given, the state needs %zu (fmi2SerializedFMUstateSize)",
                  size, head + inner_size);
        return fmi2Error;
    }
    memcpy(serializedState, STATE_HEADER, strlen(STATE_HEADER));
    memcpy(serializedState + strlen(STATE_HEADER), inst->guid, strlen(inst->guid));
    serializedState[head - 1] = '\n';
    return worse(status, fmu.SerializeFMUstate(inst->inner, s->inner, serializedState + head, inner_size));
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                          fmi2FMUstate *state) {
    Instance *inst = (Instance *)c;
    size_t prefix = strlen(STATE_HEADER), head;
    const char *guid, *end;
    fmi2FMUstate inner = NULL;
    fmi2Status status;
    CHECK(c);
    if (serializedState == NULL || state == NULL) return fmi2Error;
    if (*state != NULL && own_state(inst, *state, "fmi2DeSerializeFMUstate") == NULL) return fmi2Error;
    if (size < prefix || memcmp(serializedState, STATE_HEADER, prefix) != 0 ||
        (end = memchr(serializedState + prefix, '\n', size - prefix)) == NULL) {
        log_error(inst, "fmi2DeSerializeFMUstate: the %zu bytes are not a serialized state of a quadcosim FMU "
                        "(they do not start with \"%s{GUID}\")", size, STATE_HEADER);
        return fmi2Error;
    }
    guid = serializedState + prefix;
    if ((size_t)(end - guid) != strlen(inst->guid) || memcmp(guid, inst->guid, (size_t)(end - guid)) != 0) {
        log_error(inst, "fmi2DeSerializeFMUstate: the state was saved by another FMU (GUID %.*s; this FMU's is %s): "
                        "refused", (int)(end - guid > 100 ? 100 : end - guid), guid, inst->guid);
        return fmi2Error;
    }
    head = (size_t)(end - serializedState) + 1;
    inst->logged = fmi2OK;
    status = fmu.DeSerializeFMUstate(inst->inner, serializedState + head, size - head, &inner);
    if (status > fmi2Warning) return status;
    return worse(status, wrap_state(inst, inner, state));
}

/* ---- the rest, forwarded ----------------------------------------------------------------------------- */
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                               size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                               const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    CHECK(c);
    return fmu.GetDirectionalDerivative(INNER(c), vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown);
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                              const fmi2Integer order[], const fmi2Real value[]) {
    CHECK(c);
    return fmu.SetRealInputDerivatives(INNER(c), vr, nvr, order, value);
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                               const fmi2Integer order[], fmi2Real value[]) {
    CHECK(c);
    return fmu.GetRealOutputDerivatives(INNER(c), vr, nvr, order, value);
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK(c);
    return fmu.CancelStep(INNER(c));
}

EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    CHECK(c);
    return fmu.GetStatus(INNER(c), s, value);
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    CHECK(c);
    return fmu.GetRealStatus(INNER(c), s, value);
}

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    CHECK(c);
    return fmu.GetIntegerStatus(INNER(c), s, value);
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK(c);
    return fmu.GetBooleanStatus(INNER(c), s, value);
}

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    CHECK(c);
    return fmu.GetStringStatus(INNER(c), s, value);
}

/* ---- for Python masters ------------------------------------------------------------------------------ */
/* A marker of the launcher (a Python master calls the FMI functions of such a binary holding the GIL), and
 * pythonfmu's own marker kept under its name: both are exported. finalizePythonInterpreter resets
 * pythonfmu's PyState as pythonfmu's does; the launcher already did after every instantiation. */
EXPORT const char quadcosimLauncher[] = "quadcosim FMU launcher 1 (pythonfmu 0.7)";

EXPORT void finalizePythonInterpreter(void) {
    pthread_mutex_lock(&runtime_lock);
    if (runtime_ready && instantiating == 0) fmu.finalizePythonInterpreter();
    pthread_mutex_unlock(&runtime_lock);
}
