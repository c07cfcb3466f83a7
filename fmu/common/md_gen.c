/* Writes a model's modelDescription.xml from its variable table (the same table the FMU's
 * get/set dispatch and GUID come from).
 *
 *   md_gen OUTPUT.xml SOURCE.c...     the source files are listed in <SourceFiles>
 *
 * Built with VSPHS_FMI_VERSION=3 it writes the FMI 3.0 description (write_fmi3), else FMI 2.0.
 * Models with an me.def get a ModelExchange element beside CoSimulation, the derivative
 * attributes of their state derivatives and the ModelStructure of Model Exchange.
 *
 * Fails when a variable uses a unit missing from units.def or breaks an FMI rule on the
 * combination of causality, variability and initial. */
#include <stdio.h>
#include <string.h>

#include "core.h"

typedef struct Unit {
    const char *name;
    int exp[8];
} Unit;

static const Unit UNITS[] = {
#define UNIT(name, kg, m, s, A, K, mol, cd, rad) {name, {kg, m, s, A, K, mol, cd, rad}},
#include "units.def"
#undef UNIT
};
static const char *const BASE_UNITS[8] = {"kg", "m", "s", "A", "K", "mol", "cd", "rad"};
#define N_UNITS (sizeof UNITS / sizeof UNITS[0])

static const char *const CAUSALITY[] = {"parameter", "input", "output", "local"};
static const char *const VARIABILITY[] = {"fixed", "tunable", "discrete", "continuous"};
static const char *const INITIAL[] = {"exact", "calculated", ""};
#if MODEL_HAS_ME
#define N_EVENT_INDICATORS_OR_0 ((int)N_EVENT_INDICATORS)
#else
#define N_EVENT_INDICATORS_OR_0 0
#endif

#if VSPHS_FMI_VERSION != 3
static const char *const TYPE[] = {"Real", "Integer", "Boolean"};
#endif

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
        else if (x->causality == CA_parameter && (x->initial != IN_exact || x->variability > VA_tunable))
            why = "parameters are fixed or tunable with initial = exact";
        else if (x->causality != CA_parameter && x->variability <= VA_tunable)
            why = "inputs and outputs are discrete or continuous";
        else if (x->type != VT_Real && x->variability == VA_continuous)
            why = "only Real variables may be continuous";
        for (int j = 0; j < i && !why; j++) {
            if (VAR_TABLE[j].vr == x->vr) why = "its value reference is used twice";
            if (!strcmp(VAR_TABLE[j].name, x->name)) why = "its name is used twice";
        }
        if (why) {
            fprintf(stderr, "md_gen: %s: variable %s: %s\n", MODEL_IDENTIFIER, x->name, why);
            bad = 1;
        }
    }
    return bad;
}

/* 1-based position in the table of the state whose derivative is variable i, 0 if none. */
static int derivative_of(int i) {
#if MODEL_HAS_ME
    for (int k = 0; k < N_STATES; k++)
        if (ME_STATES[k].derivative == i) return ME_STATES[k].state + 1;
#else
    (void)i;
#endif
    return 0;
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

/* Outputs change only in fmi2DoStep in co-simulation: no direct feedthrough from the inputs
 * (dependencies=""); in Model Exchange they follow states and inputs (attribute left out:
 * depends on all). */
static const char *output_dependencies(void) { return MODEL_HAS_ME ? "" : " dependencies=\"\""; }

#if VSPHS_FMI_VERSION != 3
static void write_variable(FILE *f, const VarInfo *x) {
    fprintf(f, "    <ScalarVariable name=\"%s\" valueReference=\"%u\" causality=\"%s\" "
            "variability=\"%s\"", x->name, x->vr, CAUSALITY[x->causality],
            VARIABILITY[x->variability]);
    if (x->initial != IN_none) fprintf(f, " initial=\"%s\"", INITIAL[x->initial]);
    fputs(" description=\"", f);
    xml_text(f, x->description);
    fprintf(f, "\">\n      <%s", TYPE[x->type]);
    if (x->initial != IN_calculated) {
        if (x->type == VT_Real) fprintf(f, " start=\"%.17g\"", x->start);
        else if (x->type == VT_Integer) fprintf(f, " start=\"%d\"", (int)x->start);
        else fprintf(f, " start=\"%s\"", x->start != 0.0 ? "true" : "false");
    }
    if (x->unit[0]) {
        fputs(" unit=\"", f);
        xml_text(f, x->unit);
        fputs("\"", f);
    }
    int d = derivative_of((int)(x - VAR_TABLE));
    if (d) fprintf(f, " derivative=\"%d\"", d);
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
#if MODEL_HAS_ME
    fprintf(f, "  <ModelExchange modelIdentifier=\"%s\" completedIntegratorStepNotNeeded=\"true\"\n"
            "    canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"false\"\n"
            "    canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" "
            "providesDirectionalDerivative=\"false\">\n    <SourceFiles>\n", MODEL_IDENTIFIER);
    for (int i = 0; i < nsources; i++) {
        const char *base = strrchr(sources[i], '/');
        fprintf(f, "      <File name=\"%s\"/>\n", base ? base + 1 : sources[i]);
    }
    fputs("    </SourceFiles>\n  </ModelExchange>\n", f);
#endif
    fprintf(f, "  <CoSimulation modelIdentifier=\"%s\" canHandleVariableCommunicationStepSize=\"true\"\n"
            "    canInterpolateInputs=\"false\" maxOutputDerivativeOrder=\"0\" "
            "canRunAsynchronuously=\"false\"\n"
            "    canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"false\"\n"
            "    canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" "
            "providesDirectionalDerivative=\"false\">\n"
            "    <SourceFiles>\n", MODEL_IDENTIFIER);
    for (int i = 0; i < nsources; i++) {
        const char *base = strrchr(sources[i], '/');
        fprintf(f, "      <File name=\"%s\"/>\n", base ? base + 1 : sources[i]);
    }
    fputs("    </SourceFiles>\n  </CoSimulation>\n  <UnitDefinitions>\n", f);
    for (size_t u = 0; u < N_UNITS; u++) {
        if (!unit_used(UNITS[u].name)) continue;
        fputs("    <Unit name=\"", f);
        xml_text(f, UNITS[u].name);
        fputs("\"><BaseUnit", f);
        for (int k = 0; k < 8; k++)
            if (UNITS[u].exp[k]) fprintf(f, " %s=\"%d\"", BASE_UNITS[k], UNITS[u].exp[k]);
        fputs("/></Unit>\n", f);
    }
    fputs("  </UnitDefinitions>\n  <LogCategories>\n", f);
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
#else
/* ------------------------------------------------------------------------- FMI 3.0 */

static const char *const TYPE3[] = {"Float64", "Int32", "Boolean"};

static void write_variable3(FILE *f, int i) {
    const VarInfo *x = &VAR_TABLE[i];
    fprintf(f, "    <%s name=\"%s\" valueReference=\"%u\" causality=\"%s\" variability=\"%s\"",
            TYPE3[x->type], x->name, x->vr, CAUSALITY[x->causality], VARIABILITY[x->variability]);
    if (x->initial != IN_none) fprintf(f, " initial=\"%s\"", INITIAL[x->initial]);
    fputs(" description=\"", f);
    xml_text(f, x->description);
    fputs("\"", f);
    if (x->initial != IN_calculated) {
        if (x->type == VT_Real) fprintf(f, " start=\"%.17g\"", x->start);
        else if (x->type == VT_Integer) fprintf(f, " start=\"%d\"", (int)x->start);
        else fprintf(f, " start=\"%s\"", x->start != 0.0 ? "true" : "false");
    }
    if (x->unit[0]) {
        fputs(" unit=\"", f);
        xml_text(f, x->unit);
        fputs("\"", f);
    }
    int d = derivative_of(i);
    if (d) fprintf(f, " derivative=\"%u\"", VAR_TABLE[d - 1].vr);
    fputs("/>\n", f);
}

static void write_model_description(FILE *f, int nsources, char **sources) {
    (void)nsources, (void)sources; /* FMI 3.0 lists sources in sources/buildDescription.xml */
    char guid[39];
    core_guid(guid);
    fprintf(f, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"%s\" instantiationToken=\"%s\"\n"
            "  description=\"", MODEL_IDENTIFIER, guid);
    xml_text(f, MODEL_NAME_DESCRIPTION);
    fprintf(f, "\"\n  version=\"%s\" generationTool=\"vsphs md_gen\" "
            "variableNamingConvention=\"flat\">\n", VSPHS_VERSION);
#if MODEL_HAS_ME
    fprintf(f, "  <ModelExchange modelIdentifier=\"%s\" needsCompletedIntegratorStep=\"false\"\n"
            "    canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUState=\"true\" "
            "canSerializeFMUState=\"true\"/>\n", MODEL_IDENTIFIER);
#endif
    fprintf(f, "  <CoSimulation modelIdentifier=\"%s\" canHandleVariableCommunicationStepSize=\"true\"\n"
            "    canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUState=\"true\" "
            "canSerializeFMUState=\"true\"\n"
            "    hasEventMode=\"false\" providesIntermediateUpdate=\"false\" "
            "canReturnEarlyAfterIntermediateUpdate=\"false\" maxOutputDerivativeOrder=\"0\"/>\n",
            MODEL_IDENTIFIER);
    fputs("  <UnitDefinitions>\n", f);
    for (size_t u = 0; u < N_UNITS; u++) {
        if (!unit_used(UNITS[u].name)) continue;
        fputs("    <Unit name=\"", f);
        xml_text(f, UNITS[u].name);
        fputs("\"><BaseUnit", f);
        for (int k = 0; k < 8; k++)
            if (UNITS[u].exp[k]) fprintf(f, " %s=\"%d\"", BASE_UNITS[k], UNITS[u].exp[k]);
        fputs("/></Unit>\n", f);
    }
    fputs("  </UnitDefinitions>\n  <LogCategories>\n", f);
    for (int k = 0; k < N_LOG_CATEGORIES; k++)
        fprintf(f, "    <Category name=\"%s\" description=\"%s\"/>\n", LOG_CATEGORY_NAMES[k],
                LOG_CATEGORY_DESCRIPTIONS[k]);
    fprintf(f, "  </LogCategories>\n  <DefaultExperiment startTime=\"0\" stopTime=\"%.17g\" "
            "stepSize=\"%.17g\"/>\n  <ModelVariables>\n", MODEL_DEFAULT_STOP_TIME,
            MODEL_DEFAULT_STEP_SIZE);
    fputs("    <Float64 name=\"time\" valueReference=\"0\" causality=\"independent\" "
          "variability=\"continuous\" description=\"Simulation time\" unit=\"s\"/>\n", f);
    for (int i = 0; i < N_VARS; i++) write_variable3(f, i);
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

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s OUTPUT.xml SOURCE.c...\n", argv[0]);
        return 2;
    }
    if (check_table()) return 1;
    FILE *f = fopen(argv[1], "w");
    if (!f) {
        perror(argv[1]);
        return 1;
    }
    write_model_description(f, argc - 2, argv + 2);
    return fclose(f) ? 1 : 0;
}
