#include "model_api.h"

#include <stdio.h>

int model_validate(const Vars *v, char *msg, size_t len) {
    if (msg && len) msg[0] = '\0';
    return vars_check_range(v, VARS_PARAMETERS, msg, len) || model_check(v, msg, len);
}

ModelStatus model_start(ModelState *s, Vars *v, double t0, char *msg, size_t len) {
    if (model_validate(v, msg, len)) return MODEL_ERROR;
    return model_init(s, v, t0, msg, len);
}

ModelStatus model_advance(ModelState *s, Vars *v, double t, double h, char *msg, size_t len) {
    char why[512];
    if (msg && len) msg[0] = '\0';
    if (vars_check_range(v, VARS_INPUTS, why, sizeof why)) {
        if (msg && len) snprintf(msg, len, "input %s", why);
        return MODEL_ERROR;
    }
    return model_step(s, v, t, h, msg, len);
}
