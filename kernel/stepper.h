/* The stepping kernel: the per-macro-step work of a fixed-step co-simulation master over FMI 2.0
 * co-simulation FMUs, run for a chunk of steps in one call.
 *
 * The master (vsphs/engine or vsphs/master.py) loads the FMUs, instantiates and initializes them,
 * applies events and shows progress; between those it hands the kernel a chunk of steps
 * [k_begin, k_end). Step k goes from times[k] to times[k + 1]:
 *
 *   Gauss-Seidel: for each FMU in order: copy its connected inputs from the bus, set them,
 *                 fmi2DoStep(times[k], times[k + 1] - times[k]), get its outputs into the bus;
 *   Jacobi:       copy and set the inputs of every FMU, then step every FMU, then get every
 *                 FMU's outputs;
 *
 * then write row k + 1 of the result (time column 0 is filled by the caller) from the bus and,
 * if asked, check that every Real on the bus is finite.
 *
 * The kernel knows nothing of the models: FMUs, value references, connections and recorded
 * columns are plain arrays. It allocates nothing, keeps no state between calls and never
 * writes outside the arrays it is given. */
#ifndef VSPHS_STEPPER_H
#define VSPHS_STEPPER_H

#include <stddef.h>
#include <stdint.h>

#include "fmi2FunctionTypes.h"

#define VK_ABI_VERSION 1

enum { VK_REAL = 0, VK_INTEGER = 1, VK_BOOLEAN = 2, VK_NTYPES = 3 };

/* what failed (vk_outcome.function) */
enum {
    VK_OK = 0,
    VK_SET_REAL = 1, VK_SET_INTEGER = 2, VK_SET_BOOLEAN = 3,
    VK_DO_STEP = 4,
    VK_GET_REAL = 5, VK_GET_INTEGER = 6, VK_GET_BOOLEAN = 7,
    VK_NON_FINITE = 8,
    VK_BAD_ARGUMENTS = 9
};

/* The variables of one type that one FMU gets (into the bus) or sets (from its own buffer). */
typedef struct vk_port {
    size_t n;
    const fmi2ValueReference *vr;
    void *values;          /* n values of the port's type: inputs, or the FMU's slice of the bus */
    const size_t *source;  /* inputs: bus position of each value's producer; outputs: unused */
} vk_port;

typedef struct vk_fmu {
    fmi2Component component;
    fmi2DoStepTYPE *do_step;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2GetRealTYPE *get_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2GetBooleanTYPE *get_boolean;
    vk_port inputs[VK_NTYPES];
    vk_port outputs[VK_NTYPES];
} vk_fmu;

typedef struct vk_system {
    size_t n_fmus;
    vk_fmu *fmus;                         /* in stepping order */
    int32_t jacobi;                       /* 0: Gauss-Seidel, else Jacobi */
    int32_t check_finite;                 /* stop at a non-finite Real on the bus */
    void *bus[VK_NTYPES];                 /* every output read: fmi2Real, fmi2Integer, fmi2Boolean */
    size_t bus_size[VK_NTYPES];
    size_t n_columns;                     /* width of a result row, time first */
    size_t n_record[VK_NTYPES];           /* recorded columns per type: */
    const size_t *record_bus[VK_NTYPES];  /*   from these bus positions */
    const size_t *record_column[VK_NTYPES]; /* into these columns */
} vk_system;

typedef struct vk_outcome {
    int64_t steps_done;  /* steps completed in this call (rows k_begin+1 .. written) */
    int32_t function;    /* VK_OK or what failed */
    int32_t fmu;         /* index into fmus of the FMU that failed, -1 if none */
    int32_t status;      /* the fmi2Status it returned (fmi2Error for VK_NON_FINITE) */
    int32_t index;       /* VK_NON_FINITE: the first non-finite bus position */
} vk_outcome;

#if defined(_WIN32)
#define VK_EXPORT __declspec(dllexport)
#else
#define VK_EXPORT __attribute__((visibility("default")))
#endif

/* Steps k_begin .. k_end - 1. rows points at row 0 of a row-major (n + 1) x n_columns array of
 * doubles, times at t_0 .. t_n; both must hold at least k_end + 1 entries. Returns
 * out->function: VK_OK when all steps were done; otherwise the failing step is
 * k_begin + out->steps_done, whose row is written only for VK_NON_FINITE (it shows the value). */
VK_EXPORT int32_t vk_step_chunk(const vk_system *s, const double *times, double *rows,
                                int64_t k_begin, int64_t k_end, vk_outcome *out);

/* VK_ABI_VERSION, and the sizes of the structures above (0: vk_system, 1: vk_fmu, 2: vk_port,
 * 3: vk_outcome; 0 for anything else), so that a binding can check its layout. */
VK_EXPORT int32_t vk_abi_version(void);
VK_EXPORT size_t vk_sizeof(int32_t which);

#endif
