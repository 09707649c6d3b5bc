/* The master's step loop in C: the calls of the step plan (orchestrator/engine/plan.py) in the same order, on
 * the same typed slots, as the Python loop (StepPlan.exchange), without a Python-level call (ctypes, libffi,
 * numpy) per FMI call. Generic: it knows FMI calls, not blocks.
 *
 * Compiled on first use by orchestrator/engine/native.py (cc, cached per source and compiler), which defines
 * the call kinds (-DKIND_SET_REAL=... from plan.CallKind); without a compiler the Python loop runs.
 * run_steps runs `count` full communication steps; per step:
 *
 *   every instance's doStep(t_k, h), in order;  k += 1;  t_k = t0 + k h;
 *   the exchange: a set gathers its values from the slots of its type (Reals with the affine conversion if
 *   any), then calls set<Type>; a get calls get<Type> into its own slots (texts: copied, see below);
 *   the row (t_k, the Real slots, the int slots as doubles) into `rows`.
 *
 * Slots: Real values are doubles, Integer, Enumeration and Boolean values C ints (an FMI 3.0 Boolean, a C bool,
 * is converted at the call), String values pointers to their bytes. The bytes an FMU returns are its own until
 * its next call, so a changed text is copied into the loop's own buffer for that slot; a step that changed a
 * text ends the run (Outcome.where 3, its row written) so that the caller records the new text from that row on.
 *
 * It stops at the first call that returns more than fmi2Warning and reports which one (Outcome), with the
 * steps before it complete: the Python loop then handles that status exactly as it handles its own. An FMI 3.0
 * text that is not UTF-8 is reported as its get returning TEXT_NOT_UTF8 (the Python loop's decoding refuses it
 * at the same call). */
#include <stdbool.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#if !defined(KIND_SET_REAL) || !defined(KIND_GET_STRING)
#error "compile with the call kinds of orchestrator/engine/plan.py (engine/native.py does)"
#endif

typedef int (*do_step2)(void *, double, double, int);
typedef int (*do_step3)(void *, double, double, bool, bool *, bool *, bool *, double *);
/* fmi2Get/Set<Type>(instance, vr, n, values) and fmi3Get/Set<Type>(instance, vr, n, values, nValues) */
typedef int (*call2)(void *, const unsigned *, size_t, void *);
typedef int (*call3)(void *, const unsigned *, size_t, void *, size_t);

enum { TEXT_NOT_UTF8 = -1 };

typedef struct {
    int kind;          /* KIND_SET_REAL ... KIND_GET_STRING */
    int fmi_version;   /* 2 or 3 */
    void *fn;          /* the FMI function of that kind and version */
    void *instance;
    const unsigned *vr;
    size_t n;
    void *buf;                /* a set: its values (double, int or const char *); a get: its slots (numbers) or
                                 the FMU's pointers (texts) */
    const ptrdiff_t *sources; /* a set: the slot each value comes from */
    const double *factor;     /* a set of Reals: NULL, or value = factor * source + offset */
    const double *offset;
    size_t first;             /* a get: its first slot */
    bool *booleans;           /* an FMI 3.0 Boolean call: n C bools, converted from and to the int slots */
    const unsigned char *wide;/* an FMI 3.0 Integer call: NULL, or per value 1 for an Enumeration (fmi3Int64) */
    void *fn64;               /* then fmi3GetInt64 or fmi3SetInt64 */
    long long *wide_buf;      /* and n int64 values, converted from and to the int slots */
} Call;

typedef struct {
    int fmi_version;
    void *fn;       /* fmi2DoStep or fmi3DoStep */
    void *instance;
    bool *flags;    /* FMI 3.0: eventHandlingNeeded, terminateSimulation, earlyReturn */
    double *last_successful_time;
} Step;

typedef struct {
    const Step *steps;
    int n_steps;
    const Call *calls;  /* the exchange, in call order */
    int n_calls;
    double *reals;
    size_t n_reals;
    int *ints;
    size_t n_ints;
    const char **texts; /* each String slot's bytes (never NULL) */
    char **copies;      /* the loop's own copy of a slot's bytes (NULL until needed), `capacity` bytes each */
    size_t *capacity;
    size_t n_texts;
} Plan;

typedef struct {
    int where;      /* 0: all steps done; 1: a doStep; 2: an exchange call; 3: a text changed in the last step */
    int index;      /* the Step or the Call */
    int status;     /* what it returned (FMI 3.0's terminateSimulation reported as 2, Discard, as the Python loop does) */
    long steps;     /* complete steps (rows written) */
} Outcome;

static int do_step(const Step *s, double t, double h) {
    if (s->fmi_version == 3) {
        int status = ((do_step3)s->fn)(s->instance, t, h, 1, s->flags, s->flags + 1, s->flags + 2,
                                       s->last_successful_time);
        return status <= 1 && s->flags[1] ? 2 : status;
    }
    return ((do_step2)s->fn)(s->instance, t, h, 1);
}

static int fmi_call(const Call *c, void *values) {
    if (c->fmi_version == 3) return ((call3)c->fn)(c->instance, c->vr, c->n, values, c->n);
    return ((call2)c->fn)(c->instance, c->vr, c->n, values);
}

/* An FMI 3.0 Integer call that carries Enumerations (fmi3Int64) as the Python loop makes it: one fmi3Get/SetInt64
 * call when every value is one, else one call per value; the worst status. */
static int wide_call(const Call *c, int *values) {
    size_t i, n = c->n;
    bool all = true;
    int status = 0;
    for (i = 0; i < n; i++) all = all && c->wide[i];
    if (all) {
        for (i = 0; i < n; i++) c->wide_buf[i] = values[i];
        status = ((call3)c->fn64)(c->instance, c->vr, n, c->wide_buf, n);
        for (i = 0; i < n; i++) values[i] = (int)c->wide_buf[i];
        return status;
    }
    for (i = 0; i < n; i++) {
        int one;
        if (c->wide[i]) {
            c->wide_buf[i] = values[i];
            one = ((call3)c->fn64)(c->instance, c->vr + i, 1, c->wide_buf + i, 1);
            values[i] = (int)c->wide_buf[i];
        } else {
            one = ((call3)c->fn)(c->instance, c->vr + i, 1, values + i, 1);
        }
        if (one > status) status = one;
    }
    return status;
}

/* Whether s is well-formed UTF-8 as Python's strict decoder takes it (no overlong form, no surrogate, at most
 * U+10FFFF). */
static bool is_utf8(const unsigned char *s) {
    while (*s) {
        unsigned char c = *s;
        int n;
        unsigned long cp;
        if (c < 0x80) { s++; continue; }
        if (c >= 0xC2 && c <= 0xDF) n = 1, cp = c & 0x1F;
        else if (c >= 0xE0 && c <= 0xEF) n = 2, cp = c & 0x0F;
        else if (c >= 0xF0 && c <= 0xF4) n = 3, cp = c & 0x07;
        else return false;
        for (int i = 1; i <= n; i++) {
            if ((s[i] & 0xC0) != 0x80) return false;
            cp = (cp << 6) | (s[i] & 0x3F);
        }
        if ((n == 2 && (cp < 0x800 || (cp >= 0xD800 && cp <= 0xDFFF))) || (n == 3 && (cp < 0x10000 || cp > 0x10FFFF)))
            return false;
        s += n + 1;
    }
    return true;
}

/* Copy text into slot `slot` (into the loop's own buffer for it). Returns false when out of memory. */
static bool keep_text(const Plan *p, size_t slot, const char *text) {
    size_t size = strlen(text) + 1;
    if (size > p->capacity[slot]) {
        size_t want = size < 64 ? 64 : size + size / 2;
        char *grown = realloc(p->copies[slot], want);
        if (grown == NULL) return false;
        p->copies[slot] = grown;
        p->capacity[slot] = want;
    }
    memcpy(p->copies[slot], text, size);
    p->texts[slot] = p->copies[slot];
    return true;
}

/* One call of the exchange; sets *changed when a get of texts changed a slot. Returns its status. */
static int exchange(const Plan *p, const Call *c, bool *changed) {
    size_t i;
    int status;
    switch (c->kind) {
    case KIND_GET_REAL:
        return fmi_call(c, c->buf);
    case KIND_GET_INTEGER:
        return c->wide == NULL ? fmi_call(c, c->buf) : wide_call(c, c->buf);
    case KIND_SET_REAL: {
        double *buf = c->buf;
        if (c->factor == NULL)
            for (i = 0; i < c->n; i++) buf[i] = p->reals[c->sources[i]];
        else
            for (i = 0; i < c->n; i++) buf[i] = c->factor[i] * p->reals[c->sources[i]] + c->offset[i];
        return fmi_call(c, buf);
    }
    case KIND_SET_INTEGER: {
        int *buf = c->buf;
        for (i = 0; i < c->n; i++) buf[i] = p->ints[c->sources[i]];
        return c->wide == NULL ? fmi_call(c, buf) : wide_call(c, buf);
    }
    case KIND_GET_BOOLEAN:
        if (c->booleans == NULL) return fmi_call(c, c->buf);
        status = fmi_call(c, c->booleans);
        for (i = 0; i < c->n; i++) ((int *)c->buf)[i] = c->booleans[i];
        return status;
    case KIND_SET_BOOLEAN: {
        int *buf = c->buf;
        for (i = 0; i < c->n; i++) buf[i] = p->ints[c->sources[i]];
        if (c->booleans == NULL) return fmi_call(c, buf);
        for (i = 0; i < c->n; i++) c->booleans[i] = buf[i] != 0;
        return fmi_call(c, c->booleans);
    }
    case KIND_SET_STRING: {
        const char **buf = c->buf;
        for (i = 0; i < c->n; i++) buf[i] = p->texts[c->sources[i]];
        return fmi_call(c, buf);
    }
    case KIND_GET_STRING: {
        const char **got = c->buf;
        status = fmi_call(c, got);
        if (status > 1) return status;
        for (i = 0; i < c->n; i++) {
            const char *text = got[i] ? got[i] : ""; /* NULL: the empty text */
            size_t slot = c->first + i;
            if (strcmp(text, p->texts[slot]) == 0) continue;
            if (!keep_text(p, slot, text)) return 4; /* out of memory: as the FMU's Fatal */
            *changed = true;
            if (c->fmi_version == 3 && !is_utf8((const unsigned char *)text)) return TEXT_NOT_UTF8;
        }
        return status;
    }
    }
    return 4; /* an unknown kind: a plan this loop cannot make */
}

/* Steps k0 .. k0 + count - 1 (t_k = t0 + k h); the row after step k0 + j goes to rows + j * row_stride.
 * Returns the number of complete steps (rows written); *out says where it stopped. */
long run_steps(const Plan *p, double *rows, size_t row_stride, long k0, long count, double t0, double h,
               Outcome *out) {
    long j;
    int i, status;
    size_t s;
    bool changed = false;
    out->where = 0;
    out->index = 0;
    out->status = 0;
    for (j = 0; j < count; j++) {
        double t = t0 + (double)(k0 + j) * h, t_next = t0 + (double)(k0 + j + 1) * h;
        double *row = rows + (size_t)j * row_stride;
        for (i = 0; i < p->n_steps; i++) {
            status = do_step(&p->steps[i], t, h);
            if (status > 1) {
                out->where = 1, out->index = i, out->status = status, out->steps = j;
                return j;
            }
        }
        for (i = 0; i < p->n_calls; i++) {
            status = exchange(p, &p->calls[i], &changed);
            if (status > 1 || status == TEXT_NOT_UTF8) {
                out->where = 2, out->index = i, out->status = status, out->steps = j;
                return j;
            }
        }
        row[0] = t_next;
        memcpy(row + 1, p->reals, p->n_reals * sizeof *p->reals);
        for (s = 0; s < p->n_ints; s++) row[1 + p->n_reals + s] = (double)p->ints[s];
        if (changed) {
            out->where = 3, out->steps = j + 1;
            return j + 1;
        }
    }
    out->steps = count;
    return count;
}

/* Free the loop's copies of texts (the slots must no longer point to them). */
void free_texts(Plan *p) {
    for (size_t s = 0; s < p->n_texts; s++) {
        free(p->copies[s]);
        p->copies[s] = NULL;
        p->capacity[s] = 0;
    }
}
