"""The paper's study on top of the engine (Nguyen and Ahn 2023): scenario files, the paper's facts,
metrics, reports, plots, sweeps, tuning and the fidelity study."""
