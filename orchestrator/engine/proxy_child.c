/* The child of an isolated FMU instance: loads the FMU's real binary and runs the calls the proxy FMU binary
 * (proxy.c) forwards over the channel of proxy.h, one at a time, until fmi2FreeInstance/fmi3FreeInstance or
 * until the master is gone.
 *
 *   proxy_child PROTOCOL LIBRARY FMI_VERSION SPIN_US      (file descriptors 3 and 4: the memfd and the lifeline)
 *
 * What the FMU sees is what it would see in the master's process: the same calls with the same arguments, in
 * the same order, and its messages reach the host's logger before the call returns (raw, as the FMU passed
 * them). A crash, an abort() or an exit() ends only this process; the master reports it. The child ignores
 * Ctrl-C (the master stops the run and ends the child), and a thread of its own ends it when the master's
 * end of the lifeline pipe closes (the master died), even while the FMU is stuck in a call.
 *
 * A prefetch (Header.prefetch_n): the master's plan says that a getReal of these value references follows
 * this call (a doStep, or the setReal of the same stage), with nothing else between; the child runs it right
 * after a call that returned OK or Warning, and the master answers its getReal from it. The FMU gets the
 * same calls in the same order; the master saves one round trip per FMU and step.
 */
#include "proxy.h"

#include <dlfcn.h>
#include <pthread.h>
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#define PROXY_NAME(id, name, kind, size) name,
#define PROXY_KIND(id, name, kind, size) kind,
static const char *const names[N_FUNCTIONS] = {PROXY_FUNCTIONS(PROXY_NAME)};
static const int kinds[N_FUNCTIONS] = {PROXY_FUNCTIONS(PROXY_KIND)};

/* functions fmpy binds when it loads an FMU (FMU2Slave, FMU3Slave) that the proxy does not forward: an FMU
 * without one of them does not load in the master's process, so it does not start here either */
static const char *const also_bound2[] = {"fmi2GetTypesPlatform", "fmi2GetVersion", NULL};
static const char *const also_bound3[] = {
    "fmi3GetVersion", "fmi3InstantiateModelExchange", "fmi3InstantiateScheduledExecution", "fmi3GetClock",
    "fmi3SetClock", "fmi3GetNumberOfVariableDependencies", "fmi3GetVariableDependencies",
    "fmi3GetAdjointDerivative", "fmi3GetIntervalDecimal", "fmi3GetIntervalFraction", "fmi3GetShiftDecimal",
    "fmi3GetShiftFraction", "fmi3SetIntervalDecimal", "fmi3SetIntervalFraction", "fmi3SetShiftDecimal",
    "fmi3SetShiftFraction", "fmi3EnterContinuousTimeMode", "fmi3CompletedIntegratorStep", "fmi3SetTime",
    "fmi3SetContinuousStates", "fmi3GetContinuousStateDerivatives", "fmi3GetEventIndicators",
    "fmi3GetContinuousStates", "fmi3GetNominalsOfContinuousStates", "fmi3GetNumberOfEventIndicators",
    "fmi3GetNumberOfContinuousStates", "fmi3ActivateModelPartition", NULL};

static Header *h;
static size_t mapped;
static void *fn[N_FUNCTIONS];
static int fmi_version;
static double spin_s;
static uint32_t number; /* the request being served */
static char start_problem[TEXT_BYTES]; /* why the real binary cannot run (reported at instantiation) */
static pthread_mutex_t log_lock = PTHREAD_MUTEX_INITIALIZER;
static pthread_t main_thread;
static int in_call; /* guarded by log_lock: the main thread is inside a forwarded call */
static unsigned pauses; /* calls paused to have the log area delivered */

static void gone(void) { /* the master is gone: nothing to report to */
    fflush(NULL);
    _exit(0);
}

static char *payload(void) { return (char *)h + PAYLOAD_OFFSET; }

static void remap(void) {
    size_t size = (size_t)atomic_load(&h->size);
    if (size > mapped) {
        void *p = mremap(h, mapped, size, MREMAP_MAYMOVE);
        if (p == MAP_FAILED) gone();
        h = (Header *)p;
        mapped = size;
    }
}

/* The payload at least `bytes` long (the memfd grown if needed; the payload may move). NULL if it cannot be. */
static char *need(size_t bytes) {
    size_t size;
    void *p;
    remap();
    if (PAYLOAD_OFFSET + bytes <= mapped) return payload();
    for (size = mapped; size < PAYLOAD_OFFSET + bytes; size *= 2) {}
    if (ftruncate(CHILD_SHM_FD, (off_t)size) != 0) return NULL;
    p = mremap(h, mapped, size, MREMAP_MAYMOVE);
    if (p == MAP_FAILED) return NULL;
    h = (Header *)p;
    mapped = size;
    atomic_store(&h->size, (uint64_t)size);
    return payload();
}

static void wait_request(uint32_t which) {
    if (spin_until(&h->request, which, spin_s)) return;
    while (!sleep_until(&h->request, which, &h->child_asleep, -1.0)) {}
}

static void send_reply(uint32_t which) { publish(&h->reply, which, &h->master_asleep); }

/* ---- the FMU's messages ----------------------------------------------------------------------------- */
/* With the log area full during a call, the call pauses: the master delivers the messages and resumes it. */
static void pause_for_log(void) {
    pauses++;
    h->paused = 1;
    send_reply(number);
    wait_request(++number);
    remap();
    h->paused = 0;
    h->log_count = h->log_bytes = 0;
}

static void log_record(int status, const char *name, const char *category, const char *message) {
    size_t nb = name ? strlen(name) + 1 : 0, cb = category ? strlen(category) + 1 : 0;
    size_t mb = message ? strlen(message) + 1 : 0, room = LOG_BYTES - sizeof(LogRecord) - 16;
    size_t total;
    LogRecord record;
    char *at;
    if (nb > 256) nb = 256;
    if (cb > 256) cb = 256;
    if (nb + cb + mb > room) mb = room - nb - cb; /* a message longer than the log area: cut */
    total = align8(sizeof record + nb + cb + mb);
    pthread_mutex_lock(&log_lock);
    if (!in_call) { /* another thread of the FMU, between calls: no one to deliver it to now */
        h->log_dropped++;
        pthread_mutex_unlock(&log_lock);
        return;
    }
    if (h->log_bytes + total > LOG_BYTES) {
        if (!pthread_equal(pthread_self(), main_thread)) {
            h->log_dropped++;
            pthread_mutex_unlock(&log_lock);
            return;
        }
        pause_for_log();
    }
    at = (char *)h + HEADER_BYTES + h->log_bytes;
    record.status = status;
    record.name_bytes = (uint32_t)nb;
    record.category_bytes = (uint32_t)cb;
    record.message_bytes = (uint32_t)mb;
    memcpy(at, &record, sizeof record);
    at += sizeof record;
    if (nb) memcpy(at, name, nb - 1), at[nb - 1] = '\0', at += nb;
    if (cb) memcpy(at, category, cb - 1), at[cb - 1] = '\0', at += cb;
    if (mb) memcpy(at, message, mb - 1), at[mb - 1] = '\0';
    h->log_bytes += (uint32_t)total;
    h->log_count++;
    pthread_mutex_unlock(&log_lock);
}

/* FMI 2.0's logger is printf-shaped: the message goes on as the FMU passed it, as in the master's process */
static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                    fmi2String message, ...) {
    (void)env;
    log_record((int)status, name, category, message);
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    log_record((int)status, NULL, category, message);
}

static void intermediate_update(fmi3InstanceEnvironment env, fmi3Float64 time, fmi3Boolean set_requested,
                                fmi3Boolean get_allowed, fmi3Boolean step_finished, fmi3Boolean can_return_early,
                                fmi3Boolean *early_return_requested, fmi3Float64 *early_return_time) {
    (void)env, (void)time, (void)set_requested, (void)get_allowed, (void)step_finished, (void)can_return_early;
    (void)early_return_time;
    if (early_return_requested) *early_return_requested = fmi3False; /* what a host without it answers */
}

/* ---- strings and bytes in the payload ------------------------------------------------------------------
 * A list of strings: per string a uint32 length (UINT32_MAX for NULL), its bytes and a NUL. */
static size_t strings_bytes(const char *const *values, size_t n) {
    size_t i, total = 0;
    for (i = 0; i < n; i++) total += 4 + (values[i] ? strlen(values[i]) : 0) + 1;
    return total;
}

static void pack_strings(char *at, const char *const *values, size_t n) {
    size_t i;
    for (i = 0; i < n; i++) {
        uint32_t len = values[i] ? (uint32_t)strlen(values[i]) : UINT32_MAX;
        memcpy(at, &len, 4);
        at += 4;
        if (values[i]) memcpy(at, values[i], len), at += len;
        *at++ = '\0';
    }
}

static void unpack_strings(char *at, const char **values, size_t n) {
    size_t i;
    for (i = 0; i < n; i++) {
        uint32_t len;
        memcpy(&len, at, 4);
        at += 4;
        values[i] = len == UINT32_MAX ? NULL : at;
        at += (len == UINT32_MAX ? 0 : len) + 1;
    }
}

/* ---- the calls ------------------------------------------------------------------------------------ */
#define INSTANCE ((void *)(uintptr_t)h->handle[0])
#define STATE_IN ((void *)(uintptr_t)h->handle[1])

static int serve_instantiate2(void) {
    const char *strings[3];
    fmi2CallbackFunctions callbacks = {logger2, calloc, free, NULL, NULL};
    fmi2Component c;
    h->handle[0] = 0;
    if (start_problem[0]) {
        snprintf(h->text, TEXT_BYTES, "%s", start_problem);
        return 0;
    }
    unpack_strings(payload(), strings, 3);
    c = ((fmi2InstantiateTYPE *)fn[F2_INSTANTIATE])(strings[0], (fmi2Type)h->n[0], strings[1], strings[2], &callbacks,
                                                    (h->flags & 1) != 0, (h->flags & 2) != 0);
    h->handle[0] = (uint64_t)(uintptr_t)c;
    h->runs_python = dlsym(RTLD_DEFAULT, "finalizePythonInterpreter") != NULL;
    return 0;
}

static int serve_instantiate3(void) {
    const char *strings[3];
    char *at = payload();
    size_t i, offset = 0;
    fmi3Instance c;
    h->handle[0] = 0;
    if (start_problem[0]) {
        snprintf(h->text, TEXT_BYTES, "%s", start_problem);
        return 0;
    }
    unpack_strings(at, strings, 3);
    for (i = 0; i < 3; i++) offset += 4 + (strings[i] ? strlen(strings[i]) : 0) + 1;
    c = ((fmi3InstantiateCoSimulationTYPE *)fn[F3_INSTANTIATE])(
        strings[0], strings[1], strings[2], (h->flags & 1) != 0, (h->flags & 2) != 0, (h->flags & 4) != 0,
        (h->flags & 8) != 0, h->n[0] ? (const fmi3ValueReference *)(at + align8(offset)) : NULL, (size_t)h->n[0],
        NULL, (h->flags & 32) ? logger3 : NULL, (h->flags & 16) ? intermediate_update : NULL);
    h->handle[0] = (uint64_t)(uintptr_t)c;
    h->runs_python = dlsym(RTLD_DEFAULT, "finalizePythonInterpreter") != NULL;
    return 0;
}

static int serve_debug_logging(int function) {
    size_t n = (size_t)h->n[0];
    const char **categories = (const char **)calloc(n ? n : 1, sizeof *categories);
    int status;
    if (categories == NULL) return 3;
    unpack_strings(payload(), categories, n);
    status = function == F2_SET_DEBUG_LOGGING
                 ? ((fmi2SetDebugLoggingTYPE *)fn[function])(INSTANCE, (h->flags & 1) != 0, n, categories)
                 : ((fmi3SetDebugLoggingTYPE *)fn[function])(INSTANCE, (h->flags & 1) != 0, n, categories);
    free(categories);
    return status;
}

static int serve_get_strings(int function) {
    size_t nvr = (size_t)h->n[0], nvalues = function == F2_GET_STRING ? nvr : (size_t)h->n[1];
    size_t at = align8(nvr * 4), bytes;
    const char **values = (const char **)calloc(nvalues ? nvalues : 1, sizeof *values);
    char *base;
    int status;
    if (values == NULL) return 3;
    base = payload();
    status = function == F2_GET_STRING
                 ? ((fmi2GetStringTYPE *)fn[function])(INSTANCE, (const fmi2ValueReference *)base, nvr, values)
                 : ((fmi3GetStringTYPE *)fn[function])(INSTANCE, (const fmi3ValueReference *)base, nvr, values, nvalues);
    h->n[2] = 0;
    if (status <= 1) {
        bytes = strings_bytes(values, nvalues);
        base = need(at + bytes);
        if (base == NULL) {
            free(values);
            return 3;
        }
        pack_strings(base + at, values, nvalues);
        h->n[2] = 1;
    }
    free(values);
    return status;
}

static int serve_set_strings(int function) {
    size_t nvr = (size_t)h->n[0], nvalues = function == F2_SET_STRING ? nvr : (size_t)h->n[1];
    const char **values = (const char **)calloc(nvalues ? nvalues : 1, sizeof *values);
    char *base = payload();
    int status;
    if (values == NULL) return 3;
    unpack_strings(base + align8(nvr * 4), values, nvalues);
    status = function == F2_SET_STRING
                 ? ((fmi2SetStringTYPE *)fn[function])(INSTANCE, (const fmi2ValueReference *)base, nvr, values)
                 : ((fmi3SetStringTYPE *)fn[function])(INSTANCE, (const fmi3ValueReference *)base, nvr, values, nvalues);
    free(values);
    return status;
}

static int serve_get_binary(void) {
    size_t nvr = (size_t)h->n[0], nvalues = (size_t)h->n[1], i, bytes = 0, at = align8(nvr * 4);
    size_t *value_sizes = (size_t *)calloc(nvalues ? nvalues : 1, sizeof *value_sizes);
    fmi3Binary *values = (fmi3Binary *)calloc(nvalues ? nvalues : 1, sizeof *values);
    char *base = payload();
    int status = 3;
    if (value_sizes != NULL && values != NULL) {
        status = ((fmi3GetBinaryTYPE *)fn[F3_GET_BINARY])(INSTANCE, (const fmi3ValueReference *)base, nvr, value_sizes,
                                                         values, nvalues);
        h->n[2] = 0;
        if (status <= 1) {
            for (i = 0; i < nvalues; i++) bytes += 8 + align8(values[i] ? value_sizes[i] : 0);
            base = need(at + bytes);
            if (base == NULL) {
                status = 3;
            } else {
                char *out = base + at;
                for (i = 0; i < nvalues; i++) {
                    uint64_t size = values[i] ? (uint64_t)value_sizes[i] : UINT64_MAX;
                    memcpy(out, &size, 8);
                    out += 8;
                    if (values[i]) memcpy(out, values[i], value_sizes[i]), out += align8(value_sizes[i]);
                }
                h->n[2] = 1;
            }
        }
    }
    free(value_sizes);
    free(values);
    return status;
}

static int serve_set_binary(void) {
    size_t nvr = (size_t)h->n[0], nvalues = (size_t)h->n[1], i;
    size_t *value_sizes = (size_t *)calloc(nvalues ? nvalues : 1, sizeof *value_sizes);
    const fmi3Binary *values = (const fmi3Binary *)calloc(nvalues ? nvalues : 1, sizeof *values);
    char *base = payload(), *in = base + align8(nvr * 4);
    int status = 3;
    if (value_sizes != NULL && values != NULL) {
        for (i = 0; i < nvalues; i++) {
            uint64_t size;
            memcpy(&size, in, 8);
            in += 8;
            value_sizes[i] = size == UINT64_MAX ? 0 : (size_t)size;
            ((const fmi3Byte **)values)[i] = size == UINT64_MAX ? NULL : (const fmi3Byte *)in;
            in += size == UINT64_MAX ? 0 : align8((size_t)size);
        }
        status = ((fmi3SetBinaryTYPE *)fn[F3_SET_BINARY])(INSTANCE, (const fmi3ValueReference *)base, nvr, value_sizes,
                                                         values, nvalues);
    }
    free(value_sizes);
    free((void *)values);
    return status;
}

static int serve(int function) {
    char *base = payload();
    size_t nvr = (size_t)h->n[0];
    int kind = kinds[function];
    if (function == F2_INSTANTIATE) return serve_instantiate2();
    if (function == F3_INSTANTIATE) return serve_instantiate3();
    if (fn[function] == NULL) { /* not reached: instantiation refuses a binary without it */
        snprintf(h->text, TEXT_BYTES, "the FMU's binary has no %s", names[function]);
        return 3;
    }
    if (kind == K_INSTANCE) return ((int (*)(void *))fn[function])(INSTANCE);
    if (kind == K_GET2 || kind == K_SET2)
        return ((int (*)(void *, const unsigned *, size_t, void *))fn[function])(INSTANCE, (const unsigned *)base, nvr,
                                                                                base + align8(nvr * 4));
    if (kind == K_GET3 || kind == K_SET3)
        return ((int (*)(void *, const unsigned *, size_t, void *, size_t))fn[function])(
            INSTANCE, (const unsigned *)base, nvr, base + align8(nvr * 4), (size_t)h->n[1]);
    switch (function) {
    case F2_FREE_INSTANCE:
        ((fmi2FreeInstanceTYPE *)fn[function])(INSTANCE);
        return 0;
    case F3_FREE_INSTANCE:
        ((fmi3FreeInstanceTYPE *)fn[function])(INSTANCE);
        return 0;
    case F2_SET_DEBUG_LOGGING:
    case F3_SET_DEBUG_LOGGING:
        return serve_debug_logging(function);
    case F2_SETUP_EXPERIMENT:
        return ((fmi2SetupExperimentTYPE *)fn[function])(INSTANCE, (h->flags & 1) != 0, h->d[0], h->d[1],
                                                         (h->flags & 2) != 0, h->d[2]);
    case F3_ENTER_INIT:
        return ((fmi3EnterInitializationModeTYPE *)fn[function])(INSTANCE, (h->flags & 1) != 0, h->d[0], h->d[1],
                                                                 (h->flags & 2) != 0, h->d[2]);
    case F2_GET_STRING:
    case F3_GET_STRING:
        return serve_get_strings(function);
    case F2_SET_STRING:
    case F3_SET_STRING:
        return serve_set_strings(function);
    case F3_GET_BINARY:
        return serve_get_binary();
    case F3_SET_BINARY:
        return serve_set_binary();
    case F2_GET_STATE:
    case F3_GET_STATE:
    case F2_FREE_STATE:
    case F3_FREE_STATE: {
        void *state = STATE_IN;
        int status = ((int (*)(void *, void **))fn[function])(INSTANCE, &state);
        h->handle[1] = (uint64_t)(uintptr_t)state;
        return status;
    }
    case F2_SET_STATE:
    case F3_SET_STATE:
        return ((int (*)(void *, void *))fn[function])(INSTANCE, STATE_IN);
    case F2_STATE_SIZE:
    case F3_STATE_SIZE: {
        size_t size = (size_t)h->n[0];
        int status = ((int (*)(void *, void *, size_t *))fn[function])(INSTANCE, STATE_IN, &size);
        h->n[0] = size;
        return status;
    }
    case F2_SERIALIZE:
    case F3_SERIALIZE:
        return ((int (*)(void *, void *, char *, size_t))fn[function])(INSTANCE, STATE_IN, base, (size_t)h->n[0]);
    case F2_DESERIALIZE:
    case F3_DESERIALIZE: {
        void *state = STATE_IN;
        int status = ((int (*)(void *, const char *, size_t, void **))fn[function])(INSTANCE, base, (size_t)h->n[0],
                                                                                   &state);
        h->handle[1] = (uint64_t)(uintptr_t)state;
        return status;
    }
    case F2_DIRECTIONAL_DERIVATIVE: {
        size_t nu = (size_t)h->n[0], nk = (size_t)h->n[1];
        char *unknowns = base, *knowns = unknowns + align8(4 * nu), *seed = knowns + align8(4 * nk);
        char *out = seed + 8 * nk;
        return ((fmi2GetDirectionalDerivativeTYPE *)fn[function])(
            INSTANCE, (const fmi2ValueReference *)unknowns, nu, (const fmi2ValueReference *)knowns, nk,
            (const fmi2Real *)seed, (fmi2Real *)out);
    }
    case F3_DIRECTIONAL_DERIVATIVE: {
        size_t nu = (size_t)h->n[0], nk = (size_t)h->n[1], ns = (size_t)h->n[2], no = (size_t)h->n[3];
        char *unknowns = base, *knowns = unknowns + align8(4 * nu), *seed = knowns + align8(4 * nk);
        char *out = seed + 8 * ns;
        return ((fmi3GetDirectionalDerivativeTYPE *)fn[function])(
            INSTANCE, (const fmi3ValueReference *)unknowns, nu, (const fmi3ValueReference *)knowns, nk,
            (const fmi3Float64 *)seed, ns, (fmi3Float64 *)out, no);
    }
    case F2_SET_INPUT_DERIVATIVES:
    case F2_GET_OUTPUT_DERIVATIVES: {
        char *orders = base + align8(4 * nvr), *values = orders + align8(4 * nvr);
        return ((int (*)(void *, const unsigned *, size_t, const int *, double *))fn[function])(
            INSTANCE, (const unsigned *)base, nvr, (const int *)orders, (double *)values);
    }
    case F3_GET_OUTPUT_DERIVATIVES: {
        char *orders = base + align8(4 * nvr), *values = orders + align8(4 * nvr);
        return ((fmi3GetOutputDerivativesTYPE *)fn[function])(INSTANCE, (const fmi3ValueReference *)base, nvr,
                                                              (const fmi3Int32 *)orders, (fmi3Float64 *)values,
                                                              (size_t)h->n[1]);
    }
    case F2_DO_STEP:
        return ((fmi2DoStepTYPE *)fn[function])(INSTANCE, h->d[0], h->d[1], (h->flags & 1) != 0);
    case F3_DO_STEP: {
        fmi3Boolean event = (h->flags & 2) != 0, terminate = (h->flags & 4) != 0, early = (h->flags & 8) != 0;
        fmi3Float64 last = h->d[2];
        int status = ((fmi3DoStepTYPE *)fn[function])(INSTANCE, h->d[0], h->d[1], (h->flags & 1) != 0, &event,
                                                      &terminate, &early, &last);
        h->flags = (event ? 2 : 0) | (terminate ? 4 : 0) | (early ? 8 : 0);
        h->d[2] = last;
        return status;
    }
    case F3_UPDATE_DISCRETE_STATES: {
        fmi3Boolean b[5];
        fmi3Float64 next = h->d[0];
        int i, status;
        for (i = 0; i < 5; i++) b[i] = (h->flags >> i) & 1;
        status = ((fmi3UpdateDiscreteStatesTYPE *)fn[function])(INSTANCE, &b[0], &b[1], &b[2], &b[3], &b[4], &next);
        h->flags = 0;
        for (i = 0; i < 5; i++) h->flags |= b[i] ? (1 << i) : 0;
        h->d[0] = next;
        return status;
    }
    case F2_GET_STATUS: {
        fmi2Status value = (fmi2Status)h->n[1];
        int status = ((fmi2GetStatusTYPE *)fn[function])(INSTANCE, (fmi2StatusKind)h->n[0], &value);
        h->n[1] = (uint64_t)value;
        return status;
    }
    case F2_GET_REAL_STATUS:
        return ((fmi2GetRealStatusTYPE *)fn[function])(INSTANCE, (fmi2StatusKind)h->n[0], &h->d[0]);
    case F2_GET_INTEGER_STATUS:
    case F2_GET_BOOLEAN_STATUS: {
        int value = (int)(int64_t)h->n[1];
        int status = ((int (*)(void *, int, int *))fn[function])(INSTANCE, (int)h->n[0], &value);
        h->n[1] = (uint64_t)(int64_t)value;
        return status;
    }
    case F2_GET_STRING_STATUS: {
        fmi2String value = NULL;
        int status = ((fmi2GetStringStatusTYPE *)fn[function])(INSTANCE, (fmi2StatusKind)h->n[0], &value);
        h->flags = value != NULL;
        snprintf(h->text, TEXT_BYTES, "%s", value ? value : "");
        return status;
    }
    default:
        snprintf(h->text, TEXT_BYTES, "function %d is not forwarded", function);
        return 3;
    }
}

/* ---- start-up ------------------------------------------------------------------------------------- */
static void *watch_master(void *unused) {
    struct pollfd p = {CHILD_LIFELINE_FD, 0, 0};
    (void)unused;
    for (;;) {
        if (poll(&p, 1, -1) > 0 && (p.revents & (POLLHUP | POLLERR | POLLNVAL))) gone();
    }
    return NULL;
}

static void load(const char *library) {
    char folder[4096], cwd[4096];
    const char *slash = strrchr(library, '/');
    const char *const *also = fmi_version == 3 ? also_bound3 : also_bound2;
    void *handle;
    int i, have_cwd = getcwd(cwd, sizeof cwd) != NULL;
    size_t n;
    if (slash != NULL && (size_t)(slash - library) < sizeof folder) { /* as fmpy does: some binaries need it */
        memcpy(folder, library, (size_t)(slash - library));
        folder[slash - library] = '\0';
        if (chdir(folder) != 0) have_cwd = 0;
    }
    handle = dlopen(library, RTLD_NOW | RTLD_LOCAL);
    if (have_cwd && chdir(cwd) != 0) {}
    if (handle == NULL) {
        snprintf(start_problem, sizeof start_problem, "Failed to load shared library %s. %s", library, dlerror());
        return;
    }
    for (i = 1; i < N_FUNCTIONS; i++) {
        if (strncmp(names[i], fmi_version == 3 ? "fmi3" : "fmi2", 4) != 0) continue;
        fn[i] = dlsym(handle, names[i]);
        if (fn[i] == NULL && start_problem[0] == '\0')
            snprintf(start_problem, sizeof start_problem, "%s: undefined symbol: %s", library, names[i]);
    }
    for (n = 0; also[n] != NULL; n++)
        if (dlsym(handle, also[n]) == NULL && start_problem[0] == '\0')
            snprintf(start_problem, sizeof start_problem, "%s: undefined symbol: %s", library, also[n]);
}

int main(int argc, char **argv) {
    struct stat st;
    pthread_t watcher;
    int function;
    if (argc != 5 || atoi(argv[1]) != PROXY_PROTOCOL) {
        fprintf(stderr, "proxy_child: started by another version of the proxy (protocol %d)\n", PROXY_PROTOCOL);
        return 64;
    }
    signal(SIGINT, SIG_IGN); /* Ctrl-C is the master's: it stops the run and then ends this process */
    fmi_version = atoi(argv[3]);
    spin_s = atof(argv[4]) * 1e-6;
    main_thread = pthread_self();
    if (fstat(CHILD_SHM_FD, &st) != 0) return 65;
    mapped = (size_t)st.st_size;
    h = (Header *)mmap(NULL, mapped, PROT_READ | PROT_WRITE, MAP_SHARED, CHILD_SHM_FD, 0);
    if (h == MAP_FAILED || h->magic != PROXY_MAGIC || h->protocol != PROXY_PROTOCOL) return 66;
    if (pthread_create(&watcher, NULL, watch_master, NULL) != 0) return 67;
    pthread_detach(watcher);
    load(argv[2]);
    for (number = 1;; number++) {
        wait_request(number);
        remap();
        function = h->function;
        if (function <= F_RESUME || function >= N_FUNCTIONS) gone(); /* not from our proxy */
        pthread_mutex_lock(&log_lock);
        h->log_count = h->log_bytes = 0;
        in_call = 1;
        pthread_mutex_unlock(&log_lock);
        h->status = serve(function);
        h->prefetched = 0;
        h->log_split = h->log_count;
        if (h->prefetch_n && h->status <= 1 && fn[h->prefetch_function] != NULL) { /* see the top */
            unsigned before = pauses, records = h->log_count;
            char *at = payload() + h->prefetch_offset;
            size_t n = h->prefetch_n;
            if (kinds[h->prefetch_function] == K_GET3)
                h->prefetch_status = ((int (*)(void *, const unsigned *, size_t, void *, size_t))
                                          fn[h->prefetch_function])(INSTANCE, (const unsigned *)at, n,
                                                                    at + align8(4 * n), n);
            else
                h->prefetch_status = ((int (*)(void *, const unsigned *, size_t, void *))fn[h->prefetch_function])(
                    INSTANCE, (const unsigned *)at, n, at + align8(4 * n));
            h->prefetched = 1;
            h->log_split = pauses == before ? records : 0; /* after a pause, the call's were delivered */
        }
        pthread_mutex_lock(&log_lock);
        in_call = 0;
        pthread_mutex_unlock(&log_lock);
        if (function == F2_FREE_INSTANCE || function == F3_FREE_INSTANCE ||
            ((function == F2_INSTANTIATE || function == F3_INSTANTIATE) && h->handle[0] == 0)) {
            send_reply(number);
            gone(); /* the instance is freed (or was never made): nothing more to run */
        }
        send_reply(number);
    }
}
