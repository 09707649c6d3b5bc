/* A C program on libcosim's C API (libcosimc, the library inside the libcosimpy wheel): it loads an SSP
 * archive with libcosim's own SSP parser and fixed-step master, steps it and prints every Real output of
 * every component after each step, as CSV: "time" then "Component.variable" columns. No Python is
 * loaded by the program itself: the FMUs bring their runtime up. tests/test_hosts.py compiles it.
 *
 * usage: cosim_host SSP STEP_NS STEPS
 *
 * libcosimc ships no header: the few functions used are declared here from libcosim's public C API
 * (cosim.h of libcosimc 0.10).
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

typedef int64_t cosim_time_point;
typedef int64_t cosim_duration;
typedef uint32_t cosim_value_reference;
typedef int cosim_slave_index;
typedef struct cosim_execution_s cosim_execution;
typedef struct cosim_observer_s cosim_observer;

#define SLAVE_NAME_MAX_SIZE 1024
enum { COSIM_VARIABLE_TYPE_REAL = 0 };
enum { COSIM_VARIABLE_CAUSALITY_OUTPUT = 2 };
enum { COSIM_LOG_SEVERITY_WARNING = 3 };

typedef struct {
    char name[SLAVE_NAME_MAX_SIZE];
    cosim_value_reference reference;
    int type;
    int causality;
    int variability;
} cosim_variable_description;

typedef struct {
    char name[SLAVE_NAME_MAX_SIZE];
    cosim_slave_index index;
} cosim_slave_info;

typedef struct {
    cosim_time_point current_time;
    int state;
    int error_code;
    double total_average_real_time_factor;
    double rolling_average_real_time_factor;
    double real_time_factor_target;
    int is_real_time_simulation;
    int steps_to_monitor;
} cosim_execution_status;

const char *cosim_last_error_message(void);
cosim_execution *cosim_ssp_fixed_step_execution_create(const char *sspDir, bool startTimeDefined,
                                                       cosim_time_point startTime, cosim_duration stepSize);
int cosim_execution_destroy(cosim_execution *execution);
size_t cosim_execution_get_num_slaves(cosim_execution *execution);
int cosim_execution_get_slave_infos(cosim_execution *execution, cosim_slave_info infos[], size_t numSlaves);
int cosim_slave_get_num_variables(cosim_execution *execution, cosim_slave_index slave);
int cosim_slave_get_variables(cosim_execution *execution, cosim_slave_index slave,
                              cosim_variable_description variables[], size_t numVariables);
cosim_observer *cosim_last_value_observer_create(void);
int cosim_observer_destroy(cosim_observer *observer);
int cosim_execution_add_observer(cosim_execution *execution, cosim_observer *observer);
int cosim_observer_slave_get_real(cosim_observer *observer, cosim_slave_index slave,
                                  const cosim_value_reference variables[], size_t nv, double values[]);
int cosim_execution_step(cosim_execution *execution, size_t numSteps);
int cosim_execution_get_status(cosim_execution *execution, cosim_execution_status *status);
int cosim_log_setup_simple_console_logging(void);
void cosim_log_set_output_level(int level);

typedef struct {
    cosim_slave_index index;
    size_t n;
    cosim_value_reference *refs;
    double *values;
} Outputs;

static int fail(const char *what) {
    fprintf(stderr, "%s: %s\n", what, cosim_last_error_message());
    return 2;
}

static void print_row(cosim_execution *execution, cosim_observer *observer, Outputs *outputs, size_t n_slaves) {
    cosim_execution_status status;
    size_t s, i;
    cosim_execution_get_status(execution, &status);
    printf("%.17g", (double)status.current_time * 1e-9);
    for (s = 0; s < n_slaves; s++) {
        cosim_observer_slave_get_real(observer, outputs[s].index, outputs[s].refs, outputs[s].n, outputs[s].values);
        for (i = 0; i < outputs[s].n; i++) printf(",%.17g", outputs[s].values[i]);
    }
    printf("\n");
}

int main(int argc, char **argv) {
    cosim_execution *execution;
    cosim_observer *observer;
    cosim_slave_info *infos;
    Outputs *outputs;
    size_t n_slaves, s;
    long steps, k;
    int i;
    if (argc != 4) {
        fprintf(stderr, "usage: %s SSP STEP_NS STEPS\n", argv[0]);
        return 1;
    }
    cosim_log_setup_simple_console_logging();
    cosim_log_set_output_level(COSIM_LOG_SEVERITY_WARNING);
    execution = cosim_ssp_fixed_step_execution_create(argv[1], true, 0, strtoll(argv[2], NULL, 10));
    if (execution == NULL) return fail("cosim_ssp_fixed_step_execution_create");
    steps = strtol(argv[3], NULL, 10);
    observer = cosim_last_value_observer_create();
    if (observer == NULL || cosim_execution_add_observer(execution, observer) != 0)
        return fail("cosim_execution_add_observer");

    n_slaves = cosim_execution_get_num_slaves(execution);
    infos = calloc(n_slaves, sizeof *infos);
    outputs = calloc(n_slaves, sizeof *outputs);
    if (cosim_execution_get_slave_infos(execution, infos, n_slaves) != 0) return fail("cosim_execution_get_slave_infos");
    printf("time");
    for (s = 0; s < n_slaves; s++) {
        int n = cosim_slave_get_num_variables(execution, infos[s].index);
        cosim_variable_description *vars = calloc((size_t)n, sizeof *vars);
        if (n < 0 || cosim_slave_get_variables(execution, infos[s].index, vars, (size_t)n) < 0)
            return fail("cosim_slave_get_variables");
        outputs[s].index = infos[s].index;
        outputs[s].refs = calloc((size_t)n, sizeof(cosim_value_reference));
        outputs[s].values = calloc((size_t)n, sizeof(double));
        for (i = 0; i < n; i++) {
            if (vars[i].type == COSIM_VARIABLE_TYPE_REAL && vars[i].causality == COSIM_VARIABLE_CAUSALITY_OUTPUT) {
                outputs[s].refs[outputs[s].n++] = vars[i].reference;
                printf(",%s.%s", infos[s].name, vars[i].name);
            }
        }
        free(vars);
    }
    printf("\n");
    for (k = 0; k < steps; k++) {
        if (cosim_execution_step(execution, 1) != 0) return fail("cosim_execution_step");
        print_row(execution, observer, outputs, n_slaves);
    }
    for (s = 0; s < n_slaves; s++) {
        free(outputs[s].refs);
        free(outputs[s].values);
    }
    free(outputs);
    free(infos);
    cosim_execution_destroy(execution);
    cosim_observer_destroy(observer);
    return 0;
}
