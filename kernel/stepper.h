/* The stepping kernel: the per-macro-step work of a fixed-step co-simulation master over FMI 2.0
 * and FMI 3.0 co-simulation FMUs (in any mix), run for a chunk of steps in one call.
 *
 * The master (vsphs.engine) loads the FMUs, instantiates and initializes them, applies events
 * and shows progress; between those it hands the kernel a chunk of steps [k_begin, k_end).
 * Step k goes from times[k] to times[k + 1]:
 *
 *   Gauss-Seidel: for each FMU in order: copy its connected inputs from the bus, set them,
 *                 fmi2DoStep or fmi3DoStep (m equal substeps with the inputs held,
 *                 m = substeps), get its outputs into the bus;
 *   Jacobi:       copy and set the inputs of every FMU, then step every FMU, then get every
 *                 FMU's outputs;
 *
 * then, if asked, check that every value of the Real bus is finite, write the result row of
 * communication point k + 1 when it is on the recording grid (k + 1 a multiple of record_every,
 * or the last point), and stop if an FMI 3.0 FMU asked to terminate in that step (fmi3DoStep's
 * terminateSimulation). Column 0 (time) of the rows is the caller's.
 *
 * The three families are Real, Integer and Boolean: fmi2Real/fmi3Float64 (double),
 * fmi2Integer/fmi3Int32 (int32) and fmi2Boolean (int) or fmi3Boolean (bool, one byte); each port
 * and bus says which element type it holds, and an input copied from a bus of the other integer
 * type is converted as C converts (nonzero -> true, true -> 1).
 *
 * The kernel knows nothing of the models: FMUs, value references, connections and recorded
 * columns are plain arrays. It allocates nothing, keeps no state between calls and reads and
 * writes only inside the arrays it is given, whose bounds it checks on entry. */
#ifndef VSPHS_STEPPER_H
#define VSPHS_STEPPER_H

#include <stddef.h>
#include <stdint.h>

#include <stdbool.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#define VK_ABI_VERSION 4

/* input and output families, in the order of vk_fmu.inputs/outputs */
enum { VK_REAL = 0, VK_INTEGER = 1, VK_BOOLEAN = 2, VK_NFAMILIES = 3 };

/* what failed (vk_outcome.function) */
enum {
    VK_OK = 0,
    VK_SET_REAL = 1, VK_SET_INTEGER = 2, VK_SET_BOOLEAN = 3,
    VK_DO_STEP = 4,
    VK_GET_REAL = 5, VK_GET_INTEGER = 6, VK_GET_BOOLEAN = 7,
    VK_NON_FINITE = 8,
    VK_BAD_ARGUMENTS = 9,
    VK_TERMINATED = 10     /* an FMI 3.0 FMU set terminateSimulation in the step */
};

/* element types of ports, buses and recorded buses */
enum { VK_DOUBLE = 0, VK_INT32 = 1, VK_BOOL8 = 2 };

/* The variables of one family that one FMU sets (from its own buffer, filled from a bus) or
 * gets (into its slice of a bus). */
typedef struct vk_port {
    size_t n;
    const fmi2ValueReference *vr; /* fmi3ValueReference is the same uint32 */
    void *values;          /* n values of type `type` */
    int32_t type;          /* VK_DOUBLE (Real), VK_INT32 (Integer), VK_INT32 or VK_BOOL8 (Boolean) */
    int32_t bus_type;      /* inputs: the element type of bus (VK_DOUBLE only with VK_DOUBLE) */
    const void *bus;       /* inputs: the bus their producers' values are on */
    size_t bus_size;
    const size_t *source;  /* inputs: the bus position of each value's producer */
} vk_port;

/* The FMU's functions: fmi2 (fmi_version 2) or fmi3 (3) ones, in the same slots, called through
 * the type of their version (FMI 3.0: fmi3DoStep, fmi3Set/GetFloat64, Int32, Boolean). */
typedef void (*vk_function)(void);

typedef struct vk_fmu {
    void *component;       /* fmi2Component or fmi3Instance */
    int32_t fmi_version;   /* 2 or 3 */
    vk_function do_step;
    vk_function set[VK_NFAMILIES]; /* SetReal/SetFloat64, SetInteger/SetInt32, SetBoolean */
    vk_function get[VK_NFAMILIES];
    int64_t substeps;      /* >= 1 */
    vk_port inputs[VK_NFAMILIES];
    vk_port outputs[VK_NFAMILIES];
    /* FMI 3.0: where fmi3DoStep writes its output arguments (the caller's variables, read by it
     * after a chunk: lastSuccessfulTime after a discard); unused for FMI 2.0 */
    bool *event_handling_needed, *terminate_simulation, *early_return;
    double *last_successful_time;
} vk_fmu;

/* Recorded columns read from one bus: row[column[j]] = bus[position[j]]. */
typedef struct vk_record {
    int32_t type;          /* VK_DOUBLE, VK_INT32 or VK_BOOL8: the bus's element type */
    const void *bus;
    size_t bus_size;
    size_t n;
    const size_t *position;
    const size_t *column;
} vk_record;

typedef struct vk_system {
    size_t n_fmus;
    const vk_fmu *fmus;            /* in stepping order */
    int32_t jacobi;                /* 0: Gauss-Seidel, else Jacobi */
    int32_t check_finite;          /* stop at a non-finite value on the Real bus */
    const fmi2Real *real_bus;
    size_t real_bus_size;
    size_t n_records;
    const vk_record *records;
    size_t n_columns;              /* width of a result row, time first */
    size_t n_rows;                 /* rows in the result array */
    int64_t n_steps;               /* the run's last communication point */
    int64_t record_every;          /* >= 1 */
    /* input signals: before the step from t_k, source_bus[source_position[j]] =
     * source_values[(k - k_begin) * n_sources + j] (the chunk's values, row-major) */
    size_t n_sources;
    const size_t *source_position; /* positions on source_bus (< real_bus_size) */
    const double *source_values;   /* (k_end - k_begin) x n_sources, set per chunk */
    fmi2Real *source_bus;          /* the Real bus, written */
} vk_system;

typedef struct vk_outcome {
    int64_t steps_done;  /* steps completed in this call */
    int64_t rows_done;   /* rows written in this call */
    int32_t function;    /* VK_OK or what failed */
    int32_t fmu;         /* index into fmus of the FMU that failed, -1 if none */
    int32_t status;      /* the status it returned (fmi2Error for VK_NON_FINITE; fmi3OK or
                          * fmi3Warning for VK_TERMINATED) */
    int32_t index;       /* VK_NON_FINITE: the first non-finite Real bus position */
    double time;         /* the start of the failing (sub)step, of the step that went NaN, or
                          * of the step in which an FMU asked to terminate */
} vk_outcome;

#if defined(_WIN32)
#define VK_EXPORT __declspec(dllexport)
#else
#define VK_EXPORT __attribute__((visibility("default")))
#endif

/* Steps k_begin .. k_end - 1; rows points at row 0 of a row-major n_rows x n_columns array of
 * doubles, the first row written being row_begin; times holds the chunk's communication points
 * t_{k_begin} .. t_{k_end} (times[0] is t_{k_begin}: the caller builds the grid per chunk, so
 * that its memory does not grow with the run). Returns
 * out->function: VK_OK when all steps were done; otherwise the failing step is
 * k_begin + out->steps_done (for VK_NON_FINITE: the step that ended at the non-finite point,
 * whose row is not written: the caller records it with its report; for VK_TERMINATED the step
 * is complete, its row written and counted in steps_done). */
VK_EXPORT int32_t vk_step_chunk(const vk_system *s, const double *times, double *rows,
                                int64_t k_begin, int64_t k_end, int64_t row_begin,
                                vk_outcome *out);

/* VK_ABI_VERSION, and the sizes of the structures above (0: vk_system, 1: vk_fmu, 2: vk_port,
 * 3: vk_record, 4: vk_outcome; 0 for anything else), so that a binding can check its layout. */
VK_EXPORT int32_t vk_abi_version(void);
VK_EXPORT size_t vk_sizeof(int32_t which);

#endif
