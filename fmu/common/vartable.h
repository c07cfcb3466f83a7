/* The variable table machinery.  Each FMU has one file, variables.def, with one line per
 * variable and per enumeration type:
 *
 *   VAR(type, name, vr, causality, variability, initial, start, min, max, nominal, unit, description)
 *   EVAR(name, vr, causality, variability, start, enumeration type, description)
 *   ENUM_TYPE(name, description)
 *   ENUM_ITEM(enumeration type, value, C_NAME, "item name", description)
 *
 *   type         Real | Integer | Boolean (VAR); EVAR declares an Enumeration variable, whose
 *                values are the items of its type (initial = exact)
 *   causality    parameter | input | output | local (continuous calculated Reals: the state
 *                derivatives and event indicators of Model Exchange, me.def)
 *   variability  fixed | tunable | discrete | continuous
 *   initial      exact | calculated | none   (none: inputs, which take no initial attribute)
 *   start        a number (Booleans: 0 or 1); ignored for calculated outputs
 *   min, max     the declared range (inclusive), or NO_MIN / NO_MAX; every parameter and input
 *                of type Real or Integer declares both (md_gen checks it).  The FMU refuses a
 *                value outside: Integers and Enumerations at fmi2SetInteger, Reals when the
 *                parameters are checked (fmi2ExitInitializationMode, a tunable change, an FMU
 *                state restored) and inputs at each fmi2DoStep (vars_check_range)
 *   nominal      Real only: a typical magnitude, or NO_NOMINAL
 *   unit         a unit of units.def, or "" (Integer and Boolean variables)
 *
 * From it come the struct that holds the values (Vars), the value-reference enum, the
 * descriptor tables used by the get/set dispatch and the range checks, the GUID and
 * modelDescription.xml (FMI 2.0 TypeDefinitions/Enumeration; the item table maps one to one
 * onto FMI 3.0 EnumerationType). */
#ifndef VSPHS_VARTABLE_H
#define VSPHS_VARTABLE_H

#include <math.h>
#include <stddef.h>

#define NO_MIN (-HUGE_VAL)
#define NO_MAX HUGE_VAL
#define NO_NOMINAL 0.0

#define VSPHS_CTYPE_Real double
#define VSPHS_CTYPE_Integer int
#define VSPHS_CTYPE_Boolean int
#define VSPHS_CTYPE_Enumeration int

/* Each expansion of variables.def defines VARX (every column, etype = the enumeration type or
 * NoEnum), ENUM_TYPE and ENUM_ITEM and includes "vardef.h", which undefines them again. */

/* The values of all variables, named as in modelDescription.xml. */
typedef struct Vars {
#define VARX(type, name, vr, caus, vari, init, start, min, max, nom, unit, etype, desc) \
    VSPHS_CTYPE_##type name;
#include "vardef.h"
} Vars;

/* Value references. */
enum {
#define VARX(type, name, vr, caus, vari, init, start, min, max, nom, unit, etype, desc) VR_##name = vr,
#include "vardef.h"
    VR_END_OF_TABLE_
};

/* Positions in the table (0-based). */
enum {
#define VARX(type, name, vr, caus, vari, init, start, min, max, nom, unit, etype, desc) IDX_##name,
#include "vardef.h"
    N_VARS
};

/* Enumeration types: ET_<name> is the position in ENUM_TYPES. */
enum {
    ET_NoEnum = -1,
#define ENUM_TYPE(name, desc) ET_##name,
#include "vardef.h"
    N_ENUM_TYPES
};

/* Enumeration items, in the order of variables.def. */
enum {
#define ENUM_ITEM(etype, value, id, name, desc) EI_##etype##_##value,
#include "vardef.h"
    N_ENUM_ITEMS
};

/* The items' values as named constants, <type>_<C_NAME> (ControllerMode_DESO_OFRBC = 1):
 * code names an item by these, never by its number. */
enum {
#define ENUM_ITEM(etype, value, id, name, desc) etype##_##id = value,
#include "vardef.h"
    ENUM_CONSTANTS_END_
};

typedef enum { VT_Real, VT_Integer, VT_Boolean, VT_Enumeration } VarType;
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
    double min, max;  /* NO_MIN, NO_MAX if unbounded */
    double nominal;   /* NO_NOMINAL if none */
    const char *unit;
    int enum_type;    /* position in ENUM_TYPES, ET_NoEnum unless type is VT_Enumeration */
    const char *description;
    size_t offset;    /* of the value in Vars */
} VarInfo;

typedef struct EnumTypeInfo {
    const char *name;
    const char *description;
} EnumTypeInfo;

typedef struct EnumItemInfo {
    int enum_type;    /* position in ENUM_TYPES */
    int value;
    const char *name;
    const char *description;
} EnumItemInfo;

extern const VarInfo VAR_TABLE[N_VARS];
/* One sentinel entry beyond the last (name NULL), so that a model without enumerations
 * still has valid arrays. */
extern const EnumTypeInfo ENUM_TYPES[N_ENUM_TYPES + 1];
extern const EnumItemInfo ENUM_ITEMS[N_ENUM_ITEMS + 1];

/* Position in VAR_TABLE of a value reference, -1 if unknown. */
int var_index(unsigned int vr);

/* Position in VAR_TABLE of a variable name, -1 if unknown. */
int var_index_by_name(const char *name);

/* Every variable at its start value (calculated outputs at 0). */
void vars_set_defaults(Vars *v);

/* The item of enumeration type et with this value, NULL if there is none. */
const EnumItemInfo *enum_item(int et, int value);

/* Smallest and largest item value of enumeration type et. */
void enum_range(int et, int *lo, int *hi);

/* The value of variable x in v as a double (Integer, Boolean, Enumeration converted). */
double vars_value(const Vars *v, const VarInfo *x);

/* 0 if `value` is acceptable for x by its declared type and range (Reals also finite,
 * Enumerations one of their items), else 1 with msg = "<name> = <value>: expected ...". */
int var_check_value(const VarInfo *x, double value, char *msg, size_t len);

/* 0 if value is finite, else 1 with msg = "<name> = <value>: expected a finite number". */
int var_check_finite(const VarInfo *x, double value, char *msg, size_t len);

/* Checks every variable whose causality is in `causalities` (a bit mask of 1 << CA_*)
 * with var_check_value; the first failure wins.  Returns 0 or 1. */
int vars_check_range(const Vars *v, unsigned int causalities, char *msg, size_t len);

#define VARS_PARAMETERS (1u << CA_parameter)
#define VARS_INPUTS (1u << CA_input)

#endif
