"""The benchmark's peer engines are optional: `make bench` installs ecospy, whose library needs
Debian's libtbb12; where that library does not load, the benchmark says so and goes on with the
rest (bench/ecos_peer.py), instead of stopping at the import."""
from __future__ import annotations

import builtins
import sys

from conftest import REPO

sys.path.insert(0, str(REPO / "bench"))
import ecos_peer  # noqa: E402


def ecos_import_raises(monkeypatch, exc: Exception) -> None:
    """`import ecospy` raises exc from here on (the test's monkeypatch undoes it)."""
    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name == "ecospy":
            raise exc
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)


def test_an_ecospy_whose_library_does_not_load_is_a_skip_that_names_it(monkeypatch):
    ecos_import_raises(monkeypatch, OSError("libtbb.so.12: cannot open shared object file: No"
                                            " such file or directory"))
    result = ecos_peer.ecos_peer(None, 1)  # skips before it needs the scenario
    assert "libtbb.so.12" in result["skipped"] and "apt-get install libtbb12" in result["skipped"]


def test_without_ecospy_the_skip_says_how_to_install_it(monkeypatch):
    ecos_import_raises(monkeypatch, ImportError("No module named 'ecospy'"))
    assert "pip install" in ecos_peer.ecos_peer(None, 1)["skipped"]
