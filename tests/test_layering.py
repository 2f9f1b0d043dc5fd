"""The package layout states the data flow: no module imports from a later stage.

Stages in order: materials → magnetics (FEM) → gapfield (the FEM → damper interface) → damper → fit →
machine → control → pipeline → cli. ``errors``, ``integrity``, ``io``, ``schema``, ``quality`` and ``plotting`` are
shared by all and import no stage. Imports inside functions count too: a lazy import is still a dependency.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "mrdesign"
ORDER = [
    "errors",
    "integrity",
    "io",
    "schema",
    "quality",
    "plotting",
    "materials",
    "magnetics",
    "gapfield",
    "damper",
    "fit",
    "machine",
    "control",
    "pipeline",
    "api",
    "cli",
    "__main__",
]
SHARED = {"errors", "integrity", "io", "schema", "quality", "plotting"}


def stage_of(module: str) -> str:
    """The stage a module belongs to; ``__init__`` for the package root and its attributes (``__version__``,
    ``_API``)."""
    stage = module.split(".")[1] if "." in module else "__init__"
    is_module = (PACKAGE / f"{stage}.py").is_file() or (PACKAGE / stage).is_dir()
    return stage if is_module else "__init__"


def imports(path: Path):
    """(line, absolute mrdesign module) of every import in a source file."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    package = parts[:-1] if parts[-1] != "__init__" else parts
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(package[: len(package) - node.level + 1])
                target = ".".join(base + ([node.module] if node.module else []))
                names = [target + "." + a.name for a in node.names] if not node.module else [target]
            elif node.module and node.module.startswith("mrdesign"):
                names = [node.module]
            else:
                continue
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names if a.name.startswith("mrdesign")]
        else:
            continue
        for name in names:
            yield node.lineno, name


SOURCES = sorted(PACKAGE.rglob("*.py"))


def test_every_stage_is_ranked():
    stages = {stage_of(".".join(p.relative_to(PACKAGE.parent).with_suffix("").parts)) for p in SOURCES}
    assert stages - {"__init__"} <= set(ORDER), stages - set(ORDER)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_import_from_a_later_stage(path):
    here = stage_of(".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts))
    if here == "__init__":  # the package root re-exports the public API
        return
    rank = ORDER.index(here)
    bad = []
    for line, target in imports(path):
        there = stage_of(target)
        if there == "__init__":  # `from mrdesign import __version__`
            continue
        if there not in SHARED and here in SHARED or ORDER.index(there) > rank:
            bad.append(f"line {line}: {here} imports {target}")
    assert not bad, "\n".join(bad)
