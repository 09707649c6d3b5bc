/* What the FMI 2.0 and the FMI 3.0 launcher share (launcher.c, launcher3.c): the instance record and its logging,
 * the pythonfmu runtime every instance of a binary uses, the checks of the value arrays, and FMU states.
 *
 * The code here knows no FMI version: statuses are FMI's numbers (fmi2Status and fmi3Status have the same ones),
 * instances and states are pointers, and each launcher hands over what differs (its host's logger, pythonfmu's
 * function names, its FMU-state calls) in small tables. Each launcher is compiled with launcher_shared.c and
 * python_runtime.h (bringing Python up) into one FMU binary, which exports only the FMI functions of its version,
 * quadcosimLauncher and finalizePythonInterpreter.
 */
#ifndef QUADCOSIM_LAUNCHER_SHARED_H
#define QUADCOSIM_LAUNCHER_SHARED_H

#include <stddef.h>
#include <stdint.h>

#define MESSAGE_SIZE 4096
#define PATH_SIZE 4096
#define PYTHONFMU_FILE "libpythonfmu-export.so"
#define SHARED_EXPORT __attribute__((visibility("default")))
#define PRINTF_LIKE(format_index, first_argument) __attribute__((format(printf, format_index, first_argument)))

/* fmi2Status and fmi3Status: the same numbers */
enum { STATUS_OK, STATUS_WARNING, STATUS_DISCARD, STATUS_ERROR, STATUS_FATAL };

/* ---- the instance record ---------------------------------------------------------------------------- */
typedef struct Common Common;

/* Passes one message (plain text) to the host's logger: each launcher's, for its FMI version. */
typedef void HostLogger(Common *common, int status, const char *category, const char *text);

/* The part of an instance both launchers keep: the first member of their Instance. */
struct Common {
    void *inner;   /* pythonfmu's instance */
    char *name;    /* the instance name the host gave */
    char *token;   /* the GUID (FMI 2.0) or instantiation token (FMI 3.0) the host gave */
    int logging_on;
    size_t n_categories;
    char **categories; /* those fmi2SetDebugLogging / fmi3SetDebugLogging named; none: all */
    int logged;        /* the worst status pythonfmu logged during the current call */
    HostLogger *host_logger;
};

/* 0 when out of memory (the record is then released). */
int common_init(Common *common, const char *name, const char *token, int logging_on, HostLogger *host_logger);
void common_release(Common *common);
/* A message of the launcher to the host, in the log category of its status (logAll for OK). */
void log_status(Common *common, int status, const char *format, ...) PRINTF_LIKE(3, 4);
/* The debug logging the host asked for; STATUS_ERROR when out of memory. */
int set_debug_logging(Common *common, int logging_on, size_t n_categories, const char *const categories[]);
/* A message of pythonfmu: warnings and errors always reach the host, the rest when debug logging is on for its
 * category; the worst status is noted in `logged`. */
void from_runtime(Common *common, int status, const char *category, const char *message);
int report_missing_arrays(Common *common, const char *call, size_t n, const void *vr, const void *values);
/* 1 after logging an error when n > 0 and the value references or the values are NULL (the host then gets
 * STATUS_ERROR, where pythonfmu would read through the null pointer); inline: the step loop's calls check. */
static inline int arrays_missing(Common *common, const char *call, size_t n, const void *vr, const void *values) {
    return n > 0 && (vr == NULL || values == NULL) && report_missing_arrays(common, call, n, vr, values);
}
char *copy_string(const char *text); /* "" for NULL; NULL when out of memory */

/* ---- the pythonfmu runtime: brought up once per binary, for every instance ------------------------------ */
typedef struct {
    const char *name; /* pythonfmu's exported function */
    void **address;   /* where the launcher keeps it */
} RuntimeFunction;

/* Before pythonfmu makes the instance `common`: Python in the process, pythonfmu's library loaded and `functions`
 * resolved (the first time), one more instantiation in progress. 0 with the reason in `why` (nothing to
 * leave). A warning (a Python other than the recorded one) goes to the instance's host. */
int runtime_enter(Common *common, const char *resource_location, const RuntimeFunction *functions,
                  size_t n_functions, char *why, size_t why_size);
/* After pythonfmu made it (or failed to): the last of concurrent instantiations resets pythonfmu's idle PyState
 * (see launcher.c's header: the exit-time fault). */
void runtime_leave(void);

/* ---- FMU states ------------------------------------------------------------------------------------------ */
/* An FMI version's state calls into pythonfmu, and their names for messages. */
typedef struct {
    uint64_t magic; /* of the launcher's wrapper of pythonfmu's state: another version's is not its own */
    const char *token_name; /* "GUID", "instantiation token" */
    const char *get_name, *set_name, *free_name, *size_name, *serialize_name, *deserialize_name;
    int (*get)(void *inner, void **state);
    int (*set)(void *inner, void *state);
    int (*release)(void *inner, void **state);
    int (*size)(void *inner, void *state, size_t *size);
    int (*serialize)(void *inner, void *state, unsigned char *bytes, size_t size);
    int (*deserialize)(void *inner, const unsigned char *bytes, size_t size, void **state);
} StateCalls;

/* The FMI functions of FMU states over pythonfmu's: a state is pythonfmu's wrapped with the instance's token,
 * serialized as "quadcosim-fmu-state 1 {token}\n" and pythonfmu's bytes; a state of another FMU is refused with a
 * logged error, and so is a state the block refuses (an error it logs while setting it). */
int state_get(Common *common, const StateCalls *calls, void **state);
int state_set(Common *common, const StateCalls *calls, void *state);
int state_free(Common *common, const StateCalls *calls, void **state);
int state_size(Common *common, const StateCalls *calls, void *state, size_t *size);
int state_serialize(Common *common, const StateCalls *calls, void *state, unsigned char *bytes, size_t size);
int state_deserialize(Common *common, const StateCalls *calls, const unsigned char *bytes, size_t size,
                      void **state);

#endif
