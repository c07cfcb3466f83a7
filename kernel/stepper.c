/* The stepping kernel (see stepper.h). */
#include "stepper.h"

#include <math.h>

/* fmi3Status numbers its values as fmi2Status does (OK 0, Warning 1, Discard 2, Error 3, Fatal 4) */
static int failed(int st) { return st > fmi2Warning; }

static int fail(vk_outcome *out, int32_t function, size_t fmu, int st, double t) {
    out->function = function;
    out->fmu = (int32_t)fmu;
    out->status = (int32_t)st;
    out->time = t;
    return 1;
}

/* v[j] = bus[source[j]], converting between the two integer types of Booleans */
static void gather(const vk_port *p) {
    const size_t n = p->n;
    const size_t *src = p->source;
    if (p->type == VK_DOUBLE) {
        double *v = p->values;
        const double *bus = p->bus;
        for (size_t j = 0; j < n; j++) v[j] = bus[src[j]];
    } else if (p->type == VK_INT32) {
        int32_t *v = p->values;
        if (p->bus_type == VK_INT32) {
            const int32_t *bus = p->bus;
            for (size_t j = 0; j < n; j++) v[j] = bus[src[j]];
        } else {
            const bool *bus = p->bus;
            for (size_t j = 0; j < n; j++) v[j] = bus[src[j]] ? 1 : 0;
        }
    } else {
        bool *v = p->values;
        if (p->bus_type == VK_BOOL8) {
            const bool *bus = p->bus;
            for (size_t j = 0; j < n; j++) v[j] = bus[src[j]];
        } else {
            const int32_t *bus = p->bus;
            for (size_t j = 0; j < n; j++) v[j] = bus[src[j]] != 0;
        }
    }
}

static const int32_t SET_FAILED[VK_NFAMILIES] = {VK_SET_REAL, VK_SET_INTEGER, VK_SET_BOOLEAN};
static const int32_t GET_FAILED[VK_NFAMILIES] = {VK_GET_REAL, VK_GET_INTEGER, VK_GET_BOOLEAN};

/* fmi2Set<family> or fmi3Set<family> of the port's values (set = 1), or Get (set = 0) */
static int transfer(const vk_fmu *f, int family, const vk_port *p, int set) {
    if (f->fmi_version == 3) {
        switch (family + 3 * set) {
        case VK_REAL: return ((fmi3GetFloat64TYPE *)f->get[VK_REAL])(f->component, p->vr, p->n, p->values, p->n);
        case VK_INTEGER: return ((fmi3GetInt32TYPE *)f->get[VK_INTEGER])(f->component, p->vr, p->n, p->values, p->n);
        case VK_BOOLEAN: return ((fmi3GetBooleanTYPE *)f->get[VK_BOOLEAN])(f->component, p->vr, p->n, p->values, p->n);
        case 3 + VK_REAL: return ((fmi3SetFloat64TYPE *)f->set[VK_REAL])(f->component, p->vr, p->n, p->values, p->n);
        case 3 + VK_INTEGER: return ((fmi3SetInt32TYPE *)f->set[VK_INTEGER])(f->component, p->vr, p->n, p->values, p->n);
        default: return ((fmi3SetBooleanTYPE *)f->set[VK_BOOLEAN])(f->component, p->vr, p->n, p->values, p->n);
        }
    }
    switch (family + 3 * set) {
    case VK_REAL: return ((fmi2GetRealTYPE *)f->get[VK_REAL])(f->component, p->vr, p->n, p->values);
    case VK_INTEGER: return ((fmi2GetIntegerTYPE *)f->get[VK_INTEGER])(f->component, p->vr, p->n, p->values);
    case VK_BOOLEAN: return ((fmi2GetBooleanTYPE *)f->get[VK_BOOLEAN])(f->component, p->vr, p->n, p->values);
    case 3 + VK_REAL: return ((fmi2SetRealTYPE *)f->set[VK_REAL])(f->component, p->vr, p->n, p->values);
    case 3 + VK_INTEGER: return ((fmi2SetIntegerTYPE *)f->set[VK_INTEGER])(f->component, p->vr, p->n, p->values);
    default: return ((fmi2SetBooleanTYPE *)f->set[VK_BOOLEAN])(f->component, p->vr, p->n, p->values);
    }
}

/* copy the connected inputs of f from their buses and set them */
static int set_inputs(const vk_fmu *f, size_t i, double t, vk_outcome *out) {
    for (int family = 0; family < VK_NFAMILIES; family++) {
        const vk_port *p = &f->inputs[family];
        if (!p->n) continue;
        gather(p);
        int st = transfer(f, family, p, 1);
        if (failed(st)) return fail(out, SET_FAILED[family], i, st, t);
    }
    return 0;
}

static int get_outputs(const vk_fmu *f, size_t i, double t, vk_outcome *out) {
    for (int family = 0; family < VK_NFAMILIES; family++) {
        const vk_port *p = &f->outputs[family];
        int st;
        if (p->n && failed(st = transfer(f, family, p, 0)))
            return fail(out, GET_FAILED[family], i, st, t);
    }
    return 0;
}

static int call_do_step(const vk_fmu *f, double t, double h) {
    if (f->fmi_version == 3)
        return ((fmi3DoStepTYPE *)f->do_step)(f->component, t, h, true,
                                                      f->event_handling_needed,
                                                      f->terminate_simulation, f->early_return,
                                                      f->last_successful_time);
    return ((fmi2DoStepTYPE *)f->do_step)(f->component, t, h, fmi2True);
}

/* over [t, t1]: one doStep, or m equal substeps (the engine's arithmetic, to the bit) */
static int do_step(const vk_fmu *f, size_t i, double t, double t1, vk_outcome *out) {
    const int64_t m = f->substeps;
    if (m == 1) {
        int st = call_do_step(f, t, t1 - t);
        return failed(st) ? fail(out, VK_DO_STEP, i, st, t) : 0;
    }
    for (int64_t j = 0; j < m; j++) {
        const double a = t + (t1 - t) * (double)j / (double)m;
        const double b = j == m - 1 ? t1 : t + (t1 - t) * (double)(j + 1) / (double)m;
        int st = call_do_step(f, a, b - a);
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
        if (r->type == VK_DOUBLE) {
            const double *bus = r->bus;
            for (size_t j = 0; j < r->n; j++) row[r->column[j]] = bus[r->position[j]];
        } else if (r->type == VK_INT32) {
            const int32_t *bus = r->bus;
            for (size_t j = 0; j < r->n; j++) row[r->column[j]] = (double)bus[r->position[j]];
        } else {
            const bool *bus = r->bus;
            for (size_t j = 0; j < r->n; j++) row[r->column[j]] = bus[r->position[j]] ? 1.0 : 0.0;
        }
    }
}

/* the first FMI 3.0 FMU (in stepping order) that asked to terminate in the last step, or -1 */
static long terminating(const vk_system *s) {
    for (size_t i = 0; i < s->n_fmus; i++)
        if (s->fmus[i].fmi_version == 3 && *s->fmus[i].terminate_simulation) return (long)i;
    return -1;
}

/* the first non-finite value on the Real bus, or -1 */
static long first_non_finite(const vk_system *s) {
    for (size_t j = 0; j < s->real_bus_size; j++)
        if (!isfinite(s->real_bus[j])) return (long)j;
    return -1;
}

/* family f's element types: Real double, Integer int32, Boolean int32 (FMI 2.0) or bool (3.0);
 * an input's bus of the same type, or of the other integer type for Booleans */
static int port_valid(const vk_port *p, int family, int fmi_version, int input) {
    if (!p->n) return 1;
    if (!p->vr || !p->values) return 0;
    const int32_t want = family == VK_REAL ? VK_DOUBLE
                         : family == VK_INTEGER || fmi_version == 2 ? VK_INT32 : VK_BOOL8;
    if (p->type != want) return 0;
    if (!input) return 1;
    if (!p->bus || !p->source) return 0;
    if (p->bus_type != p->type
        && (family != VK_BOOLEAN || (p->bus_type != VK_INT32 && p->bus_type != VK_BOOL8)))
        return 0;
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
    if (s->n_sources) {
        if (!s->source_position || !s->source_values || !s->source_bus) return 0;
        for (size_t j = 0; j < s->n_sources; j++)
            if (s->source_position[j] >= s->real_bus_size) return 0;
    }
    /* the rows this chunk writes: the grid points in (k_begin, k_end] */
    int64_t count = k_end / s->record_every - k_begin / s->record_every;
    if (k_end == s->n_steps && k_end > k_begin && k_end % s->record_every) count++;
    if ((uint64_t)(row_begin + count) > s->n_rows) return 0;
    for (size_t i = 0; i < s->n_fmus; i++) {
        const vk_fmu *f = &s->fmus[i];
        if (!f->do_step || f->substeps < 1 || (f->fmi_version != 2 && f->fmi_version != 3))
            return 0;
        if (f->fmi_version == 3 && (!f->event_handling_needed || !f->terminate_simulation
                                    || !f->early_return || !f->last_successful_time))
            return 0;
        for (int t = 0; t < VK_NFAMILIES; t++) {
            if (!f->set[t] || !f->get[t]) return 0;
            if (!port_valid(&f->inputs[t], t, f->fmi_version, 1)
                || !port_valid(&f->outputs[t], t, f->fmi_version, 0))
                return 0;
        }
    }
    for (size_t g = 0; g < s->n_records; g++) {
        const vk_record *r = &s->records[g];
        if (r->n && (!r->bus || !r->position || !r->column)) return 0;
        if (r->type != VK_DOUBLE && r->type != VK_INT32 && r->type != VK_BOOL8) return 0;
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
        if (s->n_sources) {
            const double *row = s->source_values + (size_t)(k - k_begin) * s->n_sources;
            for (size_t j = 0; j < s->n_sources; j++) s->source_bus[s->source_position[j]] = row[j];
        }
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
        const long quit = terminating(s);
        if (quit >= 0) {
            fail(out, VK_TERMINATED, (size_t)quit, fmi2OK, t);
            return out->function;
        }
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
