"""Continuous integration of results: reference results, baselines and the ``check`` command."""
