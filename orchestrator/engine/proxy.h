/* Process isolation of FMUs: what the proxy FMU binary (proxy.c, loaded by the master in place of an FMU's
 * binary) and its child (proxy_child.c, one process per isolated instance, which loads the real binary) share.
 *
 * One instance, one child, one channel: a memfd mapped by both (no name in /dev/shm: it is gone with the last
 * process that maps it) and one pipe. The memfd holds the Header (the call, its scalar arguments and results),
 * the log area (the FMU's messages of the call) and the payload (value references, values, strings,
 * serialized states); either side may grow the memfd (Header.size) and the other remaps before reading.
 * A call: the master writes its arguments and stores Header.request = its number; the child runs the call and
 * stores Header.reply = the number. A side that waits may spin a few microseconds on the number (off by
 * default: on a loaded machine spinning steals the core the other side needs), then sleeps on it as a futex,
 * saying so in Header.*_asleep so that the other side wakes it (one futex call each way, the fewest system
 * calls a wake-up can take). The master sleeps in slices of SLICE_S and looks at the child between them: a
 * child that crashed, exited or was killed is seen within a slice, and a call past the step timeout is ended.
 * The pipe is the child's lifeline: the master holds its write end, and the child's watcher thread ends the
 * child when it closes (the master died), even while the FMU is stuck in a call.
 */
#ifndef QUADCOSIM_PROXY_H
#define QUADCOSIM_PROXY_H

#define _GNU_SOURCE
#include <errno.h>
#include <linux/futex.h>
#include <poll.h>
#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#define PROXY_MAGIC 0x71637078u /* "qcpx" */
#define PROXY_PROTOCOL 1
#define HEADER_BYTES 4096u
#define LOG_BYTES 65536u
#define PAYLOAD_OFFSET (HEADER_BYTES + LOG_BYTES)
#define INITIAL_BYTES (PAYLOAD_OFFSET + 65536u)
#define TEXT_BYTES 2048u
#define SLICE_S 0.02 /* the master looks at its child at least this often while it waits */
/* the file descriptors the child is given (fixed numbers: proxy.c moves them there) */
#define CHILD_SHM_FD 3
#define CHILD_LIFELINE_FD 4

/* The functions forwarded to the child: FUNCTION(id, name, kind, element size). The child looks each name up in
 * the real binary; `kind` says how the arguments travel. */
enum {
    K_SPECIAL,  /* its own code on both sides */
    K_INSTANCE, /* status f(instance) */
    K_GET2,     /* status f(instance, vr[], nvr, values[]) */
    K_SET2,     /* status f(instance, vr[], nvr, const values[]) */
    K_GET3,     /* status f(instance, vr[], nvr, values[], nValues) */
    K_SET3      /* status f(instance, vr[], nvr, const values[], nValues) */
};

#define PROXY_FUNCTIONS(FUNCTION)                                                  \
    FUNCTION(F_RESUME, "", K_SPECIAL, 0)                                          \
    FUNCTION(F2_INSTANTIATE, "fmi2Instantiate", K_SPECIAL, 0)                     \
    FUNCTION(F2_FREE_INSTANCE, "fmi2FreeInstance", K_SPECIAL, 0)                  \
    FUNCTION(F2_SET_DEBUG_LOGGING, "fmi2SetDebugLogging", K_SPECIAL, 0)           \
    FUNCTION(F2_SETUP_EXPERIMENT, "fmi2SetupExperiment", K_SPECIAL, 0)            \
    FUNCTION(F2_ENTER_INIT, "fmi2EnterInitializationMode", K_INSTANCE, 0)         \
    FUNCTION(F2_EXIT_INIT, "fmi2ExitInitializationMode", K_INSTANCE, 0)           \
    FUNCTION(F2_TERMINATE, "fmi2Terminate", K_INSTANCE, 0)                        \
    FUNCTION(F2_RESET, "fmi2Reset", K_INSTANCE, 0)                                \
    FUNCTION(F2_GET_REAL, "fmi2GetReal", K_GET2, 8)                               \
    FUNCTION(F2_GET_INTEGER, "fmi2GetInteger", K_GET2, 4)                         \
    FUNCTION(F2_GET_BOOLEAN, "fmi2GetBoolean", K_GET2, 4)                         \
    FUNCTION(F2_GET_STRING, "fmi2GetString", K_SPECIAL, 0)                        \
    FUNCTION(F2_SET_REAL, "fmi2SetReal", K_SET2, 8)                               \
    FUNCTION(F2_SET_INTEGER, "fmi2SetInteger", K_SET2, 4)                         \
    FUNCTION(F2_SET_BOOLEAN, "fmi2SetBoolean", K_SET2, 4)                         \
    FUNCTION(F2_SET_STRING, "fmi2SetString", K_SPECIAL, 0)                        \
    FUNCTION(F2_GET_STATE, "fmi2GetFMUstate", K_SPECIAL, 0)                       \
    FUNCTION(F2_SET_STATE, "fmi2SetFMUstate", K_SPECIAL, 0)                       \
    FUNCTION(F2_FREE_STATE, "fmi2FreeFMUstate", K_SPECIAL, 0)                     \
    FUNCTION(F2_STATE_SIZE, "fmi2SerializedFMUstateSize", K_SPECIAL, 0)           \
    FUNCTION(F2_SERIALIZE, "fmi2SerializeFMUstate", K_SPECIAL, 0)                 \
    FUNCTION(F2_DESERIALIZE, "fmi2DeSerializeFMUstate", K_SPECIAL, 0)             \
    FUNCTION(F2_DIRECTIONAL_DERIVATIVE, "fmi2GetDirectionalDerivative", K_SPECIAL, 0) \
    FUNCTION(F2_SET_INPUT_DERIVATIVES, "fmi2SetRealInputDerivatives", K_SPECIAL, 0) \
    FUNCTION(F2_GET_OUTPUT_DERIVATIVES, "fmi2GetRealOutputDerivatives", K_SPECIAL, 0) \
    FUNCTION(F2_DO_STEP, "fmi2DoStep", K_SPECIAL, 0)                              \
    FUNCTION(F2_CANCEL_STEP, "fmi2CancelStep", K_INSTANCE, 0)                     \
    FUNCTION(F2_GET_STATUS, "fmi2GetStatus", K_SPECIAL, 0)                        \
    FUNCTION(F2_GET_REAL_STATUS, "fmi2GetRealStatus", K_SPECIAL, 0)               \
    FUNCTION(F2_GET_INTEGER_STATUS, "fmi2GetIntegerStatus", K_SPECIAL, 0)         \
    FUNCTION(F2_GET_BOOLEAN_STATUS, "fmi2GetBooleanStatus", K_SPECIAL, 0)         \
    FUNCTION(F2_GET_STRING_STATUS, "fmi2GetStringStatus", K_SPECIAL, 0)           \
    FUNCTION(F3_INSTANTIATE, "fmi3InstantiateCoSimulation", K_SPECIAL, 0)         \
    FUNCTION(F3_FREE_INSTANCE, "fmi3FreeInstance", K_SPECIAL, 0)                  \
    FUNCTION(F3_SET_DEBUG_LOGGING, "fmi3SetDebugLogging", K_SPECIAL, 0)           \
    FUNCTION(F3_ENTER_INIT, "fmi3EnterInitializationMode", K_SPECIAL, 0)          \
    FUNCTION(F3_EXIT_INIT, "fmi3ExitInitializationMode", K_INSTANCE, 0)           \
    FUNCTION(F3_ENTER_EVENT_MODE, "fmi3EnterEventMode", K_INSTANCE, 0)            \
    FUNCTION(F3_TERMINATE, "fmi3Terminate", K_INSTANCE, 0)                        \
    FUNCTION(F3_RESET, "fmi3Reset", K_INSTANCE, 0)                                \
    FUNCTION(F3_ENTER_CONFIGURATION_MODE, "fmi3EnterConfigurationMode", K_INSTANCE, 0) \
    FUNCTION(F3_EXIT_CONFIGURATION_MODE, "fmi3ExitConfigurationMode", K_INSTANCE, 0) \
    FUNCTION(F3_EVALUATE_DISCRETE_STATES, "fmi3EvaluateDiscreteStates", K_INSTANCE, 0) \
    FUNCTION(F3_ENTER_STEP_MODE, "fmi3EnterStepMode", K_INSTANCE, 0)              \
    FUNCTION(F3_GET_FLOAT32, "fmi3GetFloat32", K_GET3, 4)                         \
    FUNCTION(F3_GET_FLOAT64, "fmi3GetFloat64", K_GET3, 8)                         \
    FUNCTION(F3_GET_INT8, "fmi3GetInt8", K_GET3, 1)                               \
    FUNCTION(F3_GET_UINT8, "fmi3GetUInt8", K_GET3, 1)                             \
    FUNCTION(F3_GET_INT16, "fmi3GetInt16", K_GET3, 2)                             \
    FUNCTION(F3_GET_UINT16, "fmi3GetUInt16", K_GET3, 2)                           \
    FUNCTION(F3_GET_INT32, "fmi3GetInt32", K_GET3, 4)                             \
    FUNCTION(F3_GET_UINT32, "fmi3GetUInt32", K_GET3, 4)                           \
    FUNCTION(F3_GET_INT64, "fmi3GetInt64", K_GET3, 8)                             \
    FUNCTION(F3_GET_UINT64, "fmi3GetUInt64", K_GET3, 8)                           \
    FUNCTION(F3_GET_BOOLEAN, "fmi3GetBoolean", K_GET3, sizeof(_Bool))             \
    FUNCTION(F3_SET_FLOAT32, "fmi3SetFloat32", K_SET3, 4)                         \
    FUNCTION(F3_SET_FLOAT64, "fmi3SetFloat64", K_SET3, 8)                         \
    FUNCTION(F3_SET_INT8, "fmi3SetInt8", K_SET3, 1)                               \
    FUNCTION(F3_SET_UINT8, "fmi3SetUInt8", K_SET3, 1)                             \
    FUNCTION(F3_SET_INT16, "fmi3SetInt16", K_SET3, 2)                             \
    FUNCTION(F3_SET_UINT16, "fmi3SetUInt16", K_SET3, 2)                           \
    FUNCTION(F3_SET_INT32, "fmi3SetInt32", K_SET3, 4)                             \
    FUNCTION(F3_SET_UINT32, "fmi3SetUInt32", K_SET3, 4)                           \
    FUNCTION(F3_SET_INT64, "fmi3SetInt64", K_SET3, 8)                             \
    FUNCTION(F3_SET_UINT64, "fmi3SetUInt64", K_SET3, 8)                           \
    FUNCTION(F3_SET_BOOLEAN, "fmi3SetBoolean", K_SET3, sizeof(_Bool))             \
    FUNCTION(F3_GET_STRING, "fmi3GetString", K_SPECIAL, 0)                        \
    FUNCTION(F3_SET_STRING, "fmi3SetString", K_SPECIAL, 0)                        \
    FUNCTION(F3_GET_BINARY, "fmi3GetBinary", K_SPECIAL, 0)                        \
    FUNCTION(F3_SET_BINARY, "fmi3SetBinary", K_SPECIAL, 0)                        \
    FUNCTION(F3_GET_STATE, "fmi3GetFMUState", K_SPECIAL, 0)                       \
    FUNCTION(F3_SET_STATE, "fmi3SetFMUState", K_SPECIAL, 0)                       \
    FUNCTION(F3_FREE_STATE, "fmi3FreeFMUState", K_SPECIAL, 0)                     \
    FUNCTION(F3_STATE_SIZE, "fmi3SerializedFMUStateSize", K_SPECIAL, 0)           \
    FUNCTION(F3_SERIALIZE, "fmi3SerializeFMUState", K_SPECIAL, 0)                 \
    FUNCTION(F3_DESERIALIZE, "fmi3DeserializeFMUState", K_SPECIAL, 0)             \
    FUNCTION(F3_DIRECTIONAL_DERIVATIVE, "fmi3GetDirectionalDerivative", K_SPECIAL, 0) \
    FUNCTION(F3_UPDATE_DISCRETE_STATES, "fmi3UpdateDiscreteStates", K_SPECIAL, 0) \
    FUNCTION(F3_GET_OUTPUT_DERIVATIVES, "fmi3GetOutputDerivatives", K_SPECIAL, 0) \
    FUNCTION(F3_DO_STEP, "fmi3DoStep", K_SPECIAL, 0)

#define PROXY_ID(id, name, kind, size) id,
enum { PROXY_FUNCTIONS(PROXY_ID) N_FUNCTIONS };
#undef PROXY_ID

typedef struct {
    uint32_t magic, protocol;
    _Atomic uint32_t request;       /* the master: the number of the call ready to run */
    _Atomic uint32_t reply;         /* the child: the number of the call answered (or paused, see `paused`) */
    _Atomic uint32_t master_asleep; /* 1: the master sleeps in poll() and wants a byte on the reply pipe */
    _Atomic uint32_t child_asleep;  /* 1: the child sleeps in poll() and wants a byte on the request pipe */
    _Atomic uint64_t size;          /* bytes of the memfd (grown by either side) */
    int32_t function;               /* F_... */
    int32_t status;                 /* what the real function returned */
    int32_t paused;                 /* 1: the child paused the call to have the log area delivered (F_RESUME goes on) */
    int32_t flags;                  /* booleans, in and out */
    uint64_t n[4];                  /* counts */
    double d[4];                    /* times, tolerance */
    uint64_t handle[2];             /* the child's instance and FMU state, as numbers */
    uint32_t log_count, log_bytes;  /* the records in the log area */
    uint32_t log_dropped;           /* messages that did not fit (from another thread of the FMU during a call) */
    int32_t runs_python;            /* the real binary is a pythonfmu one (it exports finalizePythonInterpreter) */
    /* the prefetch: after the call returns OK or Warning, the child also runs prefetch_function (getReal,
     * getFloat64) with the prefetch_n value references at payload + prefetch_offset, its values after them */
    int32_t prefetch_function, prefetch_status, prefetched;
    uint32_t prefetch_n;
    uint64_t prefetch_offset;
    uint32_t log_split;             /* the log records of the call itself; those after it are the prefetch's */
    char text[TEXT_BYTES];          /* a short string in or out (a status string, the reason a start failed) */
} Header;

typedef struct {
    int32_t status;
    uint32_t name_bytes, category_bytes, message_bytes; /* each with its NUL, in this order after the record */
} LogRecord;

static inline double monotonic_s(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static inline void cpu_relax(void) {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#elif defined(__aarch64__)
    __asm__ __volatile__("yield");
#endif
}

/* Spin for up to `spin_s` seconds until *word == value; 1 if it did. */
static inline int spin_until(_Atomic uint32_t *word, uint32_t value, double spin_s) {
    double until;
    unsigned i;
    if (atomic_load_explicit(word, memory_order_acquire) == value) return 1;
    if (spin_s <= 0.0) return 0;
    until = monotonic_s() + spin_s;
    for (;;) {
        for (i = 0; i < 64; i++) {
            if (atomic_load_explicit(word, memory_order_acquire) == value) return 1;
            cpu_relax();
        }
        if (monotonic_s() >= until) return 0;
    }
}

static inline long futex_call(_Atomic uint32_t *word, int op, uint32_t value, const struct timespec *timeout) {
    return syscall(SYS_futex, (uint32_t *)word, op, value, timeout, NULL, 0); /* shared: not FUTEX_PRIVATE */
}

/* Publish *word = value and wake the other side if it sleeps on it. */
static inline void publish(_Atomic uint32_t *word, uint32_t value, _Atomic uint32_t *other_asleep) {
    atomic_store(word, value);
    if (atomic_exchange(other_asleep, 0u)) futex_call(word, FUTEX_WAKE, 1, NULL);
}

/* Sleep until *word == value, for at most `seconds` (< 0: without a limit). 1 if it is, 0 if not yet. */
static inline int sleep_until(_Atomic uint32_t *word, uint32_t value, _Atomic uint32_t *asleep, double seconds) {
    struct timespec limit, *timeout = NULL;
    uint32_t seen;
    if (seconds >= 0.0) {
        limit.tv_sec = (time_t)seconds;
        limit.tv_nsec = (long)((seconds - (double)limit.tv_sec) * 1e9);
        timeout = &limit;
    }
    atomic_store(asleep, 1u);
    seen = atomic_load(word);
    if (seen != value) futex_call(word, FUTEX_WAIT, seen, timeout); /* returns at once if it changed meanwhile */
    atomic_store(asleep, 0u);
    return atomic_load(word) == value;
}

static inline size_t align8(size_t n) { return (n + 7u) & ~(size_t)7u; }

#endif
