#include "snapshot.h"

#include <stdio.h>
#include <string.h>

typedef struct SerialHeader {
    char magic[8];        /* "VSPHSFMU" */
    uint32_t version;     /* SERIAL_VERSION */
    uint32_t model_state_version;
    uint64_t size;        /* of header and snapshot */
    char guid[40];
} SerialHeader;

/* 3: the snapshot records the interface type (co-simulation or Model Exchange) */
#define SERIAL_VERSION 3u

size_t snapshot_serialized_size(void) { return sizeof(SerialHeader) + sizeof(Snapshot); }

void snapshot_take(const ModelInstance *m, Snapshot *p) {
    memset(p, 0, sizeof *p);
    p->tag = m->state_tag;
    p->time = m->time;
    p->start_time = m->start_time;
    p->stop_time = m->stop_time;
    p->stop_time_defined = m->stop_time_defined;
    p->state = (int32_t)m->state;
    p->outputs_stale = m->outputs_stale;
    p->model_exchange = m->model_exchange;
    p->v = m->v;
    p->s = m->s;
}

void snapshot_restore(ModelInstance *m, const Snapshot *p) {
    m->time = p->time;
    m->start_time = p->start_time;
    m->stop_time = p->stop_time;
    m->stop_time_defined = p->stop_time_defined;
    m->state = (FmuState)p->state;
    m->outputs_stale = p->outputs_stale;
    m->v = p->v;
    m->s = p->s;
}

static int state_ok(int32_t state, int model_exchange) {
    int common = state == ST_Instantiated || state == ST_InitializationMode ||
                 state == ST_Terminated || state == ST_Error;
    if (model_exchange) return common || state == ST_EventMode || state == ST_ContinuousTimeMode;
    return common || state == ST_StepComplete || state == ST_StepFailed;
}

int snapshot_valid(const ModelInstance *m, const Snapshot *p) {
    return p->tag == m->state_tag && p->model_exchange == m->model_exchange &&
           state_ok(p->state, m->model_exchange);
}

static void make_header(const ModelInstance *m, SerialHeader *h) {
    memset(h, 0, sizeof *h);
    memcpy(h->magic, "VSPHSFMU", 8);
    h->version = SERIAL_VERSION;
    h->model_state_version = MODEL_STATE_VERSION;
    h->size = snapshot_serialized_size();
    memcpy(h->guid, m->guid, sizeof h->guid);
}

void snapshot_serialize(const ModelInstance *m, const Snapshot *p, unsigned char *buf) {
    SerialHeader h;
    make_header(m, &h);
    memcpy(buf, &h, sizeof h);
    memcpy(buf + sizeof h, p, sizeof *p);
}

const char *snapshot_deserialize(const ModelInstance *m, const unsigned char *buf, size_t size,
                                 Snapshot *out, char *why, size_t len) {
    size_t need = snapshot_serialized_size();
    SerialHeader want, got;
    make_header(m, &want);
    if (size < sizeof got) {
        snprintf(why, len, "expected %zu bytes but got %zu", need, size);
        return why;
    }
    memcpy(&got, buf, sizeof got);
    const char *what = memcmp(got.magic, want.magic, 8) ? "not a serialized state of this project"
                       : got.version != want.version ? "serialization version differs"
                       : got.model_state_version != want.model_state_version
                           ? "model state version differs"
                       : memcmp(got.guid, want.guid, sizeof got.guid) ? "state of a different FMU (GUID differs)"
                       : got.size != need || size != need ? "size differs"
                       : NULL;
    if (what) {
        snprintf(why, len, "%s; expected %zu bytes of %s state version %u.%u, got %zu bytes", what,
                 need, MODEL_IDENTIFIER, SERIAL_VERSION, (unsigned)MODEL_STATE_VERSION, size);
        return why;
    }
    memcpy(out, buf + sizeof got, sizeof *out);
    if (!snapshot_valid(m, out)) {
        snprintf(why, len, "invalid FMI state %d in the buffer (%s)", (int)out->state,
                 out->model_exchange ? "Model Exchange" : "co-simulation");
        return why;
    }
    return NULL;
}
