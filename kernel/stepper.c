/* The stepping kernel (see stepper.h). */
#include "stepper.h"

#include <math.h>

static int failed(fmi2Status st) { return st > fmi2Warning; }

static int fail(vk_outcome *out, int32_t function, size_t fmu, fmi2Status st, double t) {
    out->function = function;
    out->fmu = (int32_t)fmu;
    out->status = (int32_t)st;
    out->time = t;
    return 1;
}

/* copy the connected inputs of f from their buses and set them */
static int set_inputs(const vk_fmu *f, size_t i, double t, vk_outcome *out) {
    const vk_port *p = &f->inputs[VK_REAL];
    if (p->n) {
        fmi2Real *v = p->values;
        const fmi2Real *bus = p->bus;
        for (size_t j = 0; j < p->n; j++) v[j] = bus[p->source[j]];
        fmi2Status st = f->set_real(f->component, p->vr, p->n, v);
        if (failed(st)) return fail(out, VK_SET_REAL, i, st, t);
    }
    p = &f->inputs[VK_INTEGER];
    if (p->n) {
        fmi2Integer *v = p->values;
        const fmi2Integer *bus = p->bus;
        for (size_t j = 0; j < p->n; j++) v[j] = bus[p->source[j]];
        fmi2Status st = f->set_integer(f->component, p->vr, p->n, v);
        if (failed(st)) return fail(out, VK_SET_INTEGER, i, st, t);
    }
    p = &f->inputs[VK_BOOLEAN];
    if (p->n) {
        fmi2Boolean *v = p->values;
        const fmi2Boolean *bus = p->bus;
        for (size_t j = 0; j < p->n; j++) v[j] = bus[p->source[j]];
        fmi2Status st = f->set_boolean(f->component, p->vr, p->n, v);
        if (failed(st)) return fail(out, VK_SET_BOOLEAN, i, st, t);
    }
    return 0;
}

static int get_outputs(const vk_fmu *f, size_t i, double t, vk_outcome *out) {
    const vk_port *p = &f->outputs[VK_REAL];
    fmi2Status st;
    if (p->n && failed(st = f->get_real(f->component, p->vr, p->n, p->values)))
        return fail(out, VK_GET_REAL, i, st, t);
    p = &f->outputs[VK_INTEGER];
    if (p->n && failed(st = f->get_integer(f->component, p->vr, p->n, p->values)))
        return fail(out, VK_GET_INTEGER, i, st, t);
    p = &f->outputs[VK_BOOLEAN];
    if (p->n && failed(st = f->get_boolean(f->component, p->vr, p->n, p->values)))
        return fail(out, VK_GET_BOOLEAN, i, st, t);
    return 0;
}

/* over [t, t1]: one fmi2DoStep, or m equal substeps (the engine's arithmetic, to the bit) */
static int do_step(const vk_fmu *f, size_t i, double t, double t1, vk_outcome *out) {
    const int64_t m = f->substeps;
    if (m == 1) {
        fmi2Status st = f->do_step(f->component, t, t1 - t, fmi2True);
        return failed(st) ? fail(out, VK_DO_STEP, i, st, t) : 0;
    }
    for (int64_t j = 0; j < m; j++) {
        const double a = t + (t1 - t) * (double)j / (double)m;
        const double b = j == m - 1 ? t1 : t + (t1 - t) * (double)(j + 1) / (double)m;
        fmi2Status st = f->do_step(f->component, a, b - a, fmi2True);
        if (failed(st)) return fail(out, VK_DO_STEP, i, st, a);
    }
    return 0;
}

static int step(const vk_system *s, double t, double t1, vk_outcome *out) {
    if (s->jacobi) {
        for (size_t i = 0; i < s->n_fmus; i++)
            if (set_inputs(&s->fmus[i], i, t, out)) return 1;
        for (size_t i = 0; i < s->n_fmus; i++)
            if (do_step(&s->fmus[i], i, t, t1, out)) return 1;
        for (size_t i = 0; i < s->n_fmus; i++)
            if (get_outputs(&s->fmus[i], i, t, out)) return 1;
        return 0;
    }
    for (size_t i = 0; i < s->n_fmus; i++) {
        const vk_fmu *f = &s->fmus[i];
        if (set_inputs(f, i, t, out) || do_step(f, i, t, t1, out) || get_outputs(f, i, t, out))
            return 1;
    }
    return 0;
}

static void record(const vk_system *s, double *row) {
    for (size_t g = 0; g < s->n_records; g++) {
        const vk_record *r = &s->records[g];
        if (r->real) {
            const fmi2Real *bus = r->bus;
            for (size_t j = 0; j < r->n; j++) row[r->column[j]] = bus[r->position[j]];
        } else {
            const int *bus = r->bus;
            for (size_t j = 0; j < r->n; j++) row[r->column[j]] = (double)bus[r->position[j]];
        }
    }
}

/* the first non-finite value on the Real bus, or -1 */
static long first_non_finite(const vk_system *s) {
    for (size_t j = 0; j < s->real_bus_size; j++)
        if (!isfinite(s->real_bus[j])) return (long)j;
    return -1;
}

static int port_valid(const vk_port *p, int input) {
    if (!p->n) return 1;
    if (!p->vr || !p->values) return 0;
    if (!input) return 1;
    if (!p->bus || !p->source) return 0;
    for (size_t j = 0; j < p->n; j++)
        if (p->source[j] >= p->bus_size) return 0;
    return 1;
}

static int valid(const vk_system *s, const double *times, const double *rows, int64_t k_begin,
                 int64_t k_end, int64_t row_begin) {
    if (!s || !times || !rows || k_begin < 0 || k_end < k_begin || k_end > s->n_steps
        || s->record_every < 1 || row_begin < 0 || (s->n_fmus && !s->fmus)
        || (s->n_records && !s->records) || (s->real_bus_size && !s->real_bus))
        return 0;
    /* the rows this chunk writes: the grid points in (k_begin, k_end] */
    int64_t count = k_end / s->record_every - k_begin / s->record_every;
    if (k_end == s->n_steps && k_end > k_begin && k_end % s->record_every) count++;
    if ((uint64_t)(row_begin + count) > s->n_rows) return 0;
    for (size_t i = 0; i < s->n_fmus; i++) {
        const vk_fmu *f = &s->fmus[i];
        if (!f->do_step || !f->set_real || !f->set_integer || !f->set_boolean || !f->get_real
            || !f->get_integer || !f->get_boolean || f->substeps < 1)
            return 0;
        for (int t = 0; t < VK_NFAMILIES; t++)
            if (!port_valid(&f->inputs[t], 1) || !port_valid(&f->outputs[t], 0)) return 0;
    }
    for (size_t g = 0; g < s->n_records; g++) {
        const vk_record *r = &s->records[g];
        if (r->n && (!r->bus || !r->position || !r->column)) return 0;
        for (size_t j = 0; j < r->n; j++)
            if (r->position[j] >= r->bus_size || r->column[j] == 0 || r->column[j] >= s->n_columns)
                return 0;
    }
    return 1;
}

int32_t vk_step_chunk(const vk_system *s, const double *times, double *rows, int64_t k_begin,
                      int64_t k_end, int64_t row_begin, vk_outcome *out) {
    if (!out) return VK_BAD_ARGUMENTS;
    out->steps_done = 0;
    out->rows_done = 0;
    out->function = VK_OK;
    out->fmu = -1;
    out->status = fmi2OK;
    out->index = -1;
    out->time = 0.0;
    if (!valid(s, times, rows, k_begin, k_end, row_begin)) {
        out->function = VK_BAD_ARGUMENTS;
        return out->function;
    }
    for (int64_t k = k_begin; k < k_end; k++) {
        const double t = times[k - k_begin], t_next = times[k - k_begin + 1];
        if (step(s, t, t_next, out)) return out->function;
        if (s->check_finite) {
            const long bad = first_non_finite(s);
            if (bad >= 0) {
                out->function = VK_NON_FINITE;
                out->status = fmi2Error;
                out->index = (int32_t)bad;
                out->time = t_next;
                return out->function;
            }
        }
        if ((k + 1) % s->record_every == 0 || k + 1 == s->n_steps) {
            record(s, rows + (size_t)(row_begin + out->rows_done) * s->n_columns);
            out->rows_done++;
        }
        out->steps_done++;
    }
    return VK_OK;
}

int32_t vk_abi_version(void) { return VK_ABI_VERSION; }

size_t vk_sizeof(int32_t which) {
    switch (which) {
    case 0: return sizeof(vk_system);
    case 1: return sizeof(vk_fmu);
    case 2: return sizeof(vk_port);
    case 3: return sizeof(vk_record);
    case 4: return sizeof(vk_outcome);
    default: return 0;
    }
}
