#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "core.h"

/* FNV-1a, 64 bit. */
static uint64_t fnv1a(uint64_t h, const char *s) {
    for (; *s; s++) {
        h ^= (unsigned char)*s;
        h *= 0x100000001b3ULL;
    }
    return h;
}

/* Two FNV-1a hashes with different offsets over a canonical text of the interface. */
void core_guid(char out[39]) {
    uint64_t a = 0xcbf29ce484222325ULL, b = 0x84222325cbf29ce4ULL;
    char line[512];
    a = fnv1a(a, MODEL_IDENTIFIER);
    b = fnv1a(b, MODEL_IDENTIFIER);
#if VSPHS_FMI_VERSION == 3
    a = fnv1a(a, "|fmi3");
    b = fnv1a(b, "|fmi3");
#endif
    for (int i = 0; i < N_VARS; i++) {
        const VarInfo *x = &VAR_TABLE[i];
        snprintf(line, sizeof line, "|%s;%u;%d;%d;%d;%d;%.17g;%.17g;%.17g;%.17g;%s;%d", x->name,
                 x->vr, (int)x->type, (int)x->causality, (int)x->variability, (int)x->initial,
                 x->start, x->min, x->max, x->nominal, x->unit, x->enum_type);
        a = fnv1a(a, line);
        b = fnv1a(b, line);
    }
    for (int i = 0; i < N_ENUM_TYPES; i++) {
        snprintf(line, sizeof line, "|T%s", ENUM_TYPES[i].name);
        a = fnv1a(a, line);
        b = fnv1a(b, line);
    }
    for (int i = 0; i < N_ENUM_ITEMS; i++) {
        snprintf(line, sizeof line, "|I%d;%d;%s", ENUM_ITEMS[i].enum_type, ENUM_ITEMS[i].value,
                 ENUM_ITEMS[i].name);
        a = fnv1a(a, line);
        b = fnv1a(b, line);
    }
    snprintf(out, 39, "{%08x-%04x-%04x-%04x-%012llx}", (unsigned)(a >> 32),
             (unsigned)((a >> 16) & 0xffffu), (unsigned)(a & 0xffffu), (unsigned)(b >> 48),
             (unsigned long long)(b & 0xffffffffffffULL));
}
