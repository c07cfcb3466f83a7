#include "vartable.h"

#include <stdio.h>
#include <string.h>

const VarInfo VAR_TABLE[N_VARS] = {
#define VARX(type, name, vr, caus, vari, init, start, min, max, nom, unit, etype, desc)            \
    {#name, vr, VT_##type, CA_##caus, VA_##vari, IN_##init, start, min, max, nom, unit, ET_##etype, \
     desc, offsetof(Vars, name)},
#include "vardef.h"
};

const EnumTypeInfo ENUM_TYPES[N_ENUM_TYPES + 1] = {
#define ENUM_TYPE(name, desc) {#name, desc},
#include "vardef.h"
    {NULL, NULL}
};

const EnumItemInfo ENUM_ITEMS[N_ENUM_ITEMS + 1] = {
#define ENUM_ITEM(etype, value, id, name, desc) {ET_##etype, value, name, desc},
#include "vardef.h"
    {ET_NoEnum, 0, NULL, NULL}
};

int var_index(unsigned int vr) {
    switch (vr) {
#define VARX(type, name, vr, caus, vari, init, start, min, max, nom, unit, etype, desc) \
    case VR_##name: return IDX_##name;
#include "vardef.h"
    default: return -1;
    }
}

int var_index_by_name(const char *name) {
    for (int i = 0; i < N_VARS; i++)
        if (strcmp(VAR_TABLE[i].name, name) == 0) return i;
    return -1;
}

void vars_set_defaults(Vars *v) {
#define VARX(type, name, vr, caus, vari, init, start, min, max, nom, unit, etype, desc) \
    v->name = (VSPHS_CTYPE_##type)(IN_##init == IN_calculated ? 0 : (start));
#include "vardef.h"
}

const EnumItemInfo *enum_item(int et, int value) {
    for (int i = 0; i < N_ENUM_ITEMS; i++)
        if (ENUM_ITEMS[i].enum_type == et && ENUM_ITEMS[i].value == value) return &ENUM_ITEMS[i];
    return NULL;
}

void enum_range(int et, int *lo, int *hi) {
    int found = 0;
    for (int i = 0; i < N_ENUM_ITEMS; i++) {
        if (ENUM_ITEMS[i].enum_type != et) continue;
        int x = ENUM_ITEMS[i].value;
        if (!found || x < *lo) *lo = x;
        if (!found || x > *hi) *hi = x;
        found = 1;
    }
    if (!found) *lo = *hi = 0;
}

double vars_value(const Vars *v, const VarInfo *x) {
    const char *p = (const char *)v + x->offset;
    return x->type == VT_Real ? *(const double *)p : (double)*(const int *)p;
}

/* "a, b or c (1 = a, ...)" for the items of et */
static void list_items(int et, char *buf, size_t len) {
    size_t n = 0;
    buf[0] = '\0';
    int count = 0, k = 0;
    for (int i = 0; i < N_ENUM_ITEMS; i++) count += ENUM_ITEMS[i].enum_type == et;
    for (int i = 0; i < N_ENUM_ITEMS && n < len; i++) {
        const EnumItemInfo *e = &ENUM_ITEMS[i];
        if (e->enum_type != et) continue;
        k++;
        int w = snprintf(buf + n, len - n, "%s%d (%s)", k == 1 ? "" : (k == count ? " or " : ", "),
                         e->value, e->name);
        if (w < 0) break;
        n += (size_t)w;
    }
}

int var_check_value(const VarInfo *x, double value, char *msg, size_t len) {
    const char *why = NULL;
    char items[512];
    switch (x->type) {
    case VT_Enumeration:
        if (enum_item(x->enum_type, (int)value) && value == (double)(int)value) return 0;
        list_items(x->enum_type, items, sizeof items);
        if (msg && len) snprintf(msg, len, "%s = %.16g: expected one of the items of %s: %s",
                                 x->name, value, ENUM_TYPES[x->enum_type].name, items);
        return 1;
    case VT_Boolean:
        return 0;
    case VT_Real:
        if (!isfinite(value)) why = "a finite number";
        break;
    case VT_Integer: break;
    }
    if (!why && value >= x->min && value <= x->max) return 0;
    if (msg && len) {
        if (why)
            snprintf(msg, len, "%s = %.16g: expected %s", x->name, value, why);
        else
            snprintf(msg, len, "%s = %.16g: expected a value in [%.16g, %.16g] (its declared min "
                     "and max)", x->name, value, x->min, x->max);
    }
    return 1;
}

int vars_check_range(const Vars *v, unsigned int causalities, char *msg, size_t len) {
    for (int i = 0; i < N_VARS; i++) {
        const VarInfo *x = &VAR_TABLE[i];
        if (!(causalities & (1u << x->causality))) continue;
        if (var_check_value(x, vars_value(v, x), msg, len)) return 1;
    }
    return 0;
}

int var_check_finite(const VarInfo *x, double value, char *msg, size_t len) {
    if (isfinite(value)) return 0;
    if (msg && len) snprintf(msg, len, "%s = %.16g: expected a finite number", x->name, value);
    return 1;
}

#include "model.h"
#if defined(MODEL_HAS_ME) && MODEL_HAS_ME
#include "me_table.h"

const MeState ME_STATES[N_STATES + 1] = {
#define STATE(s, d) {IDX_##s, IDX_##d},
#define EVENT_INDICATOR(z)
#include "me.def"
#undef STATE
#undef EVENT_INDICATOR
    {-1, -1}};

const int ME_EVENT_INDICATORS[N_EVENT_INDICATORS + 1] = {
#define STATE(s, d)
#define EVENT_INDICATOR(z) IDX_##z,
#include "me.def"
#undef STATE
#undef EVENT_INDICATOR
    -1};
#endif
