"""The command line, ``vsphs`` and ``python -m vsphs``."""
