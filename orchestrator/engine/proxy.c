/* The proxy FMU binary: the FMI 2.0 and FMI 3.0 co-simulation API of an isolated FMU, loaded by the master in
 * place of the FMU's own binary (orchestrator/engine/isolation.py). Each instance starts a child
 * (proxy_child.c) that loads the real binary; every call is forwarded over the channel of proxy.h and its
 * status, values and messages come back as the real FMU gave them. The step loops (Python and stepper.c) call
 * these functions as they call any FMU's.
 *
 * Before fmi2Instantiate/fmi3InstantiateCoSimulation the master calls quadcosim_proxy_configure on the same
 * thread (the child program, the real binary, the step timeout). When the child dies during a call (a signal,
 * abort(), exit()) or a call takes longer than the step timeout (the child's process group is then killed),
 * the call returns Fatal and quadcosim_proxy_fault tells what happened, in which function; every later call
 * returns Fatal at once, and FreeInstance only reaps the child. After the real FMU returned Fatal nothing is
 * forwarded any more (FMI forbids it): FreeInstance kills the child. No child outlives its instance: the
 * child's process is reaped in FreeInstance, and a child whose master dies ends itself.
 */
#include "proxy.h"

#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <spawn.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/syscall.h>
#include <sys/wait.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"

#define VISIBLE __attribute__((visibility("default")))
#define FATAL 4
#define START_TIMEOUT_S 60.0 /* at least this long for the child to start and the FMU to instantiate */
#define FREE_TIMEOUT_S 10.0  /* at least this long for fmi2FreeInstance before the child is killed */
#define PATH_BYTES 4096

extern char **environ;

enum { FAULT_NONE, FAULT_SIGNAL, FAULT_EXIT, FAULT_TIMEOUT, FAULT_LOST, FAULT_START };

typedef struct {
    int kind;            /* FAULT_... */
    int code;            /* the signal, the exit status, or errno (FAULT_START) */
    double seconds;      /* FAULT_TIMEOUT: the timeout */
    char function[64];   /* the FMI function the child was running */
} Fault;

typedef struct {
    int set;
    char child[PATH_BYTES], library[PATH_BYTES];
    double timeout_s, spin_us;
} Config;

#define MAX_RULES 8

/* A prefetch rule of the master's plan: after `trigger` (a doStep, or a setReal of these value references)
 * comes a getReal of get_vr, with no other call on the instance between */
typedef struct {
    int trigger;
    unsigned *trigger_vr, *get_vr;
    size_t trigger_n, get_n;
} Rule;

typedef struct {
    uint32_t magic;
    int fmi_version;
    pid_t pid;
    int pidfd, shm_fd, lifeline_fd;
    Header *h;
    size_t mapped;
    uint32_t number;
    double timeout_s, spin_s;
    uint64_t child_instance;
    int dead;  /* the child is gone: `fault` says how */
    int worst; /* the worst status the real FMU returned */
    int runs_python;
    Fault fault;
    fmi2CallbackLogger logger2;
    fmi2ComponentEnvironment environment2;
    fmi3LogMessageCallback logger3;
    fmi3InstanceEnvironment environment3;
    char *strings; /* what GetString/GetBinary returned, valid until the next such call */
    size_t strings_size;
    char status_string[TEXT_BYTES];
    Rule rules[MAX_RULES];
    int n_rules, armed;    /* armed: the rule (+1) the next call carries */
    int rules_off;         /* a prefetch went unasked for: the calls left the plan, no more until it is declared again */
    int prefetched;        /* the rule (+1) whose getReal the child ran after the last call */
    int prefetch_status;
    size_t prefetch_offset;
    char *held;            /* the prefetched call's log records, delivered when its getReal is asked for */
    size_t held_bytes, held_size;
    uint32_t held_count;
} Proxy;

static _Thread_local Config pending;
static _Thread_local Fault last_fault; /* of the last instantiation on this thread that failed */

#define PROXY_NAME(id, name, kind, size) name,
static const char *const names[N_FUNCTIONS] = {PROXY_FUNCTIONS(PROXY_NAME)};

/* ---- the child's process ---------------------------------------------------------------------------- */
static void record(Proxy *p, int kind, int code, int function) {
    p->dead = 1;
    p->fault.kind = kind;
    p->fault.code = code;
    p->fault.seconds = p->timeout_s;
    snprintf(p->fault.function, sizeof p->fault.function, "%s", function >= 0 ? names[function] : "");
}

/* Wait up to `grace_s` for the child to end, then kill its process group; record how it ended. */
static void reap(Proxy *p, double grace_s, int function, int timed_out) {
    int status = 0;
    pid_t done = 0;
    if (p->pid <= 0) return;
    if (grace_s > 0.0) {
        double until = monotonic_s() + grace_s;
        while ((done = waitpid(p->pid, &status, WNOHANG)) == 0 && monotonic_s() < until) {
            if (p->pidfd >= 0) {
                struct pollfd fd = {p->pidfd, POLLIN, 0};
                int ms = (int)ceil((until - monotonic_s()) * 1000.0);
                poll(&fd, 1, ms > 0 ? ms : 0);
            } else {
                usleep(2000);
            }
        }
    }
    if (done == 0) {
        kill(-p->pid, SIGKILL); /* the child leads its own process group: whatever the FMU started goes too */
        kill(p->pid, SIGKILL);
        do done = waitpid(p->pid, &status, 0);
        while (done < 0 && errno == EINTR);
    } else {
        kill(-p->pid, SIGKILL); /* what the FMU may have left running */
    }
    p->pid = 0;
    if (function < 0 || p->dead) return; /* an end we asked for, or one already recorded */
    if (timed_out) record(p, FAULT_TIMEOUT, 0, function);
    else if (done < 0) record(p, FAULT_LOST, errno, function);
    else if (WIFSIGNALED(status)) record(p, FAULT_SIGNAL, WTERMSIG(status), function);
    else record(p, FAULT_EXIT, WIFEXITED(status) ? WEXITSTATUS(status) : -1, function);
}

static void close_channel(Proxy *p) {
    int *fds[] = {&p->pidfd, &p->shm_fd, &p->lifeline_fd};
    size_t i;
    for (i = 0; i < sizeof fds / sizeof fds[0]; i++) {
        if (*fds[i] >= 0) close(*fds[i]);
        *fds[i] = -1;
    }
    if (p->h != NULL) munmap(p->h, p->mapped);
    p->h = NULL;
}

static void release(Proxy *p) {
    int i;
    close_channel(p);
    for (i = 0; i < p->n_rules; i++) free(p->rules[i].trigger_vr), free(p->rules[i].get_vr);
    free(p->held);
    free(p->strings);
    p->magic = 0;
    free(p);
}

static void remap(Proxy *p) {
    size_t size = (size_t)atomic_load(&p->h->size);
    if (size > p->mapped) {
        void *m = mremap(p->h, p->mapped, size, MREMAP_MAYMOVE);
        if (m == MAP_FAILED) return; /* keeps the old view; the payload past it is not read then */
        p->h = (Header *)m;
        p->mapped = size;
    }
}

static char *payload(Proxy *p) { return (char *)p->h + PAYLOAD_OFFSET; }

/* The payload at least `bytes` long (growing the memfd); NULL if it cannot be. */
static char *need(Proxy *p, size_t bytes) {
    size_t size;
    void *m;
    remap(p);
    if (PAYLOAD_OFFSET + bytes <= p->mapped) return payload(p);
    for (size = p->mapped; size < PAYLOAD_OFFSET + bytes; size *= 2) {}
    if (ftruncate(p->shm_fd, (off_t)size) != 0) return NULL;
    m = mremap(p->h, p->mapped, size, MREMAP_MAYMOVE);
    if (m == MAP_FAILED) return NULL;
    p->h = (Header *)m;
    p->mapped = size;
    atomic_store(&p->h->size, (uint64_t)size);
    return payload(p);
}

static int spawn_child(Proxy *p, const Config *cfg, char *why, size_t why_size) {
    int lifeline[2] = {-1, -1}, moved[2] = {-1, -1}, rc, i;
    char version[8], spin[32], protocol[8];
    char *argv[6];
    posix_spawn_file_actions_t actions;
    posix_spawnattr_t attributes;
    sigset_t none, defaults;
    p->shm_fd = memfd_create("quadcosim-isolated-fmu", MFD_CLOEXEC);
    if (p->shm_fd < 0 || ftruncate(p->shm_fd, INITIAL_BYTES) != 0) {
        snprintf(why, why_size, "cannot make the shared memory of an isolated FMU: %s", strerror(errno));
        return -1;
    }
    p->h = (Header *)mmap(NULL, INITIAL_BYTES, PROT_READ | PROT_WRITE, MAP_SHARED, p->shm_fd, 0);
    if (p->h == MAP_FAILED) {
        p->h = NULL;
        snprintf(why, why_size, "cannot map the shared memory of an isolated FMU: %s", strerror(errno));
        return -1;
    }
    p->mapped = INITIAL_BYTES;
    p->h->magic = PROXY_MAGIC;
    p->h->protocol = PROXY_PROTOCOL;
    atomic_store(&p->h->size, (uint64_t)INITIAL_BYTES);
    if (pipe2(lifeline, O_CLOEXEC) != 0) {
        snprintf(why, why_size, "cannot make the lifeline of an isolated FMU: %s", strerror(errno));
        return -1;
    }
    /* the child's ends above 9, so that moving them to 3 and 4 in the child cannot overwrite one another */
    moved[0] = fcntl(p->shm_fd, F_DUPFD_CLOEXEC, 10);
    moved[1] = fcntl(lifeline[0], F_DUPFD_CLOEXEC, 10);
    close(lifeline[0]);
    p->lifeline_fd = lifeline[1];
    if (moved[0] < 0 || moved[1] < 0) {
        snprintf(why, why_size, "cannot pass the channel to an isolated FMU: %s", strerror(errno));
        for (i = 0; i < 2; i++)
            if (moved[i] >= 0) close(moved[i]);
        return -1;
    }
    snprintf(protocol, sizeof protocol, "%d", PROXY_PROTOCOL);
    snprintf(version, sizeof version, "%d", p->fmi_version);
    snprintf(spin, sizeof spin, "%.17g", cfg->spin_us);
    argv[0] = (char *)cfg->child;
    argv[1] = protocol;
    argv[2] = (char *)cfg->library;
    argv[3] = version;
    argv[4] = spin;
    argv[5] = NULL;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, moved[0], CHILD_SHM_FD);
    posix_spawn_file_actions_adddup2(&actions, moved[1], CHILD_LIFELINE_FD);
    posix_spawnattr_init(&attributes);
    sigemptyset(&none);
    sigemptyset(&defaults);
    sigaddset(&defaults, SIGPIPE); /* Python hosts ignore it; the child gets the defaults */
    sigaddset(&defaults, SIGCHLD);
    sigaddset(&defaults, SIGTERM);
    posix_spawnattr_setsigmask(&attributes, &none);
    posix_spawnattr_setsigdefault(&attributes, &defaults);
    posix_spawnattr_setpgroup(&attributes, 0); /* its own process group: a kill reaches what the FMU started */
    posix_spawnattr_setflags(&attributes, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF | POSIX_SPAWN_SETPGROUP);
    rc = posix_spawn(&p->pid, cfg->child, &actions, &attributes, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    posix_spawnattr_destroy(&attributes);
    for (i = 0; i < 2; i++) close(moved[i]);
    if (rc != 0) {
        p->pid = 0;
        errno = rc;
        snprintf(why, why_size, "cannot start %.1000s: %s", cfg->child, strerror(rc));
        return -1;
    }
#ifdef SYS_pidfd_open
    p->pidfd = (int)syscall(SYS_pidfd_open, p->pid, 0);
    if (p->pidfd >= 0) fcntl(p->pidfd, F_SETFD, FD_CLOEXEC);
#endif
    return 0;
}

/* ---- one call --------------------------------------------------------------------------------------- */
static void deliver(Proxy *p, const char *at, uint32_t count, size_t bytes) {
    const char *end = at + bytes;
    uint32_t i;
    for (i = 0; i < count && at + sizeof(LogRecord) <= end; i++) {
        LogRecord r;
        const char *name, *category, *message;
        memcpy(&r, at, sizeof r);
        name = r.name_bytes ? at + sizeof r : NULL;
        category = r.category_bytes ? at + sizeof r + r.name_bytes : NULL;
        message = r.message_bytes ? at + sizeof r + r.name_bytes + r.category_bytes : NULL;
        if (p->fmi_version == 3 && p->logger3 != NULL)
            p->logger3(p->environment3, (fmi3Status)r.status, category, message);
        else if (p->fmi_version == 2 && p->logger2 != NULL)
            p->logger2(p->environment2, name, (fmi2Status)r.status, category, message);
        at += align8(sizeof r + r.name_bytes + r.category_bytes + r.message_bytes);
    }
}

static size_t records_bytes(const char *at, uint32_t count) {
    const char *start = at;
    uint32_t i;
    for (i = 0; i < count; i++) {
        LogRecord r;
        memcpy(&r, at, sizeof r);
        at += align8(sizeof r + r.name_bytes + r.category_bytes + r.message_bytes);
    }
    return (size_t)(at - start);
}

/* The log area's records to the host's logger: the first `split` now, the others held (a prefetch's). */
static void deliver_log(Proxy *p, uint32_t split) {
    Header *h = p->h;
    const char *area = (const char *)h + HEADER_BYTES;
    size_t bytes = h->log_bytes <= LOG_BYTES ? h->log_bytes : LOG_BYTES, first;
    if (split > h->log_count) split = h->log_count;
    first = records_bytes(area, split);
    deliver(p, area, split, first);
    if (split < h->log_count && bytes > first) {
        size_t rest = bytes - first;
        if (rest > p->held_size) {
            char *grown = (char *)realloc(p->held, rest);
            if (grown != NULL) p->held = grown, p->held_size = rest;
        }
        if (rest <= p->held_size) {
            memcpy(p->held, area + first, rest);
            p->held_bytes = rest;
            p->held_count = h->log_count - split;
        }
    }
    h->log_count = h->log_bytes = 0;
}

static void deliver_held(Proxy *p) {
    uint32_t count = p->held_count;
    p->held_count = 0;
    if (count) deliver(p, p->held, count, p->held_bytes);
}

static int child_ended(Proxy *p) {
    if (p->pidfd >= 0) {
        struct pollfd fd = {p->pidfd, POLLIN, 0};
        return poll(&fd, 1, 0) > 0;
    } else {
        siginfo_t info;
        memset(&info, 0, sizeof info);
        return waitid(P_PID, (id_t)p->pid, &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid != 0;
    }
}

/* Wait for the child's answer to call `number`: 0, or -1 with the fault recorded (the child ended, or the
 * timeout passed and it was killed). */
static int wait_reply(Proxy *p, uint32_t number, int function, double timeout_s) {
    _Atomic uint32_t *word = &p->h->reply;
    double deadline = timeout_s > 0.0 ? monotonic_s() + timeout_s : 0.0;
    if (spin_until(word, number, p->spin_s)) return 0;
    for (;;) {
        double slice = SLICE_S;
        if (deadline > 0.0) {
            double left = deadline - monotonic_s();
            if (left < slice) slice = left > 0.0 ? left : 0.0;
        }
        if (sleep_until(word, number, &p->h->master_asleep, slice)) return 0;
        if (child_ended(p)) {
            if (atomic_load(word) == number) return 0; /* it answered, then ended: seen at the next call */
            reap(p, 5.0, function, 0);
            if (!p->dead) record(p, FAULT_LOST, 0, function);
            return -1;
        }
        if (deadline > 0.0 && monotonic_s() >= deadline) {
            if (atomic_load(word) == number) return 0;
            reap(p, 0.0, function, 1);
            return -1;
        }
    }
}

/* Forward the call whose arguments are in the channel: 0, or -1 (the child is gone; p->fault says how). */
static int call_with(Proxy *p, int function, double timeout_s) {
    int rule = p->armed;
    p->armed = 0;
    if (p->prefetched) { /* a prefetch not asked for: its messages go now, in order; the plan is left */
        p->prefetched = 0;
        p->rules_off = 1;
        deliver_held(p);
    }
    if (p->dead || p->h == NULL) return -1;
    p->h->function = function;
    p->h->paused = 0;
    p->h->handle[0] = p->child_instance;
    if (rule == 0) p->h->prefetch_n = 0;
    for (;;) {
        uint32_t number = ++p->number;
        publish(&p->h->request, number, &p->h->child_asleep);
        if (wait_reply(p, number, function, timeout_s) != 0) {
            deliver_log(p, p->h->log_count); /* what the FMU said before it crashed or hung */
            return -1;
        }
        remap(p);
        if (!p->h->paused) break;
        deliver_log(p, p->h->log_count);
        p->h->function = F_RESUME; /* the child paused to have its messages delivered: it goes on */
    }
    if (rule && p->h->prefetched) {
        p->prefetched = rule;
        p->prefetch_status = p->h->prefetch_status;
        p->prefetch_offset = (size_t)p->h->prefetch_offset;
        deliver_log(p, p->h->log_split);
    } else {
        deliver_log(p, p->h->log_count);
    }
    return 0;
}

static int call(Proxy *p, int function) { return call_with(p, function, p->timeout_s); }

/* Arm the prefetch of the rule whose trigger this call is (`data` bytes of the payload are the call's own). */
static void arm(Proxy *p, int trigger, const unsigned *vr, size_t nvr, size_t data) {
    int i;
    for (i = 0; i < p->n_rules && !p->rules_off; i++) {
        Rule *r = &p->rules[i];
        size_t offset = align8(data);
        if (r->trigger != trigger || r->trigger_n != nvr || (nvr && memcmp(r->trigger_vr, vr, 4 * nvr) != 0)) continue;
        if (need(p, offset + align8(4 * r->get_n) + 8 * r->get_n) == NULL) return;
        memcpy(payload(p) + offset, r->get_vr, 4 * r->get_n);
        p->h->prefetch_n = (uint32_t)r->get_n;
        p->h->prefetch_offset = offset;
        p->h->prefetch_function = p->fmi_version == 3 ? F3_GET_FLOAT64 : F2_GET_REAL;
        p->armed = i + 1;
        return;
    }
}

/* The status of a forwarded call as the host sees it */
static int finish_status(Proxy *p, int status) {
    if (status > p->worst && status != 5 /* Pending */) p->worst = status;
    return status;
}

static int finish(Proxy *p, int ok) { return ok != 0 ? FATAL : finish_status(p, p->h->status); }

static Proxy *proxy_of(void *c) {
    Proxy *p = (Proxy *)c;
    return p != NULL && p->magic == PROXY_MAGIC ? p : NULL;
}

/* A call after the FMU returned Fatal or the child ended: not forwarded */
#define USABLE(p)                                            \
    do {                                                     \
        if ((p) == NULL) return 3;                           \
        if ((p)->dead || (p)->worst >= FATAL) return FATAL;  \
    } while (0)

/* ---- the strings of payloads ------------------------------------------------------------------------- */
static size_t strings_bytes(const char *const *values, size_t n) {
    size_t i, total = 0;
    for (i = 0; i < n; i++) total += 4 + (values && values[i] ? strlen(values[i]) : 0) + 1;
    return total;
}

static void pack_strings(char *at, const char *const *values, size_t n) {
    size_t i;
    for (i = 0; i < n; i++) {
        const char *v = values ? values[i] : NULL;
        uint32_t len = v ? (uint32_t)strlen(v) : UINT32_MAX;
        memcpy(at, &len, 4);
        at += 4;
        if (v) memcpy(at, v, len), at += len;
        *at++ = '\0';
    }
}

/* Copy the strings the child packed at `at` into the proxy's own store; values[i] point into it. */
static int keep_strings(Proxy *p, const char *at, const char **values, size_t n) {
    const char *in = at;
    size_t i, total = 0;
    char *out;
    for (i = 0; i < n; i++) {
        uint32_t len;
        memcpy(&len, in, 4);
        in += 4 + (len == UINT32_MAX ? 0 : len) + 1;
    }
    total = (size_t)(in - at);
    if (total > p->strings_size) {
        char *grown = (char *)realloc(p->strings, total);
        if (grown == NULL) return -1;
        p->strings = grown;
        p->strings_size = total;
    }
    memcpy(p->strings, at, total);
    out = p->strings;
    for (i = 0; i < n; i++) {
        uint32_t len;
        memcpy(&len, out, 4);
        out += 4;
        values[i] = len == UINT32_MAX ? NULL : out;
        out += (len == UINT32_MAX ? 0 : len) + 1;
    }
    return 0;
}

/* ---- the master's own entry points --------------------------------------------------------------------- */
/* Set up the next instantiation on this thread: the child program, the FMU's real binary, the timeout of each
 * call in seconds (0: none) and how long each side spins before it sleeps [us]. 0, or -1 for a path too long. */
VISIBLE int quadcosim_proxy_configure(const char *child, const char *library, double timeout_s, double spin_us) {
    memset(&pending, 0, sizeof pending);
    if (child == NULL || library == NULL || strlen(child) >= PATH_BYTES || strlen(library) >= PATH_BYTES) return -1;
    strcpy(pending.child, child);
    strcpy(pending.library, library);
    pending.timeout_s = timeout_s > 0.0 && isfinite(timeout_s) ? timeout_s : 0.0;
    pending.spin_us = spin_us > 0.0 && isfinite(spin_us) ? spin_us : 0.0;
    pending.set = 1;
    return 0;
}

/* How the child of `instance` ended during a call (NULL: of the last instantiation on this thread that
 * failed): FAULT_NONE (0) if it did not; else the kind, the signal/status/errno, the timeout and the function. */
VISIBLE int quadcosim_proxy_fault(void *instance, int *code, double *seconds, char *function, size_t size) {
    Proxy *p = proxy_of(instance);
    const Fault *f = instance == NULL ? &last_fault : (p != NULL ? &p->fault : NULL);
    if (f == NULL) return FAULT_NONE;
    if (code) *code = f->code;
    if (seconds) *seconds = f->seconds;
    if (function && size) snprintf(function, size, "%s", f->function);
    return f->kind;
}

/* 1 if the real binary of `instance` is a pythonfmu one (it exports finalizePythonInterpreter) */
VISIBLE int quadcosim_proxy_runs_python(void *instance) {
    Proxy *p = proxy_of(instance);
    return p != NULL && p->runs_python;
}

/* The master's plan for `instance`: after a doStep (after_step 1) or a setReal of after_vr[0..after_n) (after_step
 * 0) comes a getReal of get_vr[0..get_n), with no other call on the instance between; the child then runs that
 * getReal right after the call, and the proxy answers the getReal from it (one round trip saved). get_vr NULL:
 * forget every rule. 0, or -1 (no instance, too many rules, out of memory). */
VISIBLE int quadcosim_proxy_prefetch(void *instance, int after_step, const unsigned *after_vr, size_t after_n,
                                     const unsigned *get_vr, size_t get_n) {
    Proxy *p = proxy_of(instance);
    Rule *r;
    int i;
    if (p == NULL) return -1;
    if (get_vr == NULL) {
        for (i = 0; i < p->n_rules; i++) free(p->rules[i].trigger_vr), free(p->rules[i].get_vr);
        p->n_rules = 0;
        p->rules_off = 0;
        p->prefetched = 0;
        deliver_held(p);
        return 0;
    }
    if (p->n_rules == MAX_RULES || get_n == 0) return -1;
    r = &p->rules[p->n_rules];
    memset(r, 0, sizeof *r);
    r->trigger = after_step ? (p->fmi_version == 3 ? F3_DO_STEP : F2_DO_STEP)
                            : (p->fmi_version == 3 ? F3_SET_FLOAT64 : F2_SET_REAL);
    r->trigger_n = after_step ? 0 : after_n;
    r->get_n = get_n;
    r->trigger_vr = (unsigned *)malloc(4 * (r->trigger_n ? r->trigger_n : 1));
    r->get_vr = (unsigned *)malloc(4 * get_n);
    if (r->trigger_vr == NULL || r->get_vr == NULL) {
        free(r->trigger_vr), free(r->get_vr);
        return -1;
    }
    if (r->trigger_n) memcpy(r->trigger_vr, after_vr, 4 * r->trigger_n);
    memcpy(r->get_vr, get_vr, 4 * get_n);
    p->n_rules++;
    return 0;
}

/* The process id of the child of `instance` (0 when it has ended) */
VISIBLE long quadcosim_proxy_pid(void *instance) {
    Proxy *p = proxy_of(instance);
    return p != NULL ? (long)p->pid : 0;
}

/* ---- instantiation ------------------------------------------------------------------------------------- */
static Proxy *start(int fmi_version, char *why, size_t why_size) {
    Config cfg = pending;
    Proxy *p;
    memset(&pending, 0, sizeof pending);
    memset(&last_fault, 0, sizeof last_fault);
    if (!cfg.set) {
        snprintf(why, why_size, "the proxy FMU binary was not configured (quadcosim_proxy_configure)");
        return NULL;
    }
    p = (Proxy *)calloc(1, sizeof *p);
    if (p == NULL) {
        snprintf(why, why_size, "out of memory");
        return NULL;
    }
    p->magic = PROXY_MAGIC;
    p->fmi_version = fmi_version;
    p->pidfd = p->shm_fd = p->lifeline_fd = -1;
    p->timeout_s = cfg.timeout_s;
    p->spin_s = cfg.spin_us * 1e-6;
    if (spawn_child(p, &cfg, why, why_size) != 0) {
        last_fault.kind = FAULT_START;
        last_fault.code = errno;
        snprintf(last_fault.function, sizeof last_fault.function, "%s",
                 fmi_version == 3 ? "fmi3InstantiateCoSimulation" : "fmi2Instantiate");
        reap(p, 0.0, -1, 0);
        release(p);
        return NULL;
    }
    return p;
}

/* After the instantiation call: the proxy, or NULL (the reason logged or recorded as this thread's fault). */
static Proxy *started(Proxy *p, int ok) {
    if (ok != 0) {
        last_fault = p->fault;
        release(p);
        return NULL;
    }
    if (p->h->handle[0] == 0) { /* the real instantiation returned NULL, or the binary cannot run here */
        if (p->h->text[0]) {
            if (p->fmi_version == 3 && p->logger3 != NULL)
                p->logger3(p->environment3, fmi3Error, "logStatusError", p->h->text);
            else if (p->fmi_version == 2 && p->logger2 != NULL)
                p->logger2(p->environment2, NULL, fmi2Error, "logStatusError", p->h->text);
        }
        reap(p, FREE_TIMEOUT_S, -1, 0); /* the child ends by itself */
        release(p);
        return NULL;
    }
    p->child_instance = p->h->handle[0];
    p->runs_python = p->h->runs_python;
    return p;
}

static double start_timeout(const Proxy *p) {
    return p->timeout_s == 0.0 || p->timeout_s > START_TIMEOUT_S ? p->timeout_s : START_TIMEOUT_S;
}

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn) {
    char why[TEXT_BYTES];
    const char *strings[3] = {instanceName, fmuGUID, fmuResourceLocation};
    Proxy *p = start(2, why, sizeof why);
    char *at;
    if (p == NULL) {
        if (functions != NULL && functions->logger != NULL)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", why);
        return NULL;
    }
    if (functions != NULL) {
        p->logger2 = functions->logger;
        p->environment2 = functions->componentEnvironment;
    }
    at = need(p, strings_bytes(strings, 3));
    if (at == NULL) {
        reap(p, 0.0, -1, 0);
        release(p);
        return NULL;
    }
    pack_strings(at, strings, 3);
    p->h->n[0] = (uint64_t)fmuType;
    p->h->flags = (visible ? 1 : 0) | (loggingOn ? 2 : 0);
    return started(p, call_with(p, F2_INSTANTIATE, start_timeout(p)));
}

FMI3_Export fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference requiredIntermediateVariables[], size_t nRequiredIntermediateVariables,
    fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
    fmi3IntermediateUpdateCallback intermediateUpdate) {
    char why[TEXT_BYTES];
    const char *strings[3] = {instanceName, instantiationToken, resourcePath};
    Proxy *p = start(3, why, sizeof why);
    size_t text_bytes = strings_bytes(strings, 3);
    char *at;
    if (p == NULL) {
        if (logMessage != NULL) logMessage(instanceEnvironment, fmi3Error, "logStatusError", why);
        return NULL;
    }
    p->logger3 = logMessage;
    p->environment3 = instanceEnvironment;
    at = need(p, align8(text_bytes) + 4 * nRequiredIntermediateVariables);
    if (at == NULL) {
        reap(p, 0.0, -1, 0);
        release(p);
        return NULL;
    }
    pack_strings(at, strings, 3);
    if (nRequiredIntermediateVariables)
        memcpy(at + align8(text_bytes), requiredIntermediateVariables, 4 * nRequiredIntermediateVariables);
    p->h->n[0] = nRequiredIntermediateVariables;
    p->h->flags = (visible ? 1 : 0) | (loggingOn ? 2 : 0) | (eventModeUsed ? 4 : 0) | (earlyReturnAllowed ? 8 : 0) |
                  (intermediateUpdate ? 16 : 0) | (logMessage ? 32 : 0);
    return started(p, call_with(p, F3_INSTANTIATE, start_timeout(p)));
}

static void free_instance(void *c, int function) {
    Proxy *p = proxy_of(c);
    if (p == NULL) return;
    if (!p->dead && p->worst < FATAL) {
        double timeout = p->timeout_s == 0.0 || p->timeout_s > FREE_TIMEOUT_S ? p->timeout_s : FREE_TIMEOUT_S;
        if (call_with(p, function, timeout) == 0) reap(p, FREE_TIMEOUT_S, -1, 0); /* it ends by itself */
    }
    reap(p, 0.0, -1, 0); /* after Fatal or a fault: killed (FMI forbids any further call), or reaped */
    release(p);
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) { free_instance(c, F2_FREE_INSTANCE); }
FMI3_Export void fmi3FreeInstance(fmi3Instance instance) { free_instance(instance, F3_FREE_INSTANCE); }

static int debug_logging(void *c, int function, int on, size_t n, const char *const categories[]) {
    Proxy *p = proxy_of(c);
    char *at;
    USABLE(p);
    at = need(p, strings_bytes(categories, n));
    if (at == NULL) return 3;
    pack_strings(at, categories, n);
    p->h->n[0] = n;
    p->h->flags = on ? 1 : 0;
    return finish(p, call(p, function));
}

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[]) {
    return (fmi2Status)debug_logging(c, F2_SET_DEBUG_LOGGING, loggingOn, nCategories, categories);
}

FMI3_Export fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                                           const fmi3String categories[]) {
    return (fmi3Status)debug_logging(instance, F3_SET_DEBUG_LOGGING, loggingOn, nCategories, categories);
}

/* ---- calls with an instance only, and the typed getters and setters ------------------------------------ */
static int instance_only(void *c, int function) {
    Proxy *p = proxy_of(c);
    USABLE(p);
    return finish(p, call(p, function));
}

#define INSTANCE_ONLY2(name, id) \
    FMI2_Export fmi2Status name(fmi2Component c) { return (fmi2Status)instance_only(c, id); }
#define INSTANCE_ONLY3(name, id) \
    FMI3_Export fmi3Status name(fmi3Instance c) { return (fmi3Status)instance_only(c, id); }
INSTANCE_ONLY2(fmi2EnterInitializationMode, F2_ENTER_INIT)
INSTANCE_ONLY2(fmi2ExitInitializationMode, F2_EXIT_INIT)
INSTANCE_ONLY2(fmi2Terminate, F2_TERMINATE)
INSTANCE_ONLY2(fmi2Reset, F2_RESET)
INSTANCE_ONLY2(fmi2CancelStep, F2_CANCEL_STEP)
INSTANCE_ONLY3(fmi3ExitInitializationMode, F3_EXIT_INIT)
INSTANCE_ONLY3(fmi3EnterEventMode, F3_ENTER_EVENT_MODE)
INSTANCE_ONLY3(fmi3Terminate, F3_TERMINATE)
INSTANCE_ONLY3(fmi3Reset, F3_RESET)
INSTANCE_ONLY3(fmi3EnterConfigurationMode, F3_ENTER_CONFIGURATION_MODE)
INSTANCE_ONLY3(fmi3ExitConfigurationMode, F3_EXIT_CONFIGURATION_MODE)
INSTANCE_ONLY3(fmi3EvaluateDiscreteStates, F3_EVALUATE_DISCRETE_STATES)
INSTANCE_ONLY3(fmi3EnterStepMode, F3_ENTER_STEP_MODE)

/* values[] travel both ways for a getter too: what the FMU leaves unwritten (after an error) stays as it was */
static int typed(void *c, int function, const unsigned *vr, size_t nvr, void *values, size_t n_values, size_t size,
                 int out) {
    Proxy *p = proxy_of(c);
    size_t at = align8(nvr * 4), bytes = n_values * size;
    char *base;
    int ok;
    USABLE(p);
    if (p->prefetched && (function == F2_GET_REAL || function == F3_GET_FLOAT64)) {
        const Rule *r = &p->rules[p->prefetched - 1];
        if (r->get_n == nvr && n_values == nvr && (nvr == 0 || memcmp(r->get_vr, vr, 4 * nvr) == 0)) {
            p->prefetched = 0; /* the child ran this very call already: its answer, and its messages now */
            deliver_held(p);
            if (bytes && p->prefetch_status <= 1)
                memcpy(values, payload(p) + p->prefetch_offset + align8(4 * nvr), bytes);
            return finish_status(p, p->prefetch_status);
        }
    }
    base = need(p, at + bytes);
    if (base == NULL) return 3;
    if (nvr) memcpy(base, vr, nvr * 4);
    if (bytes) memcpy(base + at, values, bytes);
    p->h->n[0] = nvr;
    p->h->n[1] = n_values;
    if (function == F2_SET_REAL || function == F3_SET_FLOAT64) arm(p, function, vr, nvr, at + bytes);
    ok = call(p, function);
    if (ok == 0 && out && bytes) memcpy(values, payload(p) + at, bytes);
    return finish(p, ok);
}

#define GET2(name, id, type) \
    FMI2_Export fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, type value[]) { \
        return (fmi2Status)typed(c, id, vr, nvr, value, nvr, sizeof(type), 1); }
#define SET2(name, id, type) \
    FMI2_Export fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const type value[]) { \
        return (fmi2Status)typed(c, id, vr, nvr, (void *)value, nvr, sizeof(type), 0); }
GET2(fmi2GetReal, F2_GET_REAL, fmi2Real)
GET2(fmi2GetInteger, F2_GET_INTEGER, fmi2Integer)
GET2(fmi2GetBoolean, F2_GET_BOOLEAN, fmi2Boolean)
SET2(fmi2SetReal, F2_SET_REAL, fmi2Real)
SET2(fmi2SetInteger, F2_SET_INTEGER, fmi2Integer)
SET2(fmi2SetBoolean, F2_SET_BOOLEAN, fmi2Boolean)

#define GET3(type, id) \
    FMI3_Export fmi3Status fmi3Get##type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                                         fmi3##type values[], size_t nValues) { \
        return (fmi3Status)typed(c, id, vr, nvr, values, nValues, sizeof(fmi3##type), 1); }
#define SET3(type, id) \
    FMI3_Export fmi3Status fmi3Set##type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                                         const fmi3##type values[], size_t nValues) { \
        return (fmi3Status)typed(c, id, vr, nvr, (void *)values, nValues, sizeof(fmi3##type), 0); }
GET3(Float32, F3_GET_FLOAT32)
GET3(Float64, F3_GET_FLOAT64)
GET3(Int8, F3_GET_INT8)
GET3(UInt8, F3_GET_UINT8)
GET3(Int16, F3_GET_INT16)
GET3(UInt16, F3_GET_UINT16)
GET3(Int32, F3_GET_INT32)
GET3(UInt32, F3_GET_UINT32)
GET3(Int64, F3_GET_INT64)
GET3(UInt64, F3_GET_UINT64)
GET3(Boolean, F3_GET_BOOLEAN)
SET3(Float32, F3_SET_FLOAT32)
SET3(Float64, F3_SET_FLOAT64)
SET3(Int8, F3_SET_INT8)
SET3(UInt8, F3_SET_UINT8)
SET3(Int16, F3_SET_INT16)
SET3(UInt16, F3_SET_UINT16)
SET3(Int32, F3_SET_INT32)
SET3(UInt32, F3_SET_UINT32)
SET3(Int64, F3_SET_INT64)
SET3(UInt64, F3_SET_UINT64)
SET3(Boolean, F3_SET_BOOLEAN)

/* ---- strings and binaries ------------------------------------------------------------------------------ */
static int get_strings(void *c, int function, const unsigned *vr, size_t nvr, const char **values, size_t n) {
    Proxy *p = proxy_of(c);
    size_t at = align8(nvr * 4);
    char *base;
    int ok;
    USABLE(p);
    base = need(p, at);
    if (base == NULL) return 3;
    if (nvr) memcpy(base, vr, nvr * 4);
    p->h->n[0] = nvr;
    p->h->n[1] = n;
    ok = call(p, function);
    if (ok == 0 && p->h->n[2] && keep_strings(p, payload(p) + at, values, n) != 0) return 3;
    return finish(p, ok);
}

static int set_strings(void *c, int function, const unsigned *vr, size_t nvr, const char *const *values, size_t n) {
    Proxy *p = proxy_of(c);
    size_t at = align8(nvr * 4);
    char *base;
    USABLE(p);
    base = need(p, at + strings_bytes(values, n));
    if (base == NULL) return 3;
    if (nvr) memcpy(base, vr, nvr * 4);
    pack_strings(base + at, values, n);
    p->h->n[0] = nvr;
    p->h->n[1] = n;
    return finish(p, call(p, function));
}

FMI2_Export fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    return (fmi2Status)get_strings(c, F2_GET_STRING, vr, nvr, value, nvr);
}
FMI2_Export fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                     const fmi2String value[]) {
    return (fmi2Status)set_strings(c, F2_SET_STRING, vr, nvr, value, nvr);
}
FMI3_Export fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                                     size_t nValues) {
    return (fmi3Status)get_strings(c, F3_GET_STRING, vr, nvr, values, nValues);
}
FMI3_Export fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                     const fmi3String values[], size_t nValues) {
    return (fmi3Status)set_strings(c, F3_SET_STRING, vr, nvr, values, nValues);
}

FMI3_Export fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                                     fmi3Binary values[], size_t nValues) {
    Proxy *p = proxy_of(c);
    size_t at = align8(nvr * 4), i, total;
    const char *in;
    char *base;
    int ok;
    USABLE(p);
    base = need(p, at);
    if (base == NULL) return fmi3Error;
    if (nvr) memcpy(base, vr, nvr * 4);
    p->h->n[0] = nvr;
    p->h->n[1] = nValues;
    ok = call(p, F3_GET_BINARY);
    if (ok == 0 && p->h->n[2]) {
        in = payload(p) + at;
        for (i = 0, total = 0; i < nValues; i++) {
            uint64_t size;
            memcpy(&size, in + total, 8);
            total += 8 + (size == UINT64_MAX ? 0 : align8((size_t)size));
        }
        if (total > p->strings_size) {
            char *grown = (char *)realloc(p->strings, total);
            if (grown == NULL) return fmi3Error;
            p->strings = grown;
            p->strings_size = total;
        }
        memcpy(p->strings, in, total);
        for (i = 0, total = 0; i < nValues; i++) {
            uint64_t size;
            memcpy(&size, p->strings + total, 8);
            valueSizes[i] = size == UINT64_MAX ? 0 : (size_t)size;
            values[i] = size == UINT64_MAX ? NULL : (fmi3Binary)(p->strings + total + 8);
            total += 8 + (size == UINT64_MAX ? 0 : align8((size_t)size));
        }
    }
    return (fmi3Status)finish(p, ok);
}

FMI3_Export fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                     const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    Proxy *p = proxy_of(c);
    size_t at = align8(nvr * 4), i, bytes = 0;
    char *base, *out;
    USABLE(p);
    for (i = 0; i < nValues; i++) bytes += 8 + (values[i] ? align8(valueSizes[i]) : 0);
    base = need(p, at + bytes);
    if (base == NULL) return fmi3Error;
    if (nvr) memcpy(base, vr, nvr * 4);
    for (i = 0, out = base + at; i < nValues; i++) {
        uint64_t size = values[i] ? (uint64_t)valueSizes[i] : UINT64_MAX;
        memcpy(out, &size, 8);
        out += 8;
        if (values[i]) memcpy(out, values[i], valueSizes[i]), out += align8(valueSizes[i]);
    }
    p->h->n[0] = nvr;
    p->h->n[1] = nValues;
    return (fmi3Status)finish(p, call(p, F3_SET_BINARY));
}

/* ---- FMU states: handles of the child's states, bytes through the payload ----------------------------- */
static int state_handle(void *c, int function, void **state) {
    Proxy *p = proxy_of(c);
    int ok;
    USABLE(p);
    p->h->handle[1] = (uint64_t)(uintptr_t)*state;
    ok = call(p, function);
    if (ok == 0) *state = (void *)(uintptr_t)p->h->handle[1];
    return finish(p, ok);
}

static int set_state(void *c, int function, void *state) {
    Proxy *p = proxy_of(c);
    USABLE(p);
    p->h->handle[1] = (uint64_t)(uintptr_t)state;
    return finish(p, call(p, function));
}

static int state_size(void *c, int function, void *state, size_t *size) {
    Proxy *p = proxy_of(c);
    int ok;
    USABLE(p);
    p->h->handle[1] = (uint64_t)(uintptr_t)state;
    p->h->n[0] = *size;
    ok = call(p, function);
    if (ok == 0) *size = (size_t)p->h->n[0];
    return finish(p, ok);
}

static int serialize(void *c, int function, void *state, char *bytes, size_t size) {
    Proxy *p = proxy_of(c);
    int ok;
    USABLE(p);
    if (need(p, size) == NULL) return 3;
    if (size) memcpy(payload(p), bytes, size);
    p->h->handle[1] = (uint64_t)(uintptr_t)state;
    p->h->n[0] = size;
    ok = call(p, function);
    if (ok == 0 && size) memcpy(bytes, payload(p), size);
    return finish(p, ok);
}

static int deserialize(void *c, int function, const char *bytes, size_t size, void **state) {
    Proxy *p = proxy_of(c);
    int ok;
    USABLE(p);
    if (need(p, size) == NULL) return 3;
    if (size) memcpy(payload(p), bytes, size);
    p->h->handle[1] = (uint64_t)(uintptr_t)*state;
    p->h->n[0] = size;
    ok = call(p, function);
    if (ok == 0) *state = (void *)(uintptr_t)p->h->handle[1];
    return finish(p, ok);
}

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    return (fmi2Status)state_handle(c, F2_GET_STATE, state);
}
FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    return (fmi2Status)set_state(c, F2_SET_STATE, state);
}
FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    return (fmi2Status)state_handle(c, F2_FREE_STATE, state);
}
FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    return (fmi2Status)state_size(c, F2_STATE_SIZE, state, size);
}
FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    return (fmi2Status)serialize(c, F2_SERIALIZE, state, bytes, size);
}
FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                               fmi2FMUstate *state) {
    return (fmi2Status)deserialize(c, F2_DESERIALIZE, bytes, size, state);
}
FMI3_Export fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    return (fmi3Status)state_handle(c, F3_GET_STATE, state);
}
FMI3_Export fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    return (fmi3Status)set_state(c, F3_SET_STATE, state);
}
FMI3_Export fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    return (fmi3Status)state_handle(c, F3_FREE_STATE, state);
}
FMI3_Export fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
    return (fmi3Status)state_size(c, F3_STATE_SIZE, state, size);
}
FMI3_Export fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    return (fmi3Status)serialize(c, F3_SERIALIZE, state, (char *)bytes, size);
}
FMI3_Export fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte bytes[], size_t size,
                                               fmi3FMUState *state) {
    return (fmi3Status)deserialize(c, F3_DESERIALIZE, (const char *)bytes, size, state);
}

/* ---- stepping, setup, derivatives, statuses ------------------------------------------------------------ */
FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Proxy *p = proxy_of(c);
    USABLE(p);
    p->h->flags = (toleranceDefined ? 1 : 0) | (stopTimeDefined ? 2 : 0);
    p->h->d[0] = tolerance, p->h->d[1] = startTime, p->h->d[2] = stopTime;
    return (fmi2Status)finish(p, call(p, F2_SETUP_EXPERIMENT));
}

FMI3_Export fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                                   fmi3Float64 startTime, fmi3Boolean stopTimeDefined,
                                                   fmi3Float64 stopTime) {
    Proxy *p = proxy_of(c);
    USABLE(p);
    p->h->flags = (toleranceDefined ? 1 : 0) | (stopTimeDefined ? 2 : 0);
    p->h->d[0] = tolerance, p->h->d[1] = startTime, p->h->d[2] = stopTime;
    return (fmi3Status)finish(p, call(p, F3_ENTER_INIT));
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Proxy *p = proxy_of(c);
    USABLE(p);
    p->h->d[0] = currentCommunicationPoint, p->h->d[1] = communicationStepSize;
    p->h->flags = noSetFMUStatePriorToCurrentPoint ? 1 : 0;
    arm(p, F2_DO_STEP, NULL, 0, 0);
    return (fmi2Status)finish(p, call(p, F2_DO_STEP));
}

FMI3_Export fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                                  fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                  fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                                  fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Proxy *p = proxy_of(c);
    int ok;
    USABLE(p);
    p->h->d[0] = currentCommunicationPoint, p->h->d[1] = communicationStepSize;
    p->h->d[2] = lastSuccessfulTime ? *lastSuccessfulTime : 0.0;
    p->h->flags = (noSetFMUStatePriorToCurrentPoint ? 1 : 0) | (eventHandlingNeeded && *eventHandlingNeeded ? 2 : 0) |
                  (terminateSimulation && *terminateSimulation ? 4 : 0) | (earlyReturn && *earlyReturn ? 8 : 0);
    arm(p, F3_DO_STEP, NULL, 0, 0);
    ok = call(p, F3_DO_STEP);
    if (ok == 0) {
        if (eventHandlingNeeded) *eventHandlingNeeded = (p->h->flags & 2) != 0;
        if (terminateSimulation) *terminateSimulation = (p->h->flags & 4) != 0;
        if (earlyReturn) *earlyReturn = (p->h->flags & 8) != 0;
        if (lastSuccessfulTime) *lastSuccessfulTime = p->h->d[2];
    }
    return (fmi3Status)finish(p, ok);
}

FMI3_Export fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                                fmi3Boolean *terminateSimulation,
                                                fmi3Boolean *nominalsOfContinuousStatesChanged,
                                                fmi3Boolean *valuesOfContinuousStatesChanged,
                                                fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    Proxy *p = proxy_of(c);
    fmi3Boolean *b[5] = {discreteStatesNeedUpdate, terminateSimulation, nominalsOfContinuousStatesChanged,
                         valuesOfContinuousStatesChanged, nextEventTimeDefined};
    int i, ok;
    USABLE(p);
    p->h->flags = 0;
    for (i = 0; i < 5; i++) p->h->flags |= b[i] && *b[i] ? (1 << i) : 0;
    p->h->d[0] = nextEventTime ? *nextEventTime : 0.0;
    ok = call(p, F3_UPDATE_DISCRETE_STATES);
    if (ok == 0) {
        for (i = 0; i < 5; i++)
            if (b[i]) *b[i] = (p->h->flags >> i) & 1;
        if (nextEventTime) *nextEventTime = p->h->d[0];
    }
    return (fmi3Status)finish(p, ok);
}

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    Proxy *p = proxy_of(c);
    size_t a = align8(4 * nUnknown), b = align8(4 * nKnown);
    char *base;
    int ok;
    USABLE(p);
    base = need(p, a + b + 8 * nKnown + 8 * nUnknown);
    if (base == NULL) return fmi2Error;
    if (nUnknown) memcpy(base, vUnknown_ref, 4 * nUnknown), memcpy(base + a + b + 8 * nKnown, dvUnknown, 8 * nUnknown);
    if (nKnown) memcpy(base + a, vKnown_ref, 4 * nKnown), memcpy(base + a + b, dvKnown, 8 * nKnown);
    p->h->n[0] = nUnknown, p->h->n[1] = nKnown;
    ok = call(p, F2_DIRECTIONAL_DERIVATIVE);
    if (ok == 0 && nUnknown) memcpy(dvUnknown, payload(p) + a + b + 8 * nKnown, 8 * nUnknown);
    return (fmi2Status)finish(p, ok);
}

FMI3_Export fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    Proxy *p = proxy_of(c);
    size_t a = align8(4 * nUnknowns), b = align8(4 * nKnowns);
    char *base;
    int ok;
    USABLE(p);
    base = need(p, a + b + 8 * nSeed + 8 * nSensitivity);
    if (base == NULL) return fmi3Error;
    if (nUnknowns) memcpy(base, unknowns, 4 * nUnknowns);
    if (nKnowns) memcpy(base + a, knowns, 4 * nKnowns);
    if (nSeed) memcpy(base + a + b, seed, 8 * nSeed);
    if (nSensitivity) memcpy(base + a + b + 8 * nSeed, sensitivity, 8 * nSensitivity);
    p->h->n[0] = nUnknowns, p->h->n[1] = nKnowns, p->h->n[2] = nSeed, p->h->n[3] = nSensitivity;
    ok = call(p, F3_DIRECTIONAL_DERIVATIVE);
    if (ok == 0 && nSensitivity) memcpy(sensitivity, payload(p) + a + b + 8 * nSeed, 8 * nSensitivity);
    return (fmi3Status)finish(p, ok);
}

static int derivatives(void *c, int function, const unsigned *vr, size_t nvr, const int *order, double *values,
                       size_t n_values, int out) {
    Proxy *p = proxy_of(c);
    size_t a = align8(4 * nvr);
    char *base;
    int ok;
    USABLE(p);
    base = need(p, 2 * a + 8 * n_values);
    if (base == NULL) return 3;
    if (nvr) memcpy(base, vr, 4 * nvr), memcpy(base + a, order, 4 * nvr);
    if (n_values) memcpy(base + 2 * a, values, 8 * n_values);
    p->h->n[0] = nvr, p->h->n[1] = n_values;
    ok = call(p, function);
    if (ok == 0 && out && n_values) memcpy(values, payload(p) + 2 * a, 8 * n_values);
    return finish(p, ok);
}

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[]) {
    return (fmi2Status)derivatives(c, F2_SET_INPUT_DERIVATIVES, vr, nvr, order, (double *)value, nvr, 0);
}
FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[]) {
    return (fmi2Status)derivatives(c, F2_GET_OUTPUT_DERIVATIVES, vr, nvr, order, value, nvr, 1);
}
FMI3_Export fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                                const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    return (fmi3Status)derivatives(c, F3_GET_OUTPUT_DERIVATIVES, vr, nvr, orders, values, nValues, 1);
}

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    Proxy *p = proxy_of(c);
    int ok;
    USABLE(p);
    p->h->n[0] = (uint64_t)s, p->h->n[1] = (uint64_t)*value;
    ok = call(p, F2_GET_STATUS);
    if (ok == 0) *value = (fmi2Status)p->h->n[1];
    return (fmi2Status)finish(p, ok);
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Proxy *p = proxy_of(c);
    int ok;
    USABLE(p);
    p->h->n[0] = (uint64_t)s, p->h->d[0] = *value;
    ok = call(p, F2_GET_REAL_STATUS);
    if (ok == 0) *value = p->h->d[0];
    return (fmi2Status)finish(p, ok);
}

static int int_status(void *c, int function, int s, int *value) {
    Proxy *p = proxy_of(c);
    int ok;
    USABLE(p);
    p->h->n[0] = (uint64_t)s, p->h->n[1] = (uint64_t)(int64_t)*value;
    ok = call(p, function);
    if (ok == 0) *value = (int)(int64_t)p->h->n[1];
    return finish(p, ok);
}

FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    return (fmi2Status)int_status(c, F2_GET_INTEGER_STATUS, s, value);
}
FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    return (fmi2Status)int_status(c, F2_GET_BOOLEAN_STATUS, s, value);
}

FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    Proxy *p = proxy_of(c);
    int ok;
    USABLE(p);
    p->h->n[0] = (uint64_t)s;
    ok = call(p, F2_GET_STRING_STATUS);
    if (ok == 0 && p->h->flags) {
        snprintf(p->status_string, sizeof p->status_string, "%s", p->h->text);
        *value = p->status_string;
    } else if (ok == 0) {
        *value = NULL;
    }
    return (fmi2Status)finish(p, ok);
}

/* ---- what an isolated co-simulation FMU is not asked through the proxy ---------------------------------
 * fmpy binds these when it loads an FMU; the master runs co-simulation without event mode, clocks or model
 * exchange, so they are refused here with a message (the real binary is not called). */
static int not_forwarded(void *c, const char *function) {
    Proxy *p = proxy_of(c);
    char text[256];
    if (p == NULL) return fmi3Error;
    snprintf(text, sizeof text, "%s is not forwarded to an isolated FMU (the master runs co-simulation without "
                                "event mode, clocks or model exchange)", function);
    if (p->logger3 != NULL) p->logger3(p->environment3, fmi3Error, "logStatusError", text);
    return fmi3Error;
}

FMI3_Export const char *fmi3GetVersion(void) { return fmi3Version; }

FMI3_Export fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                                      fmi3String resourcePath, fmi3Boolean visible,
                                                      fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                                      fmi3LogMessageCallback logMessage) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "model exchange is not isolated");
    return NULL;
}

FMI3_Export fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
    fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
    fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "scheduled execution is not isolated");
    return NULL;
}

FMI3_Export fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr, (void)nvr, (void)values;
    return (fmi3Status)not_forwarded(c, "fmi3GetClock");
}
FMI3_Export fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Clock values[]) {
    (void)vr, (void)nvr, (void)values;
    return (fmi3Status)not_forwarded(c, "fmi3SetClock");
}
FMI3_Export fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                                           size_t *nDependencies) {
    (void)valueReference, (void)nDependencies;
    return (fmi3Status)not_forwarded(c, "fmi3GetNumberOfVariableDependencies");
}
FMI3_Export fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                                   size_t elementIndicesOfDependent[],
                                                   fmi3ValueReference independents[],
                                                   size_t elementIndicesOfIndependents[],
                                                   fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return (fmi3Status)not_forwarded(c, "fmi3GetVariableDependencies");
}
FMI3_Export fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                                const fmi3ValueReference knowns[], size_t nKnowns,
                                                const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                                size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return (fmi3Status)not_forwarded(c, "fmi3GetAdjointDerivative");
}
FMI3_Export fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                              fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    return (fmi3Status)not_forwarded(c, "fmi3GetIntervalDecimal");
}

FMI3_Export fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                               fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                               fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    return (fmi3Status)not_forwarded(c, "fmi3GetIntervalFraction");
}
FMI3_Export fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                           fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return (fmi3Status)not_forwarded(c, "fmi3GetShiftDecimal");
}
FMI3_Export fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                            fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return (fmi3Status)not_forwarded(c, "fmi3GetShiftFraction");
}
FMI3_Export fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                              const fmi3Float64 intervals[]) {
    (void)vr, (void)nvr, (void)intervals;
    return (fmi3Status)not_forwarded(c, "fmi3SetIntervalDecimal");
}
FMI3_Export fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                               const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return (fmi3Status)not_forwarded(c, "fmi3SetIntervalFraction");
}
FMI3_Export fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                           const fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return (fmi3Status)not_forwarded(c, "fmi3SetShiftDecimal");
}
FMI3_Export fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                            const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return (fmi3Status)not_forwarded(c, "fmi3SetShiftFraction");
}
FMI3_Export fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    return (fmi3Status)not_forwarded(c, "fmi3EnterContinuousTimeMode");
}
FMI3_Export fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                                   fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return (fmi3Status)not_forwarded(c, "fmi3CompletedIntegratorStep");
}
FMI3_Export fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    (void)time;
    return (fmi3Status)not_forwarded(c, "fmi3SetTime");
}
FMI3_Export fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[],
                                               size_t nContinuousStates) {
    (void)continuousStates, (void)nContinuousStates;
    return (fmi3Status)not_forwarded(c, "fmi3SetContinuousStates");
}
FMI3_Export fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[],
                                                         size_t nContinuousStates) {
    (void)derivatives, (void)nContinuousStates;
    return (fmi3Status)not_forwarded(c, "fmi3GetContinuousStateDerivatives");
}
FMI3_Export fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators, (void)nEventIndicators;
    return (fmi3Status)not_forwarded(c, "fmi3GetEventIndicators");
}
FMI3_Export fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[],
                                               size_t nContinuousStates) {
    (void)continuousStates, (void)nContinuousStates;
    return (fmi3Status)not_forwarded(c, "fmi3GetContinuousStates");
}
FMI3_Export fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[],
                                                         size_t nContinuousStates) {
    (void)nominals, (void)nContinuousStates;
    return (fmi3Status)not_forwarded(c, "fmi3GetNominalsOfContinuousStates");
}
FMI3_Export fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators) {
    (void)nEventIndicators;
    return (fmi3Status)not_forwarded(c, "fmi3GetNumberOfEventIndicators");
}
FMI3_Export fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates) {
    (void)nContinuousStates;
    return (fmi3Status)not_forwarded(c, "fmi3GetNumberOfContinuousStates");
}
FMI3_Export fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                                  fmi3Float64 activationTime) {
    (void)clockReference, (void)activationTime;
    return (fmi3Status)not_forwarded(c, "fmi3ActivateModelPartition");
}
