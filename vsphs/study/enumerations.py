"""The enumerations of the FMUs' variable tables as named constants: written by
fmu/scripts/enumerations.py from fmu/*/variables.def (do not edit; the C code has the
same names, vartable.h: <type>_<C_NAME>). ``ITEMS`` maps each value to the item's name
in modelDescription.xml."""


class ControllerMode:
    """vsphs_controller: The three controllers compared in the paper (docs/controller.md)"""

    DESO_OFRBC = 1
    SESO_OFRBC = 2
    VF_PID = 3
    ITEMS = {1: 'DESO-OFRBC', 2: 'SESO-OFRBC', 3: 'VF-PID'}


class ObserverDiscretization:
    """vsphs_controller: How the observers and the dynamic-surface filters are advanced over a sample (docs/controller.md, docs/fidelity.md)"""

    REFERENCE_EULER = 1
    EULER_SUBSTEPS = 2
    LINEARLY_IMPLICIT = 3
    ROSENBROCK2 = 4
    ITEMS = {1: 'reference_euler', 2: 'euler_substeps', 3: 'linearly_implicit', 4: 'rosenbrock2'}


class TrajectoryShape:
    """vsphs_reference: Family of the reference trajectory (fmu/reference/trajectory.h)"""

    PAPER = 1
    SMOOTH_STEP = 2
    RAMP = 3
    SINE = 4
    CHIRP = 5
    ITEMS = {1: 'paper', 2: 'smooth_step', 3: 'ramp', 4: 'sine', 5: 'chirp'}
