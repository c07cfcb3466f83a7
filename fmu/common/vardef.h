/* One expansion of the model's variables.def (no include guard: included once per expansion).
 * The includer defines what it needs of VARX, ENUM_TYPE and ENUM_ITEM (see vartable.h); the
 * others expand to nothing.  VAR and EVAR are mapped onto VARX here, and everything is
 * undefined afterwards. */
#ifndef VARX
#define VARX(type, name, vr, caus, vari, init, start, min, max, nom, unit, etype, desc)
#endif
#ifndef ENUM_TYPE
#define ENUM_TYPE(name, desc)
#endif
#ifndef ENUM_ITEM
#define ENUM_ITEM(etype, value, id, name, desc)
#endif
#define VAR(type, name, vr, caus, vari, init, start, min, max, nom, unit, desc) \
    VARX(type, name, vr, caus, vari, init, start, min, max, nom, unit, NoEnum, desc)
#define EVAR(name, vr, caus, vari, start, etype, desc) \
    VARX(Enumeration, name, vr, caus, vari, exact, start, NO_MIN, NO_MAX, NO_NOMINAL, "", etype, desc)
#include "variables.def"
#undef VAR
#undef EVAR
#undef VARX
#undef ENUM_TYPE
#undef ENUM_ITEM
