/* Prints the layout of the model's ModelState and its field table (MODEL_STATE_FIELDS), one
 * field a line: "size <sizeof(ModelState)>", then "<name> <offset> <kind> <min> <max>".  The
 * tests forge each field of a serialized FMU state with it (tests/fmu/test_forged_states.py), so a
 * field added to a table is forged without touching the tests. */
#include <stdio.h>

#include "model_api.h"

int main(void) {
    printf("size %zu\n", sizeof(ModelState));
    for (size_t i = 0; i < MODEL_N_STATE_FIELDS; i++) {
        const StateField *f = &MODEL_STATE_FIELDS[i];
        printf("%s %zu %d %.17g %.17g\n", f->name, f->offset, (int)f->kind, f->min, f->max);
    }
    return 0;
}
