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

/* the lean path's record of an instance (see "the lean path" below) */
#define LEAN_KEYS 4 /* value-reference lists remembered per call kind */
enum { LEAN_GET, LEAN_SET };

typedef struct {
    unsigned int *vr; /* a copy of the value references */
    size_t n;
    struct PyObj *tuple; /* the Python tuple of them */
} LeanKey;

typedef struct {
    struct PyObj *get_real, *set_real, *do_step, *log_queue; /* the block's; get_real NULL: pythonfmu's path */
    LeanKey keys[2][LEAN_KEYS]; /* per call kind (LEAN_GET, LEAN_SET) */
    unsigned next_key[2];
    double last_successful_time;
} Lean;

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
    Lean lean; /* the direct path of the step loop's calls into the block */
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

/* ---- the lean path of the step loop's calls -------------------------------------------------------
 * pythonfmu 0.7 spends most of an fmi2GetReal/SetReal/DoStep outside the block: per call it builds the
 * value references one Py_BuildValue("i") each, looks the method up by name and builds its arguments from a
 * format (PyObject_CallMethod), and makes four Python strings to look for log messages (clearLogBuffer),
 * even when there are none. For these three calls the launcher calls the block's bound methods itself
 * (vectorcall), with the tuple of value references kept from the previous call with the same references,
 * and reads the log queue only when it is not empty. The block learns nothing new: the same methods get
 * the same values, and every other call goes through pythonfmu as before.
 * The launcher finds the block's Python object at fmi2Instantiate and fmi2Reset (pythonfmu makes a new one):
 * it puts a list into sys._quadcosim_claims under the calling thread's id, and the quadcosim Block appends
 * itself there when it is constructed (fmus/fmi/slave.py). Without exactly one claimant (not a quadcosim
 * block, an older build, a CPython without these functions), or with QUADCOSIM_LEAN_CALLS=0 in the
 * environment at instantiation, the instance keeps pythonfmu's path. */
typedef struct PyObj PyObj; /* a CPython object, opaque here */
typedef ptrdiff_t PySize;

static struct {
    int ready; /* 1: resolved, -1: not available */
    int (*GILState_Ensure)(void);
    void (*GILState_Release)(int);
    PyObj *(*Sys_GetObject)(const char *);
    int (*Sys_SetObject)(const char *, PyObj *);
    PyObj *(*Dict_New)(void);
    PyObj *(*Dict_GetItem)(PyObj *, PyObj *);
    int (*Dict_SetItem)(PyObj *, PyObj *, PyObj *);
    int (*Dict_DelItem)(PyObj *, PyObj *);
    unsigned long (*Thread_get_thread_ident)(void);
    PyObj *(*Long_FromUnsignedLong)(unsigned long);
    long (*Long_AsLong)(PyObj *);
    PyObj *(*List_New)(PySize);
    PySize (*List_Size)(PyObj *);
    PyObj *(*List_GetItem)(PyObj *, PySize);
    int (*List_SetSlice)(PyObj *, PySize, PySize, PyObj *);
    PyObj *(*Tuple_New)(PySize);
    int (*Tuple_SetItem)(PyObj *, PySize, PyObj *);
    PyObj *(*Float_FromDouble)(double);
    double (*Float_AsDouble)(PyObj *);
    PyObj *(*Object_GetAttrString)(PyObj *, const char *);
    PyObj *(*Object_Vectorcall)(PyObj *, PyObj *const *, size_t, PyObj *);
    PyObj *(*Object_Str)(PyObj *);
    int (*Object_IsTrue)(PyObj *);
    const char *(*Unicode_AsUTF8)(PyObj *);
    PyObj *(*Err_Occurred)(void);
    void (*Err_Fetch)(PyObj **, PyObj **, PyObj **);
    void (*Err_Clear)(void);
    void (*IncRef)(PyObj *);
    void (*DecRef)(PyObj *);
} api;

#define VECTORCALL_ARGUMENTS_OFFSET ((size_t)1 << (8 * sizeof(size_t) - 1))
#define LEAN_VARIABLE "QUADCOSIM_LEAN_CALLS" /* "0": every call through pythonfmu */

static int resolve_lean_api(void) {
    if (api.ready) return api.ready > 0;
#define PY(field, name) *(void **)(&api.field) = dlsym(RTLD_DEFAULT, name)
    PY(GILState_Ensure, "PyGILState_Ensure");
    PY(GILState_Release, "PyGILState_Release");
    PY(Sys_GetObject, "PySys_GetObject");
    PY(Sys_SetObject, "PySys_SetObject");
    PY(Dict_New, "PyDict_New");
    PY(Dict_GetItem, "PyDict_GetItem");
    PY(Dict_SetItem, "PyDict_SetItem");
    PY(Dict_DelItem, "PyDict_DelItem");
    PY(Thread_get_thread_ident, "PyThread_get_thread_ident");
    PY(Long_FromUnsignedLong, "PyLong_FromUnsignedLong");
    PY(Long_AsLong, "PyLong_AsLong");
    PY(List_New, "PyList_New");
    PY(List_Size, "PyList_Size");
    PY(List_GetItem, "PyList_GetItem");
    PY(List_SetSlice, "PyList_SetSlice");
    PY(Tuple_New, "PyTuple_New");
    PY(Tuple_SetItem, "PyTuple_SetItem");
    PY(Float_FromDouble, "PyFloat_FromDouble");
    PY(Float_AsDouble, "PyFloat_AsDouble");
    PY(Object_GetAttrString, "PyObject_GetAttrString");
    PY(Object_Vectorcall, "PyObject_Vectorcall");
    PY(Object_Str, "PyObject_Str");
    PY(Object_IsTrue, "PyObject_IsTrue");
    PY(Unicode_AsUTF8, "PyUnicode_AsUTF8");
    PY(Err_Occurred, "PyErr_Occurred");
    PY(Err_Fetch, "PyErr_Fetch");
    PY(Err_Clear, "PyErr_Clear");
    PY(IncRef, "Py_IncRef");
    PY(DecRef, "Py_DecRef");
#undef PY
    {
        void **f = (void **)&api.GILState_Ensure, **end = (void **)(&api.DecRef + 1);
        api.ready = 1;
        for (; f < end; f++)
            if (*f == NULL) api.ready = -1;
    }
    return api.ready > 0;
}

static int lean_on(const Instance *inst) { return inst->lean.get_real != NULL; }

static void lean_drop(Lean *lean) { /* with the GIL */
    size_t i, kind;
    PyObj **refs[] = {&lean->get_real, &lean->set_real, &lean->do_step, &lean->log_queue};
    for (i = 0; i < sizeof refs / sizeof refs[0]; i++) {
        if (*refs[i] != NULL) api.DecRef(*refs[i]);
        *refs[i] = NULL;
    }
    for (kind = 0; kind < 2; kind++)
        for (i = 0; i < LEAN_KEYS; i++) {
            LeanKey *k = &lean->keys[kind][i];
            if (k->tuple != NULL) api.DecRef(k->tuple);
            free(k->vr);
            memset(k, 0, sizeof *k);
        }
}

/* Back to pythonfmu's path (fmi2FreeInstance, or an fmi2Reset without a claimant): the block is let go. */
static void lean_release(Instance *inst) {
    int gil;
    if (!lean_on(inst)) return;
    gil = api.GILState_Ensure();
    lean_drop(&inst->lean);
    api.GILState_Release(gil);
}

/* Before pythonfmu constructs the block (fmi2Instantiate, fmi2Reset): a list the block appends itself to. */
static PyObj *lean_open_claim(PyObj **previous) {
    PyObj *claims, *key, *list = NULL;
    int gil;
    const char *choice = getenv(LEAN_VARIABLE);
    *previous = NULL;
    if (choice != NULL && strcmp(choice, "0") == 0) return NULL; /* pythonfmu's path, e.g. to compare */
    if (!resolve_lean_api()) return NULL;
    gil = api.GILState_Ensure();
    claims = api.Sys_GetObject("_quadcosim_claims");
    if (claims == NULL) {
        claims = api.Dict_New();
        if (claims != NULL && api.Sys_SetObject("_quadcosim_claims", claims) != 0) api.Err_Clear();
        if (claims != NULL) api.DecRef(claims); /* sys holds it */
        claims = api.Sys_GetObject("_quadcosim_claims");
    }
    key = api.Long_FromUnsignedLong(api.Thread_get_thread_ident());
    if (claims != NULL && key != NULL && (list = api.List_New(0)) != NULL) {
        *previous = api.Dict_GetItem(claims, key); /* an instantiation further up this thread's stack */
        if (*previous != NULL) api.IncRef(*previous);
        if (api.Dict_SetItem(claims, key, list) != 0) {
            api.Err_Clear();
            api.DecRef(list);
            list = NULL;
        }
    }
    if (key != NULL) api.DecRef(key);
    if (api.Err_Occurred() != NULL) api.Err_Clear();
    api.GILState_Release(gil);
    return list;
}

/* After pythonfmu constructed it: take the one block that claimed the list, or keep pythonfmu's path. */
static void lean_close_claim(Instance *inst, PyObj *list, PyObj *previous) {
    PyObj *claims, *key, *self;
    int gil;
    if (list == NULL) { /* pythonfmu's path from now on: a block made before (fmi2Reset) is not called again */
        lean_release(inst);
        return;
    }
    gil = api.GILState_Ensure();
    claims = api.Sys_GetObject("_quadcosim_claims");
    key = api.Long_FromUnsignedLong(api.Thread_get_thread_ident());
    if (claims != NULL && key != NULL) {
        if (previous != NULL) api.Dict_SetItem(claims, key, previous);
        else api.Dict_DelItem(claims, key);
    }
    if (key != NULL) api.DecRef(key);
    if (previous != NULL) api.DecRef(previous);
    lean_drop(&inst->lean);
    if (inst->inner != NULL && api.List_Size(list) == 1 && (self = api.List_GetItem(list, 0)) != NULL) {
        Lean *lean = &inst->lean;
        PyObj *getter = api.Object_GetAttrString(self, "_get_log_queue");
        PyObj *argv[1] = {NULL};
        lean->get_real = api.Object_GetAttrString(self, "get_real");
        lean->set_real = api.Object_GetAttrString(self, "set_real");
        lean->do_step = api.Object_GetAttrString(self, "do_step");
        lean->log_queue = getter ? api.Object_Vectorcall(getter, argv, 0, NULL) : NULL;
        if (getter != NULL) api.DecRef(getter);
        if (!(lean->get_real && lean->set_real && lean->do_step && lean->log_queue &&
              api.List_Size(lean->log_queue) >= 0))
            lean_drop(lean); /* all of them, or pythonfmu's path */
    }
    if (api.Err_Occurred() != NULL) api.Err_Clear();
    api.DecRef(list);
    api.GILState_Release(gil);
}

/* The block's log messages, to the host as pythonfmu would pass them (through proxy_logger). */
static void lean_flush_log(Instance *inst) {
    PyObj *queue = inst->lean.log_queue;
    PySize i, n = api.List_Size(queue);
    for (i = 0; i < n; i++) {
        PyObj *m = api.List_GetItem(queue, i);
        PyObj *status = api.Object_GetAttrString(m, "status"), *category = api.Object_GetAttrString(m, "category");
        PyObj *msg = api.Object_GetAttrString(m, "msg"), *text = msg ? api.Object_Str(msg) : NULL;
        PyObj *category_text = category ? api.Object_Str(category) : NULL;
        long level = status ? api.Long_AsLong(status) : (long)fmi2Error;
        const char *message = text ? api.Unicode_AsUTF8(text) : NULL;
        const char *category_name = category_text ? api.Unicode_AsUTF8(category_text) : NULL;
        if (api.Err_Occurred() != NULL) api.Err_Clear();
        if (level < fmi2OK || level > fmi2Pending) level = fmi2Error;
        proxy_logger(inst, inst->name, (fmi2Status)level, category_name ? category_name : "logAll",
                     message ? message : "(a log message that is not text)");
        PyObj *refs[] = {status, category, msg, text, category_text};
        for (size_t k = 0; k < sizeof refs / sizeof refs[0]; k++)
            if (refs[k] != NULL) api.DecRef(refs[k]);
    }
    if (n > 0 && api.List_SetSlice(queue, 0, n, NULL) != 0) api.Err_Clear();
}

/* An exception out of a block method: logged as an error (pythonfmu would make it fmi2Fatal, and keep the
 * GIL state it took, which is why it must not happen there). */
static fmi2Status lean_failed(Instance *inst, const char *call) {
    PyObj *type = NULL, *value = NULL, *trace = NULL, *text = NULL, *name = NULL;
    const char *what = NULL, *kind = NULL;
    api.Err_Fetch(&type, &value, &trace);
    if (value != NULL) text = api.Object_Str(value);
    if (type != NULL) name = api.Object_GetAttrString(type, "__name__");
    if (text != NULL) what = api.Unicode_AsUTF8(text);
    if (name != NULL) kind = api.Unicode_AsUTF8(name);
    if (api.Err_Occurred() != NULL) api.Err_Clear();
    if (inst->logged < fmi2Error) inst->logged = fmi2Error;
    {
        char message[MESSAGE_SIZE];
        snprintf(message, sizeof message, "%s: %s raised %s: %s", inst->name, call, kind ? kind : "an exception",
                 what ? what : "");
        host_log(&inst->host, inst->name, fmi2Error, "logStatusError", "%s", message);
    }
    PyObj *refs[] = {type, value, trace, text, name};
    for (size_t k = 0; k < sizeof refs / sizeof refs[0]; k++)
        if (refs[k] != NULL) api.DecRef(refs[k]);
    return fmi2Error;
}

/* The tuple of value references vr[0..n): the one made for the same list before, or a new one kept in one of
 * the LEAN_KEYS slots of the call kind. Borrowed; NULL with a Python error set. */
static PyObj *lean_keys(Lean *lean, int kind, const fmi2ValueReference vr[], size_t n) {
    size_t i, bytes = n * sizeof vr[0];
    LeanKey *slots = lean->keys[kind], *k;
    PyObj *tuple;
    fmi2ValueReference *copy;
    for (i = 0; i < LEAN_KEYS; i++)
        if (slots[i].tuple != NULL && slots[i].n == n && memcmp(slots[i].vr, vr, bytes) == 0) return slots[i].tuple;
    tuple = api.Tuple_New((PySize)n);
    if (tuple == NULL) return NULL;
    for (i = 0; i < n; i++) {
        PyObj *ref = api.Long_FromUnsignedLong(vr[i]);
        if (ref == NULL || api.Tuple_SetItem(tuple, (PySize)i, ref) != 0) {
            api.DecRef(tuple);
            return NULL;
        }
    }
    copy = (fmi2ValueReference *)malloc(bytes ? bytes : 1);
    if (copy == NULL) {
        api.DecRef(tuple);
        return NULL;
    }
    memcpy(copy, vr, bytes);
    k = &slots[lean->next_key[kind]++ % LEAN_KEYS];
    if (k->tuple != NULL) api.DecRef(k->tuple);
    free(k->vr);
    k->tuple = tuple;
    k->vr = copy;
    k->n = n;
    return tuple;
}

static fmi2Status lean_get_real(Instance *inst, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Lean *lean = &inst->lean;
    fmi2Status status = fmi2OK;
    int gil = api.GILState_Ensure();
    PyObj *keys = lean_keys(lean, LEAN_GET, vr, nvr), *argv[2] = {NULL, keys}, *result;
    result = keys ? api.Object_Vectorcall(lean->get_real, argv + 1, 1 | VECTORCALL_ARGUMENTS_OFFSET, NULL) : NULL;
    if (result == NULL) {
        status = lean_failed(inst, "get_real");
    } else {
        size_t i;
        if (api.List_Size(result) != (PySize)nvr) {
            if (api.Err_Occurred() != NULL) api.Err_Clear();
            log_error(inst, "%s: get_real returned %ld values for %zu value references", inst->name,
                      (long)api.List_Size(result), nvr);
            status = fmi2Error;
        } else {
            for (i = 0; i < nvr; i++) value[i] = api.Float_AsDouble(api.List_GetItem(result, (PySize)i));
            if (api.Err_Occurred() != NULL) status = lean_failed(inst, "get_real");
        }
        api.DecRef(result);
    }
    if (api.List_Size(lean->log_queue) > 0) lean_flush_log(inst);
    api.GILState_Release(gil);
    return status;
}

static fmi2Status lean_set_real(Instance *inst, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Lean *lean = &inst->lean;
    fmi2Status status = fmi2OK;
    int gil = api.GILState_Ensure();
    PyObj *keys = lean_keys(lean, LEAN_SET, vr, nvr), *values = api.Tuple_New((PySize)nvr), *result = NULL;
    size_t i;
    for (i = 0; values != NULL && i < nvr; i++) {
        PyObj *v = api.Float_FromDouble(value[i]);
        if (v == NULL || api.Tuple_SetItem(values, (PySize)i, v) != 0) {
            api.DecRef(values);
            values = NULL;
        }
    }
    if (keys != NULL && values != NULL) {
        PyObj *argv[3] = {NULL, keys, values};
        result = api.Object_Vectorcall(lean->set_real, argv + 1, 2 | VECTORCALL_ARGUMENTS_OFFSET, NULL);
    }
    if (values != NULL) api.DecRef(values);
    if (result == NULL) status = lean_failed(inst, "set_real");
    else api.DecRef(result);
    if (api.List_Size(lean->log_queue) > 0) lean_flush_log(inst);
    api.GILState_Release(gil);
    return status;
}

static fmi2Status lean_do_step(Instance *inst, fmi2Real t, fmi2Real h) {
    Lean *lean = &inst->lean;
    fmi2Status status;
    int gil = api.GILState_Ensure();
    PyObj *start = api.Float_FromDouble(t), *step = api.Float_FromDouble(h), *result = NULL;
    if (start != NULL && step != NULL) {
        PyObj *argv[3] = {NULL, start, step};
        result = api.Object_Vectorcall(lean->do_step, argv + 1, 2 | VECTORCALL_ARGUMENTS_OFFSET, NULL);
    }
    if (start != NULL) api.DecRef(start);
    if (step != NULL) api.DecRef(step);
    if (result == NULL) {
        status = lean_failed(inst, "do_step");
        lean->last_successful_time = t;
    } else {
        int ok = api.Object_IsTrue(result);
        api.DecRef(result);
        if (ok < 0) api.Err_Clear();
        status = ok > 0 ? fmi2OK : fmi2Discard; /* as cppfmu's fmi2DoStep */
        lean->last_successful_time = ok > 0 ? t + h : t;
    }
    if (api.List_Size(lean->log_queue) > 0) lean_flush_log(inst);
    api.GILState_Release(gil);
    return status;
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
        PyObj *previous, *claim = lean_open_claim(&previous);
        inst->inner = fmu.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &inst->proxy, visible,
                                      fmi2True);
        lean_close_claim(inst, claim, previous);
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
    lean_release(inst);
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

EXPORT fmi2Status fmi2Reset(fmi2Component c) { /* pythonfmu makes a new Python object of the block */
    PyObj *previous, *claim;
    fmi2Status status;
    CHECK(c);
    claim = lean_open_claim(&previous);
    status = fmu.Reset(INNER(c));
    lean_close_claim((Instance *)c, claim, previous);
    ((Instance *)c)->lean.last_successful_time = 0.0;
    return status;
}

/* the step loop's calls: the lean path into the block, else pythonfmu's */
EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    CHECK(c);
    if (lean_on((Instance *)c) && (vr != NULL || nvr == 0) && (value != NULL || nvr == 0))
        return lean_get_real((Instance *)c, vr, nvr, value);
    return fmu.GetReal(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    CHECK(c);
    if (lean_on((Instance *)c) && (vr != NULL || nvr == 0) && (value != NULL || nvr == 0))
        return lean_set_real((Instance *)c, vr, nvr, value);
    return fmu.SetReal(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    CHECK(c);
    if (lean_on((Instance *)c))
        return lean_do_step((Instance *)c, currentCommunicationPoint, communicationStepSize);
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
    if (lean_on((Instance *)c) && s == fmi2LastSuccessfulTime && value != NULL) { /* its doSteps were lean */
        *value = ((Instance *)c)->lean.last_successful_time;
        return fmi2OK;
    }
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
