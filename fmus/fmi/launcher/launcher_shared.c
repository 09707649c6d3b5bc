/* What the FMI 2.0 and the FMI 3.0 launcher share: see launcher_shared.h. */
#include "python_runtime.h" /* first: it defines _GNU_SOURCE (dladdr) before the system headers */

#include <pthread.h>
#include <stdarg.h>

#include "launcher_shared.h"

/* ---- the instance record ---------------------------------------------------------------------------- */
char *copy_string(const char *text) { return strdup(text ? text : ""); }

static void free_categories(Common *common) {
    size_t i;
    for (i = 0; i < common->n_categories; i++) free(common->categories[i]);
    free(common->categories);
    common->categories = NULL;
    common->n_categories = 0;
}

int common_init(Common *common, const char *name, const char *token, int logging_on, HostLogger *host_logger) {
    memset(common, 0, sizeof *common);
    common->name = copy_string(name);
    common->token = copy_string(token);
    common->logging_on = logging_on != 0;
    common->host_logger = host_logger;
    if (common->name == NULL || common->token == NULL) {
        common_release(common);
        return 0;
    }
    return 1;
}

void common_release(Common *common) {
    free_categories(common);
    free(common->name);
    free(common->token);
    common->name = common->token = NULL;
}

static const char *status_category(int status) {
    static const char *category[] = {"logAll", "logStatusWarning", "logStatusDiscard", "logStatusError",
                                     "logStatusFatal"};
    return status >= STATUS_OK && status <= STATUS_FATAL ? category[status] : "logAll";
}

void log_status(Common *common, int status, const char *format, ...) {
    char text[MESSAGE_SIZE];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    common->host_logger(common, status, status_category(status), text);
}

static int category_enabled(const Common *common, const char *category) {
    size_t i;
    if (common->n_categories == 0) return 1;
    for (i = 0; i < common->n_categories; i++)
        if (category != NULL && strcmp(common->categories[i], category) == 0) return 1;
    return 0;
}

int set_debug_logging(Common *common, int logging_on, size_t n_categories, const char *const categories[]) {
    size_t i;
    free_categories(common);
    common->logging_on = logging_on != 0;
    if (n_categories == 0 || categories == NULL) return STATUS_OK;
    common->categories = (char **)calloc(n_categories, sizeof(char *));
    if (common->categories == NULL) return STATUS_ERROR;
    common->n_categories = n_categories;
    for (i = 0; i < n_categories; i++)
        if ((common->categories[i] = copy_string(categories[i])) == NULL) {
            free_categories(common);
            return STATUS_ERROR;
        }
    return STATUS_OK;
}

void from_runtime(Common *common, int status, const char *category, const char *message) {
    if (status > common->logged && status <= STATUS_FATAL) common->logged = status;
    if (status >= STATUS_WARNING || (common->logging_on && category_enabled(common, category)))
        common->host_logger(common, status, category ? category : "", message ? message : "");
}

int report_missing_arrays(Common *common, const char *call, size_t n, const void *vr, const void *values) {
    log_status(common, STATUS_ERROR, "%s: %s is NULL for %zu value reference%s", call,
               vr == NULL ? (values == NULL ? "the value-reference and the value array" : "the value-reference array")
                          : "the value array",
               n, n == 1 ? "" : "s");
    return 1;
}

/* ---- the pythonfmu runtime ------------------------------------------------------------------------------- */
/* runtime_lock guards bringing the runtime up and `instantiating`; it is never held while pythonfmu runs Python
 * (a caller holding the GIL may wait for it without deadlocking an instantiation on another thread). */
static pthread_mutex_t runtime_lock = PTHREAD_MUTEX_INITIALIZER;
static int runtime_ready;
static int instantiating; /* pythonfmu instantiations in progress: its PyState may not be reset then */
static void (*pythonfmu_finalize)(void); /* pythonfmu's finalizePythonInterpreter */

static int load_pythonfmu(const RuntimeFunction *functions, size_t n_functions, char *why, size_t why_size) {
    char dir[PATH_SIZE];
    size_t i;
    void *lib = open_pythonfmu(dir, sizeof dir, why, why_size);
    if (lib == NULL) return 0;
    for (i = 0; i < n_functions; i++) {
        *functions[i].address = dlsym(lib, functions[i].name);
        if (*functions[i].address == NULL) {
            snprintf(why, why_size, "%s/%s has no %s", dir, PYTHONFMU_FILE, functions[i].name);
            return 0;
        }
    }
    *(void **)(&pythonfmu_finalize) = dlsym(lib, "finalizePythonInterpreter");
    if (pythonfmu_finalize == NULL) {
        snprintf(why, why_size, "%s/%s has no finalizePythonInterpreter (not pythonfmu's library)", dir,
                 PYTHONFMU_FILE);
        return 0;
    }
    return 1;
}

static void warn_host(void *context, const char *text) { log_status((Common *)context, STATUS_WARNING, "%s", text); }

int runtime_enter(Common *common, const char *resource_location, const RuntimeFunction *functions,
                  size_t n_functions, char *why, size_t why_size) {
    char resources[PATH_SIZE];
    int ready = 1;
    pthread_mutex_lock(&runtime_lock);
    if (!runtime_ready) {
        if (!resource_directory(resource_location, resources, sizeof resources)) {
            snprintf(why, why_size, "the resource location %s is not a file URI or an absolute path of a directory",
                     resource_location ? resource_location : "(null)");
            ready = 0;
        } else {
            ready = bring_up_python(resources, warn_host, common, why, why_size) &&
                    load_pythonfmu(functions, n_functions, why, why_size);
        }
        runtime_ready = ready;
    }
    if (ready) instantiating++;
    pthread_mutex_unlock(&runtime_lock);
    return ready;
}

void runtime_leave(void) {
    pthread_mutex_lock(&runtime_lock);
    if (--instantiating == 0) pythonfmu_finalize(); /* pythonfmu's idle PyState: see launcher.c's header */
    pthread_mutex_unlock(&runtime_lock);
}

/* A Python master may call pythonfmu's hook by its name: it resets pythonfmu's PyState as pythonfmu's own does
 * (the launcher already did after every instantiation). */
SHARED_EXPORT void finalizePythonInterpreter(void) {
    pthread_mutex_lock(&runtime_lock);
    if (runtime_ready && instantiating == 0) pythonfmu_finalize();
    pthread_mutex_unlock(&runtime_lock);
}

/* ---- FMU states ------------------------------------------------------------------------------------------ */
#define STATE_HEADER "quadcosim-fmu-state 1 "

typedef struct {
    uint64_t magic;
    char *token; /* of the FMU whose instance made it */
    void *inner; /* pythonfmu's state */
} State;

static int worse(int a, int b) { return a > b ? a : b; }

/* A state of this FMU, or NULL after logging why not. */
static State *own_state(Common *common, const StateCalls *calls, void *state, const char *what) {
    State *s = (State *)state;
    if (s == NULL || s->magic != calls->magic) {
        log_status(common, STATUS_ERROR, "%s: not an FMU state made by %s or %s of this FMU", what, calls->get_name,
                   calls->deserialize_name);
        return NULL;
    }
    if (strcmp(s->token, common->token) != 0) {
        log_status(common, STATUS_ERROR, "%s: the state belongs to another FMU (%s %s; this FMU's is %s): refused",
                   what, calls->token_name, s->token, common->token);
        return NULL;
    }
    return s;
}

/* Store pythonfmu's state `inner` in *state: a new wrapper, or the caller's own one (FMI lets a host pass a
 * previous state to be overwritten). */
static int wrap_state(Common *common, const StateCalls *calls, void *inner, void **state) {
    State *s = (State *)*state;
    if (s != NULL) {
        calls->release(common->inner, &s->inner);
    } else {
        s = (State *)calloc(1, sizeof *s);
        if (s == NULL || (s->token = copy_string(common->token)) == NULL) {
            free(s);
            calls->release(common->inner, &inner);
            log_status(common, STATUS_ERROR, "out of memory for an FMU state");
            return STATUS_ERROR;
        }
        s->magic = calls->magic;
    }
    s->inner = inner;
    *state = s;
    return STATUS_OK;
}

int state_get(Common *common, const StateCalls *calls, void **state) {
    void *inner = NULL;
    int status;
    if (state == NULL) return STATUS_ERROR;
    if (*state != NULL && own_state(common, calls, *state, calls->get_name) == NULL) return STATUS_ERROR;
    common->logged = STATUS_OK;
    status = calls->get(common->inner, &inner);
    if (status > STATUS_WARNING) return status;
    if (common->logged >= STATUS_ERROR) { /* the block could not save it */
        calls->release(common->inner, &inner);
        return STATUS_ERROR;
    }
    return worse(status, wrap_state(common, calls, inner, state));
}

int state_set(Common *common, const StateCalls *calls, void *state) {
    State *s = own_state(common, calls, state, calls->set_name);
    int status;
    if (s == NULL) return STATUS_ERROR;
    common->logged = STATUS_OK;
    status = calls->set(common->inner, s->inner);
    if (status < STATUS_ERROR && common->logged >= STATUS_ERROR) status = STATUS_ERROR; /* the block refused it */
    return status;
}

int state_free(Common *common, const StateCalls *calls, void **state) {
    State *s;
    int status;
    if (state == NULL || *state == NULL) return STATUS_OK;
    s = (State *)*state;
    if (s->magic != calls->magic) {
        log_status(common, STATUS_ERROR, "%s: not an FMU state of this FMU", calls->free_name);
        return STATUS_ERROR;
    }
    status = calls->release(common->inner, &s->inner);
    s->magic = 0;
    free(s->token);
    free(s);
    *state = NULL;
    return status;
}

static size_t header_size(const Common *common) { return strlen(STATE_HEADER) + strlen(common->token) + 1; }

int state_size(Common *common, const StateCalls *calls, void *state, size_t *size) {
    State *s = own_state(common, calls, state, calls->size_name);
    size_t inner_size = 0;
    int status;
    if (s == NULL || size == NULL) return STATUS_ERROR;
    status = calls->size(common->inner, s->inner, &inner_size);
    if (status > STATUS_WARNING) return status;
    *size = header_size(common) + inner_size;
    return status;
}

int state_serialize(Common *common, const StateCalls *calls, void *state, unsigned char *bytes, size_t size) {
    State *s = own_state(common, calls, state, calls->serialize_name);
    size_t head, inner_size = 0;
    int status;
    if (s == NULL || bytes == NULL) return STATUS_ERROR;
    status = calls->size(common->inner, s->inner, &inner_size); /* pythonfmu copies exactly this */
    if (status > STATUS_WARNING) return status;
    head = header_size(common);
    if (size < head + inner_size) {
        log_status(common, STATUS_ERROR, "%s: %zu bytes given, the state needs %zu (%s)", calls->serialize_name, size,
                   head + inner_size, calls->size_name);
        return STATUS_ERROR;
    }
    memcpy(bytes, STATE_HEADER, strlen(STATE_HEADER));
    memcpy(bytes + strlen(STATE_HEADER), common->token, strlen(common->token));
    bytes[head - 1] = '\n';
    return worse(status, calls->serialize(common->inner, s->inner, bytes + head, inner_size));
}

int state_deserialize(Common *common, const StateCalls *calls, const unsigned char *bytes, size_t size,
                      void **state) {
    size_t prefix = strlen(STATE_HEADER), head, token_size;
    const unsigned char *token, *end;
    void *inner = NULL;
    int status;
    if (bytes == NULL || state == NULL) return STATUS_ERROR;
    if (*state != NULL && own_state(common, calls, *state, calls->deserialize_name) == NULL) return STATUS_ERROR;
    if (size < prefix || memcmp(bytes, STATE_HEADER, prefix) != 0 ||
        (end = memchr(bytes + prefix, '\n', size - prefix)) == NULL) {
        log_status(common, STATUS_ERROR, "%s: the %zu bytes are not a serialized state of a quadcosim FMU (they do "
                   "not start with \"%s{%s}\")", calls->deserialize_name, size, STATE_HEADER, calls->token_name);
        return STATUS_ERROR;
    }
    token = bytes + prefix;
    token_size = (size_t)(end - token);
    if (token_size != strlen(common->token) || memcmp(token, common->token, token_size) != 0) {
        log_status(common, STATUS_ERROR, "%s: the state was saved by another FMU (%s %.*s; this FMU's is %s): refused",
                   calls->deserialize_name, calls->token_name, (int)(token_size > 100 ? 100 : token_size),
                   (const char *)token, common->token);
        return STATUS_ERROR;
    }
    head = (size_t)(end - bytes) + 1;
    common->logged = STATUS_OK;
    status = calls->deserialize(common->inner, bytes + head, size - head, &inner);
    if (status > STATUS_WARNING) return status;
    return worse(status, wrap_state(common, calls, inner, state));
}
