"""The repository as a whole: pyflakes finds nothing in the Python code, every repository path
named in README.md, docs/ and the code's comments and docstrings exists, and the product
describes itself as it is: issue numbers appear only in CHANGELOG.md."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from conftest import REPO

PYTHON_TREES = ("vsphs", "tests", "bench", "docs/scripts", "docs/examples", "fmu/scripts")

#: a repository path: a top-level folder of the repository, then at least one component
PATH = re.compile(r"(?<![\w./-])((?:vsphs|tests|docs|fmu|bench|kernel|scenarios|cmake)"
                  r"/[\w.+-]+(?:/[\w.+-]+)*)")
#: paths that exist only in an installed wheel (CMakeLists.txt installs them into the package)
INSTALLED = ("vsphs/fmus", "vsphs/scenarios", "vsphs/references", "vsphs/vsphs_stepper.so")
TEXT = {".md", ".py", ".c", ".h", ".txt", ".toml", ".def", ".cmake"}


def tracked_files() -> list[str]:
    return subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True,
                          check=True).stdout.split()


def _noqa(path: str, line: int) -> bool:
    lines = (REPO / path).read_text(encoding="utf-8").splitlines()
    return 0 < line <= len(lines) and "# noqa" in lines[line - 1]


def test_pyflakes_finds_nothing():
    """pyflakes on all Python code; a line marked ``# noqa`` (an import kept on purpose, e.g.
    a pytest fixture) is let through, as flake8 does, and so are the redefinitions of it."""
    pytest.importorskip("pyflakes")
    p = subprocess.run([sys.executable, "-m", "pyflakes", *PYTHON_TREES], cwd=REPO,
                       capture_output=True, text=True)
    assert not p.stderr, p.stderr
    left = []
    for report in p.stdout.splitlines():
        path, line, _col, message = report.split(":", 3)
        of = re.search(r"redefinition of unused '\w+' from line (\d+)", message)
        if _noqa(path, int(line)) or (of and _noqa(path, int(of[1]))):
            continue
        left.append(report)
    assert not left, "\n".join(left)


def test_every_repository_path_named_exists():
    files = tracked_files()
    assert "README.md" in files and len(files) > 100, "git ls-files gave too little"
    missing = []
    for name in files:
        path = REPO / name
        if not (path.suffix in TEXT or path.name in ("Makefile", "run")):
            continue
        if name.startswith("tests/references") and path.suffix != ".md":
            continue
        if name in ("CHANGELOG.md", "tests/project/test_repository.py"):
            continue   # the history names paths that were; this file names a missing one
        for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace")
                                 .splitlines(), 1):
            for m in PATH.finditer(line):
                named = m.group(1).rstrip(".")
                pattern = line[m.end():m.end() + 1] in ("*", "{", "<", "[")   # a glob, a template
                if pattern or named.startswith(INSTALLED) or (REPO / named).exists():
                    continue
                missing.append(f"{name}:{n}: {named}")
    assert not missing, "\n".join(missing)


def test_the_path_check_sees_a_missing_path(tmp_path):
    """The pattern picks the paths out of prose the way the documents write them."""
    line = "see `tests/fmu/test_plant.py`, (vsphs/engine/results.py) and docs/none.md."
    assert [m.group(1).rstrip(".") for m in PATH.finditer(line)] == [
        "tests/fmu/test_plant.py", "vsphs/engine/results.py", "docs/none.md"]


#: an issue reference: "issue 13", "issues 10-15", "Issue #7"
ISSUE = re.compile(r"\bissues? #?\d+", re.IGNORECASE)


def test_issue_numbers_appear_only_in_the_changelog():
    hits = []
    for name in tracked_files():
        path = REPO / name
        if name == "CHANGELOG.md" or not (path.suffix in TEXT or path.name in ("Makefile", "run")):
            continue
        if name.startswith("tests/references") and path.suffix != ".md":
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace")
                                 .splitlines(), 1):
            if ISSUE.search(line) and name != "tests/project/test_repository.py":
                hits.append(f"{name}:{n}: {line.strip()}")
    assert not hits, "\n".join(hits)
    assert ISSUE.search("the fix of Issue #7") and ISSUE.search("issues 10-15")
