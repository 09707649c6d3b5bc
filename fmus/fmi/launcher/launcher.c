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
 * If that fails, the reason goes to the FMI logger and fmi2Instantiate returns NULL. Steps 1-3 are
 * python_runtime.h's, step 4 and what follows launcher_shared.c's: the layer this launcher shares with the FMI
 * 3.0 one (launcher3.c). Here are the FMI 2.0 functions, from the standard's fmi2Functions.h (shipped by fmpy),
 * and the lean path.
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
 * or Fatal). A NULL array of value references or values (with n > 0) is a logged fmi2Error.
 */
#define _GNU_SOURCE /* RTLD_DEFAULT */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h" /* the standard's FMI 2.0 headers (shipped by fmpy) */
#include "launcher_shared.h"

#define EXPORT FMI2_Export
#define STATE_MAGIC 0x71637374617465ULL /* "qcstate" */

/* ---- pythonfmu's FMI functions ------------------------------------------------------------------ */
static struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *GetRealOutputDerivatives;
    fmi2DoStepTYPE *DoStep;
    fmi2CancelStepTYPE *CancelStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
} fmu;

#define PYTHONFMU(name) {"fmi2" #name, (void **)&fmu.name}
static const RuntimeFunction PYTHONFMU_FUNCTIONS[] = {
    PYTHONFMU(Instantiate), PYTHONFMU(FreeInstance), PYTHONFMU(SetupExperiment), PYTHONFMU(EnterInitializationMode),
    PYTHONFMU(ExitInitializationMode), PYTHONFMU(Terminate), PYTHONFMU(Reset), PYTHONFMU(GetReal),
    PYTHONFMU(GetInteger), PYTHONFMU(GetBoolean), PYTHONFMU(GetString), PYTHONFMU(SetReal), PYTHONFMU(SetInteger),
    PYTHONFMU(SetBoolean), PYTHONFMU(SetString), PYTHONFMU(GetFMUstate), PYTHONFMU(SetFMUstate),
    PYTHONFMU(FreeFMUstate), PYTHONFMU(SerializedFMUstateSize), PYTHONFMU(SerializeFMUstate),
    PYTHONFMU(DeSerializeFMUstate), PYTHONFMU(GetDirectionalDerivative), PYTHONFMU(SetRealInputDerivatives),
    PYTHONFMU(GetRealOutputDerivatives), PYTHONFMU(DoStep), PYTHONFMU(CancelStep), PYTHONFMU(GetStatus),
    PYTHONFMU(GetRealStatus), PYTHONFMU(GetIntegerStatus), PYTHONFMU(GetBooleanStatus), PYTHONFMU(GetStringStatus),
};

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
    Common common; /* first: the shared layer's part (pythonfmu's instance, name, GUID, logging) */
    fmi2CallbackFunctions host; /* the host's callbacks, copied */
    fmi2CallbackFunctions proxy; /* what pythonfmu logs through (componentEnvironment = this instance) */
    Lean lean; /* the direct path of the step loop's calls into the block */
} Instance;

/* ---- logging ------------------------------------------------------------------------------------- */
/* The FMI logger's message is a printf format: the text goes as the format with each '%' doubled and no
 * arguments, which reads the same in a host that formats it (C) and in one that does not (fmpy). */
static void host_logger(Common *common, int status, const char *category, const char *text) {
    Instance *inst = (Instance *)common;
    char escaped[2 * MESSAGE_SIZE];
    size_t i, n = 0;
    for (i = 0; text[i] != '\0' && n + 2 < sizeof escaped; i++) {
        if (text[i] == '%') escaped[n++] = '%';
        escaped[n++] = text[i];
    }
    escaped[n] = '\0';
    inst->host.logger(inst->host.componentEnvironment, common->name, (fmi2Status)status, category, escaped);
}

/* pythonfmu calls its logger with the message as the format and no arguments: it is passed on as text. */
static void proxy_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category,
                         fmi2String message, ...) {
    (void)instance; /* the host's instance name, which the launcher passes on itself */
    from_runtime(&((Instance *)env)->common, (int)status, category, message);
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
    if (inst->common.inner != NULL && api.List_Size(list) == 1 && (self = api.List_GetItem(list, 0)) != NULL) {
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

/* The block's log messages, to the host as pythonfmu's would go (from_runtime). */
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
        from_runtime(&inst->common, (int)level, category_name ? category_name : "logAll",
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
    if (inst->common.logged < STATUS_ERROR) inst->common.logged = STATUS_ERROR;
    log_status(&inst->common, STATUS_ERROR, "%s: %s raised %s: %s", inst->common.name, call,
               kind ? kind : "an exception", what ? what : "");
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
            log_status(&inst->common, STATUS_ERROR, "%s: get_real returned %ld values for %zu value references",
                       inst->common.name, (long)api.List_Size(result), nvr);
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

/* ---- instances ----------------------------------------------------------------------------------------- */
static void free_instance_record(Instance *inst) {
    common_release(&inst->common);
    free(inst);
}

EXPORT const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

EXPORT const char *fmi2GetVersion(void) { return fmi2Version; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    char why[MESSAGE_SIZE];
    Instance *inst;
    PyObj *previous, *claim;
    if (functions == NULL || functions->logger == NULL) return NULL; /* FMI requires a logger */
    inst = (Instance *)calloc(1, sizeof *inst);
    if (inst == NULL) return NULL;
    inst->host = *functions;
    if (!common_init(&inst->common, instanceName, fmuGUID, loggingOn != fmi2False, host_logger)) {
        free(inst);
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        log_status(&inst->common, STATUS_ERROR,
                   "this FMU supports co-simulation only (fmi2Instantiate was asked for model exchange)");
        free_instance_record(inst);
        return NULL;
    }
    inst->proxy.logger = proxy_logger;
    inst->proxy.allocateMemory = functions->allocateMemory;
    inst->proxy.freeMemory = functions->freeMemory;
    inst->proxy.componentEnvironment = inst;
    if (!runtime_enter(&inst->common, fmuResourceLocation, PYTHONFMU_FUNCTIONS,
                       sizeof PYTHONFMU_FUNCTIONS / sizeof PYTHONFMU_FUNCTIONS[0], why, sizeof why)) {
        log_status(&inst->common, STATUS_ERROR, "%s", why);
        free_instance_record(inst);
        return NULL;
    }
    /* pythonfmu logs through the proxy with debug logging on; the proxy filters for the host */
    claim = lean_open_claim(&previous);
    inst->common.inner = fmu.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &inst->proxy, visible,
                                         fmi2True);
    lean_close_claim(inst, claim, previous);
    runtime_leave();
    if (inst->common.inner == NULL) { /* pythonfmu logged why */
        free_instance_record(inst);
        return NULL;
    }
    return inst;
}

#define INST(c) ((Instance *)(c))
#define COMMON(c) (&((Instance *)(c))->common)
#define INNER(c) (((Instance *)(c))->common.inner)
#define CHECK(c)                                                                                         \
    if ((c) == NULL) return fmi2Error
#define CHECK_ARRAYS(c, call, n, vr, values)                                                             \
    if (arrays_missing(COMMON(c), call, n, vr, values)) return fmi2Error

EXPORT void fmi2FreeInstance(fmi2Component c) {
    if (c == NULL) return;
    lean_release(INST(c));
    fmu.FreeInstance(INNER(c));
    free_instance_record(INST(c));
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[]) {
    CHECK(c);
    return (fmi2Status)set_debug_logging(COMMON(c), loggingOn != fmi2False, nCategories, categories);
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
    lean_close_claim(INST(c), claim, previous);
    INST(c)->lean.last_successful_time = 0.0;
    return status;
}

/* the step loop's calls: the lean path into the block, else pythonfmu's */
EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    CHECK(c);
    CHECK_ARRAYS(c, "fmi2GetReal", nvr, vr, value);
    if (lean_on(INST(c))) return lean_get_real(INST(c), vr, nvr, value);
    return fmu.GetReal(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    CHECK(c);
    CHECK_ARRAYS(c, "fmi2SetReal", nvr, vr, value);
    if (lean_on(INST(c))) return lean_set_real(INST(c), vr, nvr, value);
    return fmu.SetReal(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    CHECK(c);
    if (lean_on(INST(c))) return lean_do_step(INST(c), currentCommunicationPoint, communicationStepSize);
    return fmu.DoStep(INNER(c), currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint);
}

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    CHECK(c);
    CHECK_ARRAYS(c, "fmi2GetInteger", nvr, vr, value);
    return fmu.GetInteger(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    CHECK(c);
    CHECK_ARRAYS(c, "fmi2GetBoolean", nvr, vr, value);
    return fmu.GetBoolean(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    CHECK(c);
    CHECK_ARRAYS(c, "fmi2GetString", nvr, vr, value);
    return fmu.GetString(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 const fmi2Integer value[]) {
    CHECK(c);
    CHECK_ARRAYS(c, "fmi2SetInteger", nvr, vr, value);
    return fmu.SetInteger(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                 const fmi2Boolean value[]) {
    CHECK(c);
    CHECK_ARRAYS(c, "fmi2SetBoolean", nvr, vr, value);
    return fmu.SetBoolean(INNER(c), vr, nvr, value);
}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                const fmi2String value[]) {
    CHECK(c);
    CHECK_ARRAYS(c, "fmi2SetString", nvr, vr, value);
    return fmu.SetString(INNER(c), vr, nvr, value);
}

/* ---- FMU state: launcher_shared.c's, over pythonfmu's ------------------------------------------------------ */
static int get_state(void *inner, void **state) { return fmu.GetFMUstate(inner, state); }
static int set_state(void *inner, void *state) { return fmu.SetFMUstate(inner, state); }
static int free_state(void *inner, void **state) { return fmu.FreeFMUstate(inner, state); }
static int state_bytes(void *inner, void *state, size_t *size) { return fmu.SerializedFMUstateSize(inner, state, size); }

static int serialize_state(void *inner, void *state, unsigned char *bytes, size_t size) {
    return fmu.SerializeFMUstate(inner, state, (fmi2Byte *)bytes, size);
}

static int deserialize_state(void *inner, const unsigned char *bytes, size_t size, void **state) {
    return fmu.DeSerializeFMUstate(inner, (const fmi2Byte *)bytes, size, state);
}

static const StateCalls STATES = {
    STATE_MAGIC, "GUID", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate", get_state, set_state, free_state, state_bytes,
    serialize_state, deserialize_state,
};

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    CHECK(c);
    return (fmi2Status)state_get(COMMON(c), &STATES, state);
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    CHECK(c);
    return (fmi2Status)state_set(COMMON(c), &STATES, state);
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    CHECK(c);
    return (fmi2Status)state_free(COMMON(c), &STATES, state);
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    CHECK(c);
    return (fmi2Status)state_size(COMMON(c), &STATES, state, size);
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serializedState[], size_t size) {
    CHECK(c);
    return (fmi2Status)state_serialize(COMMON(c), &STATES, state, (unsigned char *)serializedState, size);
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                          fmi2FMUstate *state) {
    CHECK(c);
    return (fmi2Status)state_deserialize(COMMON(c), &STATES, (const unsigned char *)serializedState, size, state);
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
    if (lean_on(INST(c)) && s == fmi2LastSuccessfulTime && value != NULL) { /* its doSteps were lean */
        *value = INST(c)->lean.last_successful_time;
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
/* A marker of the launcher (a Python master calls the FMI functions of such a binary holding the GIL); pythonfmu's
 * own marker, finalizePythonInterpreter, is exported by launcher_shared.c. */
EXPORT const char quadcosimLauncher[] = "quadcosim FMU launcher 1 (pythonfmu 0.7)";
