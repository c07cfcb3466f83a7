/* Writes a model's modelDescription.xml from its variable table (the same table the FMU's
 * get/set dispatch and GUID come from).
 *
 *   md_gen OUTPUT.xml SOURCE.c...                       FMI 2.0: the sources go to <SourceFiles>
 *   md_gen OUTPUT.xml -b buildDescription.xml SOURCE.c... FMI 3.0: the sources go to the build
 *                                                       description (sources/buildDescription.xml)
 *
 * Built with VSPHS_FMI_VERSION=3 it writes the FMI 3.0 description (the second
 * write_model_description), else FMI 2.0.  Models with MODEL_HAS_ME get a ModelExchange element
 * beside CoSimulation, the derivative attributes of their state derivatives (me.def) and the
 * ModelStructure of Model Exchange.
 *
 * Fails when a variable uses a unit missing from units.def or breaks an FMI rule on the
 * combination of causality, variability and initial. */
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"

typedef struct Unit {
    const char *name;
    int exp[8];
} Unit;

static const Unit UNITS[] = {
#define UNIT(name, kg, m, s, A, K, mol, cd, rad) {name, {kg, m, s, A, K, mol, cd, rad}},
#define DISPLAY(unit, name, factor, is_default)
#include "units.def"
#undef DISPLAY
#undef UNIT
};

typedef struct DisplayUnit {
    const char *unit, *name;
    double factor;
    int is_default;
} DisplayUnit;

static const DisplayUnit DISPLAY_UNITS[] = {
#define UNIT(name, kg, m, s, A, K, mol, cd, rad)
#define DISPLAY(unit, name, factor, is_default) {unit, name, factor, is_default},
#include "units.def"
#undef DISPLAY
#undef UNIT
};
#define N_DISPLAY_UNITS (sizeof DISPLAY_UNITS / sizeof DISPLAY_UNITS[0])
static const char *const BASE_UNITS[8] = {"kg", "m", "s", "A", "K", "mol", "cd", "rad"};
#define N_UNITS (sizeof UNITS / sizeof UNITS[0])

static const char *const CAUSALITY[] = {"parameter", "input", "output", "local"};
static const char *const VARIABILITY[] = {"fixed", "tunable", "discrete", "continuous"};
static const char *const INITIAL[] = {"exact", "calculated", ""};
#if VSPHS_FMI_VERSION == 3
static const char *const TYPE[] = {"Float64", "Int32", "Boolean", "Enumeration"};
#else
static const char *const TYPE[] = {"Real", "Integer", "Boolean", "Enumeration"};
#endif

#if MODEL_HAS_ME
#define N_EVENT_INDICATORS_OR_0 ((int)N_EVENT_INDICATORS)
#else
#define N_EVENT_INDICATORS_OR_0 0
#endif

/* Position in the table of the state whose derivative is variable i, -1 if none. */
static int derivative_of(int i) {
#if MODEL_HAS_ME
    for (int k = 0; k < N_STATES; k++)
        if (ME_STATES[k].derivative == i) return ME_STATES[k].state;
#else
    (void)i;
#endif
    return -1;
}

/* Is variable i a continuous state or a state derivative? */
static int state_or_derivative(int i) {
#if MODEL_HAS_ME
    for (int k = 0; k < N_STATES; k++)
        if (ME_STATES[k].state == i || ME_STATES[k].derivative == i) return 1;
#else
    (void)i;
#endif
    return 0;
}

/* In co-simulation outputs change only in DoStep: no direct feedthrough from the inputs
 * (dependencies=""); with Model Exchange they follow states and inputs, so the attribute is
 * left out (depends on everything). */
static const char *output_dependencies(void) { return MODEL_HAS_ME ? "" : " dependencies=\"\""; }

static void xml_text(FILE *f, const char *s) {
    for (; *s; s++) {
        switch (*s) {
        case '&': fputs("&amp;", f); break;
        case '<': fputs("&lt;", f); break;
        case '>': fputs("&gt;", f); break;
        case '"': fputs("&quot;", f); break;
        default: fputc(*s, f);
        }
    }
}

static int unit_used(const char *name) {
    for (int i = 0; i < N_VARS; i++)
        if (!strcmp(VAR_TABLE[i].unit, name)) return 1;
    return VSPHS_FMI_VERSION == 3 && !strcmp(name, "s"); /* FMI 3.0: the time variable */
}

static int check_table(void) {
    int bad = 0;
    for (int i = 0; i < N_VARS; i++) {
        const VarInfo *x = &VAR_TABLE[i];
        int unit_known = x->unit[0] == '\0';
        for (size_t u = 0; u < N_UNITS; u++) unit_known |= !strcmp(UNITS[u].name, x->unit);
        const char *why = NULL;
        if (!unit_known) why = "its unit is not in units.def";
        else if (x->type == VT_Real && x->unit[0] == '\0') why = "a Real needs a unit";
        else if (x->type != VT_Real && x->unit[0] != '\0') why = "only Real variables take a unit";
        else if (x->causality == CA_input && x->initial != IN_none) why = "inputs take initial = none";
        else if (x->causality == CA_output && x->initial != IN_calculated) why = "outputs are calculated";
        else if (x->causality == CA_local && (x->initial != IN_calculated || x->variability != VA_continuous || x->type != VT_Real))
            why = "locals are continuous calculated Reals";
        else if (state_or_derivative(i) && derivative_of(i) < 0 && !(x->nominal > 0.0))
            why = "a continuous state (me.def) declares its nominal value";
        else if (x->causality == CA_parameter && (x->initial != IN_exact || x->variability > VA_tunable))
            why = "parameters are fixed or tunable with initial = exact";
        else if (x->causality != CA_parameter && x->variability <= VA_tunable)
            why = "inputs and outputs are discrete or continuous";
        else if (x->type != VT_Real && x->variability == VA_continuous)
            why = "only Real variables may be continuous";
        else if ((x->type == VT_Real || x->type == VT_Integer) && x->causality != CA_output &&
                 x->causality != CA_local &&
                 !(isfinite(x->min) && isfinite(x->max)))
            why = "every Real or Integer parameter and input declares a finite min and max";
        else if (!(x->min <= x->max))
            why = "min > max";
        else if (x->initial != IN_calculated && (x->start < x->min || x->start > x->max))
            why = "its start value lies outside [min, max]";
        else if (x->type == VT_Integer && ((isfinite(x->min) && (x->min != floor(x->min) || x->min < INT_MIN)) ||
                                           (isfinite(x->max) && (x->max != floor(x->max) || x->max > INT_MAX))))
            why = "an Integer's min and max are 32-bit integers";
        else if (x->type != VT_Real && x->nominal != NO_NOMINAL)
            why = "only Real variables take a nominal value";
        else if (x->type == VT_Real && x->nominal < 0.0)
            why = "a nominal value is > 0";
        else if (x->type == VT_Boolean && (isfinite(x->min) || isfinite(x->max)))
            why = "a Boolean takes no min or max";
        else if ((x->type == VT_Enumeration) != (x->enum_type != ET_NoEnum))
            why = "an Enumeration variable (EVAR) names its enumeration type, nothing else does";
        else if (x->type == VT_Enumeration && !enum_item(x->enum_type, (int)x->start))
            why = "its start value is not an item of its enumeration type";
        for (int j = 0; j < i && !why; j++) {
            if (VAR_TABLE[j].vr == x->vr) why = "its value reference is used twice";
            if (!strcmp(VAR_TABLE[j].name, x->name)) why = "its name is used twice";
        }
        if (why) {
            fprintf(stderr, "md_gen: %s: variable %s: %s\n", MODEL_IDENTIFIER, x->name, why);
            bad = 1;
        }
    }
    for (int t = 0; t < N_ENUM_TYPES; t++) {
        int n = 0;
        for (int i = 0; i < N_ENUM_ITEMS; i++) {
            const EnumItemInfo *e = &ENUM_ITEMS[i];
            if (e->enum_type != t) continue;
            n++;
            for (int j = 0; j < i; j++)
                if (ENUM_ITEMS[j].enum_type == t &&
                    (ENUM_ITEMS[j].value == e->value || !strcmp(ENUM_ITEMS[j].name, e->name))) {
                    fprintf(stderr, "md_gen: %s: enumeration %s: item %s (%d) repeats a value or "
                            "a name\n", MODEL_IDENTIFIER, ENUM_TYPES[t].name, e->name, e->value);
                    bad = 1;
                }
        }
        if (n == 0) {
            fprintf(stderr, "md_gen: %s: enumeration %s has no items\n", MODEL_IDENTIFIER,
                    ENUM_TYPES[t].name);
            bad = 1;
        }
    }
    return bad;
}

/* A number as FMI writes it: shortest form that reads back to the same double. */
static void write_number(FILE *f, const char *attr, double x) {
    char buf[40];
    for (int prec = 1; prec <= 17; prec++) {
        snprintf(buf, sizeof buf, "%.*g", prec, x);
        if (strtod(buf, NULL) == x) break;
    }
    fprintf(f, " %s=\"%s\"", attr, buf);
}

/* The units the variables use, with their display units (the same in FMI 2.0 and 3.0). */
static void write_units(FILE *f) {
    fputs("  <UnitDefinitions>\n", f);
    for (size_t u = 0; u < N_UNITS; u++) {
        if (!unit_used(UNITS[u].name)) continue;
        fputs("    <Unit name=\"", f);
        xml_text(f, UNITS[u].name);
        fputs("\"><BaseUnit", f);
        for (int k = 0; k < 8; k++)
            if (UNITS[u].exp[k]) fprintf(f, " %s=\"%d\"", BASE_UNITS[k], UNITS[u].exp[k]);
        fputs("/>", f);
        for (size_t d = 0; d < N_DISPLAY_UNITS; d++)
            if (!strcmp(DISPLAY_UNITS[d].unit, UNITS[u].name))
                fprintf(f, "<DisplayUnit name=\"%s\" factor=\"%.17g\"/>", DISPLAY_UNITS[d].name,
                        DISPLAY_UNITS[d].factor);
        fputs("</Unit>\n", f);
    }
    fputs("  </UnitDefinitions>\n", f);
}

/* The enumeration types: FMI 2.0 SimpleType/Enumeration, FMI 3.0 EnumerationType, the same
 * items from the table. */
static void write_type_definitions(FILE *f) {
#if VSPHS_FMI_VERSION == 3
    const char *open = "    <EnumerationType name=\"%s\" description=\"", *body = "\">\n";
    const char *item = "      <Item name=\"", *close = "    </EnumerationType>\n";
#else
    const char *open = "    <SimpleType name=\"%s\" description=\"", *body = "\">\n      <Enumeration>\n";
    const char *item = "        <Item name=\"", *close = "      </Enumeration>\n    </SimpleType>\n";
#endif
    if (N_ENUM_TYPES == 0) return;
    fputs("  <TypeDefinitions>\n", f);
    for (int t = 0; t < N_ENUM_TYPES; t++) {
        fprintf(f, open, ENUM_TYPES[t].name);
        xml_text(f, ENUM_TYPES[t].description);
        fputs(body, f);
        for (int i = 0; i < N_ENUM_ITEMS; i++) {
            const EnumItemInfo *e = &ENUM_ITEMS[i];
            if (e->enum_type != t) continue;
            fputs(item, f);
            xml_text(f, e->name);
            fprintf(f, "\" value=\"%d\" description=\"", e->value);
            xml_text(f, e->description);
            fputs("\"/>\n", f);
        }
        fputs(close, f);
    }
    fputs("  </TypeDefinitions>\n", f);
}

#if VSPHS_FMI_VERSION != 3
/* FMI 2.0 importers that know only Real, Integer, Boolean and String variables cannot set an
 * Enumeration variable: libcosim (libcosimpy 0.0.6) answers "No such variable" to an
 * Integer initial value of one, and neither OSP-IS nor its SSP parser has an Enumeration
 * value.  So in FMI 2.0 an enumerated variable is written as an Integer with min and max from
 * its items (fmi2SetInteger is how FMI 2.0 sets an Enumeration anyway), and its enumeration
 * type goes to TypeDefinitions, where importers read the item names; its description names the
 * type.  Set to 1 to write <Enumeration declaredType=...> variables instead. */
static const int FMI2_ENUMERATION_VARIABLES = 0;

static void write_variable(FILE *f, const VarInfo *x) {
    fprintf(f, "    <ScalarVariable name=\"%s\" valueReference=\"%u\" causality=\"%s\" "
            "variability=\"%s\"", x->name, x->vr, CAUSALITY[x->causality],
            VARIABILITY[x->variability]);
    if (x->initial != IN_none) fprintf(f, " initial=\"%s\"", INITIAL[x->initial]);
    fputs(" description=\"", f);
    xml_text(f, x->description);
    const int as_enum = x->type == VT_Enumeration && FMI2_ENUMERATION_VARIABLES;
    if (x->type == VT_Enumeration && !as_enum) {
        int lo, hi;
        enum_range(x->enum_type, &lo, &hi);
        fprintf(f, " (enumeration type %s)\">\n      <Integer start=\"%d\" min=\"%d\" max=\"%d\"/>\n"
                "    </ScalarVariable>\n", ENUM_TYPES[x->enum_type].name, (int)x->start, lo, hi);
        return;
    }
    fprintf(f, "\">\n      <%s", TYPE[x->type]);
    if (as_enum) fprintf(f, " declaredType=\"%s\"", ENUM_TYPES[x->enum_type].name);
    if (x->initial != IN_calculated) {
        if (x->type == VT_Real) fprintf(f, " start=\"%.17g\"", x->start);
        else if (x->type == VT_Boolean) fprintf(f, " start=\"%s\"", x->start != 0.0 ? "true" : "false");
        else fprintf(f, " start=\"%d\"", (int)x->start);
    }
    if (x->type == VT_Real) {
        if (isfinite(x->min)) write_number(f, "min", x->min);
        if (isfinite(x->max)) write_number(f, "max", x->max);
    } else if (x->type == VT_Integer) {
        if (isfinite(x->min)) fprintf(f, " min=\"%d\"", (int)x->min);
        if (isfinite(x->max)) fprintf(f, " max=\"%d\"", (int)x->max);
    }
    if (x->type == VT_Real && x->nominal > 0.0) write_number(f, "nominal", x->nominal);
    if (x->unit[0]) {
        fputs(" unit=\"", f);
        xml_text(f, x->unit);
        fputs("\"", f);
        for (size_t d = 0; d < N_DISPLAY_UNITS; d++)
            if (DISPLAY_UNITS[d].is_default && !strcmp(DISPLAY_UNITS[d].unit, x->unit))
                fprintf(f, " displayUnit=\"%s\"", DISPLAY_UNITS[d].name);
    }
    int d = derivative_of((int)(x - VAR_TABLE));
    if (d >= 0) fprintf(f, " derivative=\"%d\"", d + 1);
    fputs("/>\n    </ScalarVariable>\n", f);
}

static void write_model_description(FILE *f, int nsources, char **sources) {
    char guid[39];
    core_guid(guid);
    fprintf(f, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"%s\" guid=\"%s\"\n"
            "  description=\"", MODEL_IDENTIFIER, guid);
    xml_text(f, MODEL_NAME_DESCRIPTION);
    fprintf(f, "\"\n  version=\"%s\" generationTool=\"vsphs md_gen\"\n"
            "  variableNamingConvention=\"flat\" numberOfEventIndicators=\"%d\">\n", VSPHS_VERSION,
            N_EVENT_INDICATORS_OR_0);
    if (MODEL_HAS_ME) {
        fprintf(f, "  <ModelExchange modelIdentifier=\"%s\" completedIntegratorStepNotNeeded=\"true\"\n"
                "    canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"false\"\n"
                "    canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" "
                "providesDirectionalDerivative=\"false\">\n", MODEL_IDENTIFIER);
        if (nsources > 0) {
            fputs("    <SourceFiles>\n", f);
            for (int i = 0; i < nsources; i++) {
                const char *base = strrchr(sources[i], '/');
                fprintf(f, "      <File name=\"%s\"/>\n", base ? base + 1 : sources[i]);
            }
            fputs("    </SourceFiles>\n", f);
        }
        fputs("  </ModelExchange>\n", f);
    }
    fprintf(f, "  <CoSimulation modelIdentifier=\"%s\" canHandleVariableCommunicationStepSize=\"true\"\n"
            "    canInterpolateInputs=\"false\" maxOutputDerivativeOrder=\"0\" "
            "canRunAsynchronuously=\"false\"\n"
            "    canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"false\"\n"
            "    canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" "
            "providesDirectionalDerivative=\"false\">\n", MODEL_IDENTIFIER);
    if (nsources > 0) { /* the schema wants at least one File in a SourceFiles element */
        fputs("    <SourceFiles>\n", f);
        for (int i = 0; i < nsources; i++) {
            const char *base = strrchr(sources[i], '/');
            fprintf(f, "      <File name=\"%s\"/>\n", base ? base + 1 : sources[i]);
        }
        fputs("    </SourceFiles>\n", f);
    }
    fputs("  </CoSimulation>\n", f);
    write_units(f);
    write_type_definitions(f);
    fputs("  <LogCategories>\n", f);
    for (int k = 0; k < N_LOG_CATEGORIES; k++)
        fprintf(f, "    <Category name=\"%s\" description=\"%s\"/>\n", LOG_CATEGORY_NAMES[k],
                LOG_CATEGORY_DESCRIPTIONS[k]);
    fprintf(f, "  </LogCategories>\n  <DefaultExperiment startTime=\"0\" stopTime=\"%.17g\" "
            "stepSize=\"%.17g\"/>\n  <ModelVariables>\n", MODEL_DEFAULT_STOP_TIME,
            MODEL_DEFAULT_STEP_SIZE);
    for (int i = 0; i < N_VARS; i++) write_variable(f, &VAR_TABLE[i]);
    fputs("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n", f);
    for (int i = 0; i < N_VARS; i++)
        if (VAR_TABLE[i].causality == CA_output)
            fprintf(f, "      <Unknown index=\"%d\"%s/>\n", i + 1, output_dependencies());
    fputs("    </Outputs>\n", f);
#if MODEL_HAS_ME
    if (N_STATES > 0) {
        fputs("    <Derivatives>\n", f);
        for (int k = 0; k < N_STATES; k++)
            fprintf(f, "      <Unknown index=\"%d\"/>\n", ME_STATES[k].derivative + 1);
        fputs("    </Derivatives>\n", f);
    }
#endif
    fputs("    <InitialUnknowns>\n", f);
    for (int i = 0; i < N_VARS; i++)
        if (VAR_TABLE[i].causality == CA_output || state_or_derivative(i))
            fprintf(f, "      <Unknown index=\"%d\"/>\n", i + 1);
    fputs("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n", f);
}
#endif

#if VSPHS_FMI_VERSION == 3
/* ------------------------------------------------------------------------- FMI 3.0 */


static void write_variable(FILE *f, int i) {
    const VarInfo *x = &VAR_TABLE[i];
    fprintf(f, "    <%s name=\"%s\" valueReference=\"%u\" causality=\"%s\" variability=\"%s\"",
            TYPE[x->type], x->name, x->vr, CAUSALITY[x->causality], VARIABILITY[x->variability]);
    if (x->initial != IN_none) fprintf(f, " initial=\"%s\"", INITIAL[x->initial]);
    fputs(" description=\"", f);
    xml_text(f, x->description);
    fputs("\"", f);
    if (x->type == VT_Enumeration) fprintf(f, " declaredType=\"%s\"", ENUM_TYPES[x->enum_type].name);
    if (x->initial != IN_calculated) {
        if (x->type == VT_Real) fprintf(f, " start=\"%.17g\"", x->start);
        else if (x->type == VT_Boolean) fprintf(f, " start=\"%s\"", x->start != 0.0 ? "true" : "false");
        else fprintf(f, " start=\"%d\"", (int)x->start);
    }
    if (x->type == VT_Real) {
        if (isfinite(x->min)) write_number(f, "min", x->min);
        if (isfinite(x->max)) write_number(f, "max", x->max);
        if (x->nominal > 0.0) write_number(f, "nominal", x->nominal);
    } else if (x->type == VT_Integer) {
        if (isfinite(x->min)) fprintf(f, " min=\"%d\"", (int)x->min);
        if (isfinite(x->max)) fprintf(f, " max=\"%d\"", (int)x->max);
    }
    if (x->unit[0]) {
        fputs(" unit=\"", f);
        xml_text(f, x->unit);
        fputs("\"", f);
        for (size_t k = 0; k < N_DISPLAY_UNITS; k++)
            if (DISPLAY_UNITS[k].is_default && !strcmp(DISPLAY_UNITS[k].unit, x->unit))
                fprintf(f, " displayUnit=\"%s\"", DISPLAY_UNITS[k].name);
    }
    int d = derivative_of(i);
    if (d >= 0) fprintf(f, " derivative=\"%u\"", VAR_TABLE[d].vr);
    fputs("/>\n", f);
}

static void write_model_description(FILE *f, int nsources, char **sources) {
    (void)nsources, (void)sources; /* FMI 3.0 lists them in sources/buildDescription.xml */
    char guid[39];
    core_guid(guid);
    fprintf(f, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"%s\" instantiationToken=\"%s\"\n"
            "  description=\"", MODEL_IDENTIFIER, guid);
    xml_text(f, MODEL_NAME_DESCRIPTION);
    fprintf(f, "\"\n  version=\"%s\" generationTool=\"vsphs md_gen\" "
            "variableNamingConvention=\"flat\">\n", VSPHS_VERSION);
    if (MODEL_HAS_ME)
        fprintf(f, "  <ModelExchange modelIdentifier=\"%s\" needsCompletedIntegratorStep=\"false\"\n"
                "    canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUState=\"true\" "
                "canSerializeFMUState=\"true\"/>\n", MODEL_IDENTIFIER);
    fprintf(f, "  <CoSimulation modelIdentifier=\"%s\" canHandleVariableCommunicationStepSize=\"true\"\n"
            "    canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUState=\"true\" "
            "canSerializeFMUState=\"true\"\n"
            "    hasEventMode=\"false\" providesIntermediateUpdate=\"false\" "
            "canReturnEarlyAfterIntermediateUpdate=\"false\" maxOutputDerivativeOrder=\"0\"/>\n",
            MODEL_IDENTIFIER);
    write_units(f);
    write_type_definitions(f);
    fputs("  <LogCategories>\n", f);
    for (int k = 0; k < N_LOG_CATEGORIES; k++)
        fprintf(f, "    <Category name=\"%s\" description=\"%s\"/>\n", LOG_CATEGORY_NAMES[k],
                LOG_CATEGORY_DESCRIPTIONS[k]);
    fprintf(f, "  </LogCategories>\n  <DefaultExperiment startTime=\"0\" stopTime=\"%.17g\" "
            "stepSize=\"%.17g\"/>\n  <ModelVariables>\n", MODEL_DEFAULT_STOP_TIME,
            MODEL_DEFAULT_STEP_SIZE);
    fputs("    <Float64 name=\"time\" valueReference=\"0\" causality=\"independent\" "
          "variability=\"continuous\" description=\"Simulation time\" unit=\"s\"/>\n", f);
    for (int i = 0; i < N_VARS; i++) write_variable(f, i);
    fputs("  </ModelVariables>\n  <ModelStructure>\n", f);
    for (int i = 0; i < N_VARS; i++)
        if (VAR_TABLE[i].causality == CA_output)
            fprintf(f, "    <Output valueReference=\"%u\"%s/>\n", VAR_TABLE[i].vr,
                    output_dependencies());
#if MODEL_HAS_ME
    for (int k = 0; k < N_STATES; k++)
        fprintf(f, "    <ContinuousStateDerivative valueReference=\"%u\"/>\n",
                VAR_TABLE[ME_STATES[k].derivative].vr);
#endif
    for (int i = 0; i < N_VARS; i++)
        if (VAR_TABLE[i].causality == CA_output || state_or_derivative(i))
            fprintf(f, "    <InitialUnknown valueReference=\"%u\"/>\n", VAR_TABLE[i].vr);
#if MODEL_HAS_ME
    for (int k = 0; k < N_EVENT_INDICATORS; k++)
        fprintf(f, "    <EventIndicator valueReference=\"%u\"/>\n",
                VAR_TABLE[ME_EVENT_INDICATORS[k]].vr);
#endif
    fputs("  </ModelStructure>\n</fmiModelDescription>\n", f);
}
#endif

#if VSPHS_FMI_VERSION == 3
/* sources/buildDescription.xml (FMI 3.0, section 2.5.2): one build configuration, the C sources
 * in the order given, and the one definition the sources need besides them (the FMI version of
 * the glue; core.h would default it to 2).  The headers sit beside the sources, in sources/,
 * which a build tool puts on the include path. */
static int write_build_description(const char *path, int nsources, char **sources) {
    FILE *f = fopen(path, "w");
    if (!f) {
        perror(path);
        return 1;
    }
    fprintf(f, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            "<fmiBuildDescription fmiVersion=\"3.0\">\n"
            "  <BuildConfiguration modelIdentifier=\"%s\" description=\"Any C11 compiler: "
            "compile the source files into a shared library named after the modelIdentifier "
            "with the FMI 3.0 headers on the include path; link libm\">\n"
            "    <SourceFileSet language=\"C11\">\n", MODEL_IDENTIFIER);
    for (int i = 0; i < nsources; i++) {
        const char *base = strrchr(sources[i], '/');
        fputs("      <SourceFile name=\"", f);
        xml_text(f, base ? base + 1 : sources[i]);
        fputs("\"/>\n", f);
    }
    fputs("      <PreprocessorDefinition name=\"VSPHS_FMI_VERSION\" value=\"3\" "
          "description=\"The FMI version of the glue (fmi3_functions.c)\"/>\n"
          "    </SourceFileSet>\n  </BuildConfiguration>\n</fmiBuildDescription>\n", f);
    return fclose(f) ? 1 : 0;
}
#endif

int main(int argc, char **argv) {
    const char *usage = VSPHS_FMI_VERSION == 3 ? "OUTPUT.xml -b buildDescription.xml [SOURCE.c...]"
                                               : "OUTPUT.xml [SOURCE.c...]";
    const int first_source = VSPHS_FMI_VERSION == 3 ? 4 : 2;
    if (argc < first_source || (VSPHS_FMI_VERSION == 3 && strcmp(argv[2], "-b"))) {
        fprintf(stderr, "usage: %s %s\n", argv[0], usage);
        return 2;
    }
    if (check_table()) return 1;
#if VSPHS_FMI_VERSION == 3
    if (write_build_description(argv[3], argc - first_source, argv + first_source)) return 1;
#endif
    FILE *f = fopen(argv[1], "w");
    if (!f) {
        perror(argv[1]);
        return 1;
    }
    write_model_description(f, argc - first_source, argv + first_source);
    return fclose(f) ? 1 : 0;
}
