/* Writes a model's modelDescription.xml from its variable table (the same table the FMU's
 * get/set dispatch and GUID come from).
 *
 *   md_gen OUTPUT.xml SOURCE.c...     the source files are listed in <SourceFiles>
 *
 * Fails when a variable uses a unit missing from units.def or breaks an FMI 2.0 rule on the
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

static const char *const CAUSALITY[] = {"parameter", "input", "output"};
static const char *const VARIABILITY[] = {"fixed", "tunable", "discrete", "continuous"};
static const char *const INITIAL[] = {"exact", "calculated", ""};
static const char *const TYPE[] = {"Real", "Integer", "Boolean"};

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
    return 0;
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
        for (size_t d = 0; d < N_DISPLAY_UNITS; d++)
            if (DISPLAY_UNITS[d].is_default && !strcmp(DISPLAY_UNITS[d].unit, x->unit))
                fprintf(f, " displayUnit=\"%s\"", DISPLAY_UNITS[d].name);
    }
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
            "  variableNamingConvention=\"flat\" numberOfEventIndicators=\"0\">\n", VSPHS_VERSION);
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
        fputs("/>", f);
        for (size_t d = 0; d < N_DISPLAY_UNITS; d++)
            if (!strcmp(DISPLAY_UNITS[d].unit, UNITS[u].name))
                fprintf(f, "<DisplayUnit name=\"%s\" factor=\"%.17g\"/>", DISPLAY_UNITS[d].name,
                        DISPLAY_UNITS[d].factor);
        fputs("</Unit>\n", f);
    }
    fputs("  </UnitDefinitions>\n  <LogCategories>\n", f);
    for (int k = 0; k < N_LOG_CATEGORIES; k++)
        fprintf(f, "    <Category name=\"%s\" description=\"%s\"/>\n", LOG_CATEGORY_NAMES[k],
                LOG_CATEGORY_DESCRIPTIONS[k]);
    fprintf(f, "  </LogCategories>\n  <DefaultExperiment startTime=\"0\" stopTime=\"%.17g\" "
            "stepSize=\"%.17g\"/>\n  <ModelVariables>\n", MODEL_DEFAULT_STOP_TIME,
            MODEL_DEFAULT_STEP_SIZE);
    for (int i = 0; i < N_VARS; i++) write_variable(f, &VAR_TABLE[i]);
    /* outputs change only in fmi2DoStep: no direct feedthrough from the inputs */
    fputs("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n", f);
    for (int i = 0; i < N_VARS; i++)
        if (VAR_TABLE[i].causality == CA_output)
            fprintf(f, "      <Unknown index=\"%d\" dependencies=\"\"/>\n", i + 1);
    fputs("    </Outputs>\n    <InitialUnknowns>\n", f);
    for (int i = 0; i < N_VARS; i++)
        if (VAR_TABLE[i].causality == CA_output)
            fprintf(f, "      <Unknown index=\"%d\"/>\n", i + 1);
    fputs("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n", f);
}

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
