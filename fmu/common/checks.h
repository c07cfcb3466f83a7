/* Helpers for the models' parameter checks: each returns 0 if the value is acceptable, else 1
 * with msg = "<name> = <value>: expected <what>". */
#ifndef VSPHS_CHECKS_H
#define VSPHS_CHECKS_H

#include <stddef.h>

/* Writes the formatted message (if msg is not NULL) and returns 1. */
int check_report(char *msg, size_t len, const char *fmt, ...);

int check_finite(const char *name, double x, char *msg, size_t len);

/* A field of a model's state (ModelState) and what a computed value of it satisfies, for the
 * checks of a restored FMU state (model_check_state): one line per field, so that a field
 * added to the state gets its check by adding its line. */
typedef enum StateFieldKind {
    SF_REAL,   /* double, finite, in [min, max] */
    SF_COUNT,  /* double holding a whole number in [min, max] (max at most 2^53) */
    SF_U64,    /* uint64_t in [min, max] (max at most 2^53) */
    SF_FLAG    /* int, 0 or 1 */
} StateFieldKind;

typedef struct StateField {
    const char *name;
    size_t offset;       /* offsetof(ModelState, ...) */
    StateFieldKind kind;
    double min, max;
    const char *unit;    /* for the message */
} StateField;

/* 2^53: every whole number up to it is a double exactly, so counts stay exact below it. */
#define CHECK_EXACT_COUNT_MAX 9007199254740992.0

/* Every field of the table in the state at `base` (a ModelState); 0, or 1 with msg
 * "<name> = <value> <unit>: expected <what>". */
int check_state_fields(const void *base, const StateField *fields, size_t n, char *msg,
                       size_t len);

#endif
