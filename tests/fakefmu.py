"""Interface-only FMUs for tests that need no binaries: a zip holding just the
modelDescription.xml that md_gen (fmu/common/md_gen.c) writes from an FMU's variables.def, so
that scenario loading and validation are tested even before (or without) `make fmus`.

md_gen is compiled here with gcc from the model's sources (the same files CMake compiles it
from: fmu/common/*.c and fmu/<part>/*.c), once per test session."""

from __future__ import annotations

import os
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
_DESCRIPTIONS: dict[str, bytes] = {}


def _fmi_headers() -> str:
    import fmpy
    return os.path.join(os.path.dirname(fmpy.__file__), "c-code")


def md_gen_output(part: str) -> bytes:
    """modelDescription.xml of fmu/<part>, as md_gen writes it."""
    if part not in _DESCRIPTIONS:
        common, model = REPO / "fmu" / "common", REPO / "fmu" / part
        sources = sorted(str(p) for p in common.glob("*.c") if p.name != "md_gen.c")
        sources += sorted(str(p) for p in model.glob("*.c"))
        with tempfile.TemporaryDirectory(prefix=f"md_gen_{part}_") as tmp:
            exe, xml = Path(tmp) / "md_gen", Path(tmp) / "modelDescription.xml"
            env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
            subprocess.run(["gcc", "-std=c11", "-O0", f"-I{common}", f"-I{model}",
                            f"-I{_fmi_headers()}", str(common / "md_gen.c"), *sources, "-lm",
                            "-o", str(exe)], check=True, env=env)
            # md_gen lists the sources it is given in the description (SourceFiles)
            subprocess.run([str(exe), str(xml), *(Path(s).name for s in sources)], check=True,
                           env=env)
            _DESCRIPTIONS[part] = xml.read_bytes()
    return _DESCRIPTIONS[part]


def model_description(part: str, overrides: dict[str, str] | None = None) -> bytes:
    """md_gen's modelDescription.xml of fmu/<part>; ``overrides`` = {"<variable>": {attribute:
    value}} edits attributes of ScalarVariable elements."""
    if not overrides:
        return md_gen_output(part)
    root = ET.fromstring(md_gen_output(part))
    for var in root.iter("ScalarVariable"):
        for attr, value in overrides.get(var.get("name"), {}).items():
            var.set(attr, value)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def write_fake_fmus(directory: Path, overrides: dict[str, dict[str, str]] | None = None) -> Path:
    """vsphs_{plant,controller,reference}.fmu (interface only) in ``directory``.
    ``overrides`` = {"plant.angle_meas": {"variability": "discrete"}} edits variables."""
    directory.mkdir(parents=True, exist_ok=True)
    for part in ("plant", "controller", "reference"):
        mine = {k.split(".", 1)[1]: v for k, v in (overrides or {}).items()
                if k.split(".", 1)[0] == part}
        with zipfile.ZipFile(directory / f"vsphs_{part}.fmu", "w") as z:
            z.writestr("modelDescription.xml", model_description(part, mine))
    return directory
