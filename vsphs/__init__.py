"""vsphs: co-simulation kit for a pump-controlled hydraulic rotary actuator (FMI 2.0/3.0 FMUs in
C and a Python master).

The package, each layer using only those listed before it:

- :mod:`vsphs.engine`  the generic FMI co-simulation engine for any FMI 2.0/3.0 co-simulation
  FMU (it imports nothing else of vsphs): :func:`vsphs.engine.simulate`, the system description
  and its builder, the generic scenario-file keys, Gauss-Seidel/Jacobi, observers, events, the
  compiled stepping kernel, :class:`~vsphs.engine.results.Result` and result files
- :mod:`vsphs.study`   the paper's study (Nguyen and Ahn 2023): its facts (:mod:`vsphs.study.paper`),
  scenario files, the study's master, metrics, reports, plots, sweeps, tuning, the fair
  comparison and the fidelity study
- :mod:`vsphs.ci`      reference results, baselines and ``check``
- :mod:`vsphs.export`  OSP and SSP system structures, a run in OSP libcosim
- :mod:`vsphs.cli`     the command line (``vsphs``, ``python -m vsphs``)

docs/engine.md shows the layout as a table and the engine's API.
"""
