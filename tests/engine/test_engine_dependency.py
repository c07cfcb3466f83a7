"""The engine is a library of its own: importing every module of vsphs.engine, in a fresh
interpreter, loads no other module of vsphs (the study, CI, export and CLI layers build on the
engine, never the other way round)."""

from __future__ import annotations

import json
import subprocess
import sys

PROBE = """
import importlib, json, pkgutil, sys
import vsphs.engine
for m in pkgutil.iter_modules(vsphs.engine.__path__, "vsphs.engine."):
    importlib.import_module(m.name)
print(json.dumps(sorted(n for n in sys.modules if n == "vsphs" or n.startswith("vsphs."))))
"""


def test_the_engine_imports_nothing_else_of_vsphs():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         check=True).stdout
    loaded = json.loads(out.splitlines()[-1])
    engine = [n for n in loaded if n.startswith("vsphs.engine.")]
    assert len(engine) >= 10, f"the probe imported too little of the engine: {engine}"
    others = [n for n in loaded if n != "vsphs" and n != "vsphs.engine"
              and not n.startswith("vsphs.engine.")]
    assert others == [], f"vsphs.engine pulls in {others}"
