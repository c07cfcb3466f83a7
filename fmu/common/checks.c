#include "checks.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>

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
