"""A scenario's system for other co-simulation engines: OSP and SSP structures, and a run in
OSP libcosim."""
