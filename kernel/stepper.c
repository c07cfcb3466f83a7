/* The stepping kernel (see stepper.h). */
#include "stepper.h"

#include <math.h>

static int failed(fmi2Status st) { return st > fmi2Warning; }

static int fail(vk_outcome *out, int32_t function, size_t fmu, fmi2Status st) {
    out->function = function;
    out->fmu = (int32_t)fmu;
    out->status = (int32_t)st;
    return 1;
}

/* copy the connected inputs of f from the bus and set them */
static int set_inputs(const vk_system *s, const vk_fmu *f, size_t i, vk_outcome *out) {
    const vk_port *p = &f->inputs[VK_REAL];
    if (p->n) {
        fmi2Real *v = p->values;
        const fmi2Real *bus = s->bus[VK_REAL];
        for (size_t j = 0; j < p->n; j++) v[j] = bus[p->source[j]];
        fmi2Status st = f->set_real(f->component, p->vr, p->n, v);
        if (failed(st)) return fail(out, VK_SET_REAL, i, st);
    }
    p = &f->inputs[VK_INTEGER];
    if (p->n) {
        fmi2Integer *v = p->values;
        const fmi2Integer *bus = s->bus[VK_INTEGER];
        for (size_t j = 0; j < p->n; j++) v[j] = bus[p->source[j]];
        fmi2Status st = f->set_integer(f->component, p->vr, p->n, v);
        if (failed(st)) return fail(out, VK_SET_INTEGER, i, st);
    }
    p = &f->inputs[VK_BOOLEAN];
    if (p->n) {
        fmi2Boolean *v = p->values;
        const fmi2Boolean *bus = s->bus[VK_BOOLEAN];
        for (size_t j = 0; j < p->n; j++) v[j] = bus[p->source[j]];
        fmi2Status st = f->set_boolean(f->component, p->vr, p->n, v);
        if (failed(st)) return fail(out, VK_SET_BOOLEAN, i, st);
    }
    return 0;
}

static int get_outputs(const vk_fmu *f, size_t i, vk_outcome *out) {
    const vk_port *p = &f->outputs[VK_REAL];
    fmi2Status st;
    if (p->n && failed(st = f->get_real(f->component, p->vr, p->n, p->values)))
        return fail(out, VK_GET_REAL, i, st);
    p = &f->outputs[VK_INTEGER];
    if (p->n && failed(st = f->get_integer(f->component, p->vr, p->n, p->values)))
        return fail(out, VK_GET_INTEGER, i, st);
    p = &f->outputs[VK_BOOLEAN];
    if (p->n && failed(st = f->get_boolean(f->component, p->vr, p->n, p->values)))
        return fail(out, VK_GET_BOOLEAN, i, st);
    return 0;
}

static int do_step(const vk_fmu *f, size_t i, double t, double h, vk_outcome *out) {
    fmi2Status st = f->do_step(f->component, t, h, fmi2True);
    return failed(st) ? fail(out, VK_DO_STEP, i, st) : 0;
}

static int step(const vk_system *s, double t, double h, vk_outcome *out) {
    if (s->jacobi) {
        for (size_t i = 0; i < s->n_fmus; i++)
            if (set_inputs(s, &s->fmus[i], i, out)) return 1;
        for (size_t i = 0; i < s->n_fmus; i++)
            if (do_step(&s->fmus[i], i, t, h, out)) return 1;
        for (size_t i = 0; i < s->n_fmus; i++)
            if (get_outputs(&s->fmus[i], i, out)) return 1;
        return 0;
    }
    for (size_t i = 0; i < s->n_fmus; i++) {
        const vk_fmu *f = &s->fmus[i];
        if (set_inputs(s, f, i, out) || do_step(f, i, t, h, out) || get_outputs(f, i, out))
            return 1;
    }
    return 0;
}

static void record(const vk_system *s, double *row) {
    const fmi2Real *real = s->bus[VK_REAL];
    for (size_t j = 0; j < s->n_record[VK_REAL]; j++)
        row[s->record_column[VK_REAL][j]] = real[s->record_bus[VK_REAL][j]];
    const fmi2Integer *integer = s->bus[VK_INTEGER];
    for (size_t j = 0; j < s->n_record[VK_INTEGER]; j++)
        row[s->record_column[VK_INTEGER][j]] = (double)integer[s->record_bus[VK_INTEGER][j]];
    const fmi2Boolean *boolean = s->bus[VK_BOOLEAN];
    for (size_t j = 0; j < s->n_record[VK_BOOLEAN]; j++)
        row[s->record_column[VK_BOOLEAN][j]] = (double)boolean[s->record_bus[VK_BOOLEAN][j]];
}

/* the first non-finite Real on the bus, or -1 */
static long first_non_finite(const vk_system *s) {
    const fmi2Real *real = s->bus[VK_REAL];
    for (size_t j = 0; j < s->bus_size[VK_REAL]; j++)
        if (!isfinite(real[j])) return (long)j;
    return -1;
}

static int valid(const vk_system *s, const double *times, const double *rows, int64_t k_begin,
                 int64_t k_end) {
    if (!s || !times || !rows || k_begin < 0 || k_end < k_begin) return 0;
    if (s->n_fmus && !s->fmus) return 0;
    for (size_t i = 0; i < s->n_fmus; i++) {
        const vk_fmu *f = &s->fmus[i];
        if (!f->do_step || !f->set_real || !f->set_integer || !f->set_boolean || !f->get_real
            || !f->get_integer || !f->get_boolean)
            return 0;
        for (int t = 0; t < VK_NTYPES; t++) {
            if (f->inputs[t].n && (!f->inputs[t].vr || !f->inputs[t].values || !f->inputs[t].source))
                return 0;
            for (size_t j = 0; j < f->inputs[t].n; j++)
                if (f->inputs[t].source[j] >= s->bus_size[t]) return 0;
            if (f->outputs[t].n && (!f->outputs[t].vr || !f->outputs[t].values)) return 0;
        }
    }
    for (int t = 0; t < VK_NTYPES; t++) {
        if (s->bus_size[t] && !s->bus[t]) return 0;
        for (size_t j = 0; j < s->n_record[t]; j++)
            if (s->record_bus[t][j] >= s->bus_size[t] || s->record_column[t][j] == 0
                || s->record_column[t][j] >= s->n_columns)
                return 0;
    }
    return 1;
}

int32_t vk_step_chunk(const vk_system *s, const double *times, double *rows, int64_t k_begin,
                      int64_t k_end, vk_outcome *out) {
    if (!out) return VK_BAD_ARGUMENTS;
    out->steps_done = 0;
    out->function = VK_OK;
    out->fmu = -1;
    out->status = fmi2OK;
    out->index = -1;
    if (!valid(s, times, rows, k_begin, k_end)) {
        out->function = VK_BAD_ARGUMENTS;
        return out->function;
    }
    for (int64_t k = k_begin; k < k_end; k++) {
        const double t = times[k];
        if (step(s, t, times[k + 1] - t, out)) return out->function;
        record(s, rows + (size_t)(k + 1) * s->n_columns);
        if (s->check_finite) {
            long bad = first_non_finite(s);
            if (bad >= 0) {
                out->function = VK_NON_FINITE;
                out->status = fmi2Error;
                out->index = (int32_t)bad;
                return out->function;
            }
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
    case 3: return sizeof(vk_outcome);
    default: return 0;
    }
}
