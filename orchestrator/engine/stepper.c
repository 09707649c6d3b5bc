/* The master's step loop in C: the same calls in the same order as Simulation.run's Python loop, without a
 * Python-level call (ctypes, libffi, numpy) per FMI call. Generic: it knows FMI calls, not blocks.
 *
 * Compiled on first use by orchestrator/engine/native.py (cc, cached per source and Python); without a
 * compiler the Python loop runs. run_steps runs `count` full communication steps; per step:
 *
 *   every instance's doStep(t_k, h), in order;  k += 1;  t_k = t0 + k h;
 *   the exchange plan (set: gather the sources from `values`, with the affine conversion if any, then
 *   setReal; get: getReal into its slots of `values`);
 *   the row (t_k, values...) into `rows`.
 *
 * It stops at the first call that returns more than fmi2Warning and reports which one (Outcome), with the
 * steps before it complete: the Python loop then handles that status exactly as it handles its own. */
#include <stddef.h>
#include <string.h>

typedef int (*get_real2)(void *, const unsigned *, size_t, double *);
typedef int (*set_real2)(void *, const unsigned *, size_t, const double *);
typedef int (*do_step2)(void *, double, double, int);
typedef int (*get_float64_3)(void *, const unsigned *, size_t, double *, size_t);
typedef int (*set_float64_3)(void *, const unsigned *, size_t, const double *, size_t);
typedef int (*do_step3)(void *, double, double, _Bool, _Bool *, _Bool *, _Bool *, double *);

enum { SET = 0, GET = 1 };

typedef struct {
    int kind;          /* SET or GET */
    int fmi_version;   /* 2 or 3 */
    void *fn;          /* fmi2SetReal/fmi2GetReal or fmi3SetFloat64/fmi3GetFloat64 */
    void *instance;
    const unsigned *vr;
    size_t n;
    double *buf;              /* SET: the values handed over; GET: where in `values` they are read to */
    const ptrdiff_t *sources; /* SET: the slots of `values` they come from */
    const double *factor;     /* SET: NULL, or value = factor * source + offset */
    const double *offset;
} Call;

typedef struct {
    int fmi_version;
    void *fn;       /* fmi2DoStep or fmi3DoStep */
    void *instance;
    _Bool *flags;   /* FMI 3.0: eventHandlingNeeded, terminateSimulation, earlyReturn */
    double *last_successful_time;
} Step;

typedef struct {
    int where;      /* 0: all steps done; 1: a doStep; 2: an exchange call */
    int index;      /* the Step or the Call */
    int status;     /* what it returned (FMI 3.0's terminateSimulation reported as 2, Discard, as the Python loop does) */
    long steps;     /* complete steps before it */
} Outcome;

static int do_step(const Step *s, double t, double h) {
    if (s->fmi_version == 3) {
        int status = ((do_step3)s->fn)(s->instance, t, h, 1, s->flags, s->flags + 1, s->flags + 2,
                                       s->last_successful_time);
        return status <= 1 && s->flags[1] ? 2 : status;
    }
    return ((do_step2)s->fn)(s->instance, t, h, 1);
}

static int exchange(const Call *c, const double *values) {
    size_t i;
    if (c->kind == GET) {
        if (c->fmi_version == 3) return ((get_float64_3)c->fn)(c->instance, c->vr, c->n, c->buf, c->n);
        return ((get_real2)c->fn)(c->instance, c->vr, c->n, c->buf);
    }
    if (c->factor == NULL)
        for (i = 0; i < c->n; i++) c->buf[i] = values[c->sources[i]];
    else
        for (i = 0; i < c->n; i++) c->buf[i] = c->factor[i] * values[c->sources[i]] + c->offset[i];
    if (c->fmi_version == 3) return ((set_float64_3)c->fn)(c->instance, c->vr, c->n, c->buf, c->n);
    return ((set_real2)c->fn)(c->instance, c->vr, c->n, c->buf);
}

/* Steps k0 .. k0 + count - 1 (t_k = t0 + k h); the row after step k0 + j goes to rows + j * row_stride.
 * Returns the number of complete steps (rows written); *out says where it stopped. */
long run_steps(const Step *steps, int n_steps, const Call *plan, int n_plan, double *values, size_t n_values,
               double *rows, size_t row_stride, long k0, long count, double t0, double h, Outcome *out) {
    long j;
    int i, status;
    out->where = 0;
    out->index = 0;
    out->status = 0;
    for (j = 0; j < count; j++) {
        double t = t0 + (double)(k0 + j) * h, t_next = t0 + (double)(k0 + j + 1) * h;
        double *row = rows + (size_t)j * row_stride;
        for (i = 0; i < n_steps; i++) {
            status = do_step(&steps[i], t, h);
            if (status > 1) {
                out->where = 1, out->index = i, out->status = status, out->steps = j;
                return j;
            }
        }
        for (i = 0; i < n_plan; i++) {
            status = exchange(&plan[i], values);
            if (status > 1) {
                out->where = 2, out->index = i, out->status = status, out->steps = j;
                return j;
            }
        }
        row[0] = t_next;
        memcpy(row + 1, values, n_values * sizeof *values);
    }
    out->steps = count;
    return count;
}
