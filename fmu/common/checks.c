#include "checks.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

int check_report(char *msg, size_t len, const char *fmt, ...) {
    if (msg != NULL && len > 0) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(msg, len, fmt, ap);
        va_end(ap);
    }
    return 1;
}

int check_finite(const char *name, double x, char *msg, size_t len) {
    return isfinite(x) ? 0 : check_report(msg, len, "%s = %.16g: expected a finite number", name, x);
}

static double field_value(const void *base, const StateField *f) {
    const char *p = (const char *)base + f->offset;
    if (f->kind == SF_U64) {
        uint64_t u;
        memcpy(&u, p, sizeof u);
        return (double)u; /* rounds above 2^53, where it is refused anyway */
    }
    if (f->kind == SF_FLAG) {
        int i;
        memcpy(&i, p, sizeof i);
        return (double)i;
    }
    double x;
    memcpy(&x, p, sizeof x);
    return x;
}

int check_state_fields(const void *base, const StateField *fields, size_t n, char *msg,
                       size_t len) {
    for (size_t i = 0; i < n; i++) {
        const StateField *f = &fields[i];
        const double x = field_value(base, f);
        const char *unit = f->unit && f->unit[0] ? f->unit : "";
        const char *sep = unit[0] ? " " : "";
        if (f->kind == SF_FLAG) {
            if (x != 0.0 && x != 1.0)
                return check_report(msg, len, "%s = %.16g: expected 0 or 1", f->name, x);
            continue;
        }
        if (!isfinite(x) || !(x >= f->min && x <= f->max))
            return check_report(msg, len, "%s = %.16g%s%s: expected a finite number in [%.16g, "
                                "%.16g]", f->name, x, sep, unit, f->min, f->max);
        if (f->kind != SF_REAL && x != floor(x))
            return check_report(msg, len, "%s = %.16g: expected a whole number", f->name, x);
    }
    return 0;
}
