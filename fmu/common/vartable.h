/* The variable table machinery.  Each FMU has one file, variables.def, with one line per
 * variable:
 *
 *   VAR(type, name, vr, causality, variability, initial, start, unit, description)
 *
 *   type         Real | Integer | Boolean
 *   causality    parameter | input | output | local (calculated, continuous: derivatives
 *                and event indicators of Model Exchange, me.def)
 *   variability  fixed | tunable | discrete | continuous
 *   initial      exact | calculated | none   (none: inputs, which take no initial attribute)
 *   start        a number (Booleans: 0 or 1); ignored for calculated outputs
 *   unit         a unit of units.def, or "" (Integer and Boolean variables)
 *
 * From it come the struct that holds the values (Vars), the value-reference enum, the
 * descriptor table used by the get/set dispatch, the GUID and modelDescription.xml. */
#ifndef VSPHS_VARTABLE_H
#define VSPHS_VARTABLE_H

#include <stddef.h>

#define VSPHS_CTYPE_Real double
#define VSPHS_CTYPE_Integer int
#define VSPHS_CTYPE_Boolean int

/* The values of all variables, named as in modelDescription.xml. */
typedef struct Vars {
#define VAR(type, name, vr, caus, vari, init, start, unit, desc) VSPHS_CTYPE_##type name;
#include "variables.def"
#undef VAR
} Vars;

/* Value references. */
enum {
#define VAR(type, name, vr, caus, vari, init, start, unit, desc) VR_##name = vr,
#include "variables.def"
#undef VAR
    VR_END_OF_TABLE_
};

/* Positions in the table (0-based). */
enum {
#define VAR(type, name, vr, caus, vari, init, start, unit, desc) IDX_##name,
#include "variables.def"
#undef VAR
    N_VARS
};

typedef enum { VT_Real, VT_Integer, VT_Boolean } VarType;
typedef enum { CA_parameter, CA_input, CA_output, CA_local } Causality;
typedef enum { VA_fixed, VA_tunable, VA_discrete, VA_continuous } Variability;
typedef enum { IN_exact, IN_calculated, IN_none } Initial;

typedef struct VarInfo {
    const char *name;
    unsigned int vr;
    VarType type;
    Causality causality;
    Variability variability;
    Initial initial;
    double start;
    const char *unit;
    const char *description;
    size_t offset; /* of the value in Vars */
} VarInfo;

extern const VarInfo VAR_TABLE[N_VARS];

/* Position in VAR_TABLE of a value reference, -1 if unknown. */
int var_index(unsigned int vr);

/* Every variable at its start value (calculated outputs at 0). */
void vars_set_defaults(Vars *v);

#endif
