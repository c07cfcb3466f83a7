/* FMU state snapshots (fmi2FMUstate / fmi3FMUState): what they hold and how they are
 * serialized, shared by the FMI 2.0 and FMI 3.0 glue so that both apply the same integrity
 * rules.  A snapshot is plain numbers (the variable values, the model state, the time, the FMI
 * state); serialized, it follows a header with magic, version, model state version, size and
 * GUID, each checked on reading. */
#ifndef VSPHS_SNAPSHOT_H
#define VSPHS_SNAPSHOT_H

#include <stddef.h>
#include <stdint.h>

#include "core.h"

typedef struct Snapshot {
    uint64_t tag;  /* the instance's state_tag: refuses pointers that are not a state of this FMU */
    double time, start_time, stop_time;
    int32_t stop_time_defined, state, outputs_stale, model_exchange;
    Vars v;
    ModelState s;
} Snapshot;

/* Bytes of a serialized snapshot (header included). */
size_t snapshot_serialized_size(void);

void snapshot_take(const ModelInstance *m, Snapshot *p);
void snapshot_restore(ModelInstance *m, const Snapshot *p);

/* 1 if p is a snapshot of this FMU, taken in the same interface type (co-simulation or Model
 * Exchange) as m, with a valid FMI state. */
int snapshot_valid(const ModelInstance *m, const Snapshot *p);

/* Writes header and snapshot into buf (snapshot_serialized_size() bytes). */
void snapshot_serialize(const ModelInstance *m, const Snapshot *p, unsigned char *buf);

/* Reads a serialized snapshot into *out.  Returns NULL, or why the bytes are refused (written
 * into why, len bytes). */
const char *snapshot_deserialize(const ModelInstance *m, const unsigned char *buf, size_t size,
                                 Snapshot *out, char *why, size_t len);

#endif
