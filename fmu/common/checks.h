/* Helpers for the models' parameter checks: each returns 0 if the value is acceptable, else 1
 * with msg = "<name> = <value>: expected <what>". */
#ifndef VSPHS_CHECKS_H
#define VSPHS_CHECKS_H

#include <stddef.h>

/* Writes the formatted message (if msg is not NULL) and returns 1. */
int check_report(char *msg, size_t len, const char *fmt, ...);

int check_finite(const char *name, double x, char *msg, size_t len);

#endif
