#include "vartable.h"

const VarInfo VAR_TABLE[N_VARS] = {
#define VAR(type, name, vr, caus, vari, init, start, unit, desc) \
    {#name, vr, VT_##type, CA_##caus, VA_##vari, IN_##init, start, unit, desc, offsetof(Vars, name)},
#include "variables.def"
#undef VAR
};

int var_index(unsigned int vr) {
    switch (vr) {
#define VAR(type, name, vr, caus, vari, init, start, unit, desc) \
    case VR_##name: return IDX_##name;
#include "variables.def"
#undef VAR
    default: return -1;
    }
}

void vars_set_defaults(Vars *v) {
#define VAR(type, name, vr, caus, vari, init, start, unit, desc) \
    v->name = (VSPHS_CTYPE_##type)(IN_##init == IN_calculated ? 0 : (start));
#include "variables.def"
#undef VAR
}

#include "model.h"
#if defined(MODEL_HAS_ME) && MODEL_HAS_ME
#include "me_table.h"

const MeState ME_STATES[N_STATES + 1] = {
#define STATE(s, d, nominal) {IDX_##s, IDX_##d, nominal},
#define EVENT_INDICATOR(z)
#include "me.def"
#undef STATE
#undef EVENT_INDICATOR
    {-1, -1, 0.0}};

const int ME_EVENT_INDICATORS[N_EVENT_INDICATORS + 1] = {
#define STATE(s, d, nominal)
#define EVENT_INDICATOR(z) IDX_##z,
#include "me.def"
#undef STATE
#undef EVENT_INDICATOR
    -1};
#endif
