"""The package layout states the data flow: no module imports from a later stage.

Stages in order: materials → magnetics (FEM) → gapfield (the FEM → damper interface) → damper → fit →
machine → control → pipeline → cli. ``errors``, ``integrity``, ``io``, ``cache``, ``schema``, ``quality``, ``progress``, ``plotting``, ``numba_cache`` and ``parallel`` are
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
    "cache",
    "schema",
    "quality",
    "progress",
    "plotting",
    "numba_cache",
    "parallel",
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
SHARED = {"errors", "integrity", "io", "cache", "schema", "quality", "progress", "plotting", "numba_cache", "parallel"}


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


# ---- the machine's state vector is indexed through its layout only ----------------------------------------------
LAYOUT_MODULE = PACKAGE / "machine" / "layout.py"
STATE_ARRAYS = {"y", "dy", "y0", "y_eq", "yt", "ynew", "Yi", "y_ahead", "state", "states", "S", "base", "initial_state"}
"""Names the machine's code gives a state vector, its rate or a history of states (plain names or attributes)."""


def _int_literal_in(node) -> bool:
    return any(isinstance(n, ast.Constant) and type(n.value) is int for n in ast.walk(node))


def literal_state_subscripts(source: str) -> list:
    """(line, text) of every subscript of a state array (`STATE_ARRAYS`) that slices it with an integer
    literal in a bound or step (``y[16:20]``, ``S[:, o + 3 : o + 7]``, ``y[o : o + 3 * n : 3]``) or indexes it by a
    bare integer literal other than 0 (``y[16]``)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Subscript):
            continue
        value = node.value
        name = value.id if isinstance(value, ast.Name) else value.attr if isinstance(value, ast.Attribute) else None
        if name not in STATE_ARRAYS:
            continue
        parts = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
        bad = False
        for part in parts:
            if isinstance(part, ast.Slice):
                bad |= any(b is not None and _int_literal_in(b) for b in (part.lower, part.upper, part.step))
            elif isinstance(part, ast.Constant) and type(part.value) is int and part.value != 0:
                bad = True
        if bad:
            found.append((node.lineno, ast.unparse(node)))
    return found


def sees_machine_state(path: Path) -> bool:
    """Modules of the machine and control stages, and any module importing the machine."""
    rel = path.relative_to(PACKAGE).parts
    if rel[0] in ("machine", "control"):
        return True
    return any(name.startswith("mrdesign.machine") for _, name in imports(path))


STATE_SOURCES = [p for p in SOURCES if p != LAYOUT_MODULE and sees_machine_state(p)]


def test_the_slice_rule_finds_literal_slices():
    """The rule catches the forms the kernel used before its layout module (and not the named ones)."""
    before = "y[16:20] = q\nd = S[:, o + 3 : o + 7]\ny[o + 2 : o + 3 * n : 3] = v\nR = rot(y[3], y[4], y[5], y[6])\n"
    assert [line for line, _ in literal_state_subscripts(before)] == [1, 2, 3, 4, 4, 4, 4]
    after = "y[lay.quaternion(TUB)] = q\nd = S[:, lay.position(b)]\nx = y[j + DAMPER_Z]\nw = states[k, i]\n"
    assert literal_state_subscripts(after) == []


@pytest.mark.parametrize("path", STATE_SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_literal_state_slice_outside_the_layout(path):
    """The machine's state is indexed through `mrdesign.machine.layout` only (named offsets and slices)."""
    found = literal_state_subscripts(path.read_text())
    assert not found, f"literal state subscripts (use mrdesign.machine.layout): {found}"


# --- objects between stages, not files ---------------------------------------------------------------------

READERS = {"BoucWenParameters", "FittedDamper", "DamperDesign", "MachineConfig"}
"""Classes whose ``from_toml`` turns a damper, design or machine file into the object a stage passes on."""
BOUNDARIES = {
    ("fit/chain.py", "as_design"): "a design given as a file or shipped name",
    ("fit/chain.py", "fitted_damper"): "the fit cache: a fit made now and one cached are read from the same file",
    ("control/compare.py", "machine_of"): "a machine given as a file",
    ("machine/config.py", "reference"): "the shipped reference machine",
    ("api.py", "load_design"): "a design given as a file or shipped name",
}
"""The only functions of the fit, machine and control stages and the API that read those files: where a user's file
(or the fit cache) becomes an object. Everything after them takes the object (``FittedDamper.of`` is the damper's
boundary, in the damper stage)."""


def _functions(tree):
    """(name of the enclosing top-level function or method, node) for every node of a module."""
    for top in tree.body:
        scopes = [top] if not isinstance(top, ast.ClassDef) else top.body
        for scope in scopes:
            name = getattr(scope, "name", None)
            for node in ast.walk(scope):
                yield name, node


@pytest.mark.parametrize(
    "path",
    [p for p in SOURCES if p.relative_to(PACKAGE).parts[0] in ("fit", "machine", "control", "api.py")],
    ids=lambda p: str(p.relative_to(PACKAGE)),
)
def test_later_stages_take_objects_not_files(path):
    """No stage after the damper reads a damper, design or machine file except at its boundaries: run functions,
    sweeps and the tuner take FittedDamper, DamperDesign and MachineConfig objects."""
    where = path.relative_to(PACKAGE).as_posix()
    bad = []
    for function, node in _functions(ast.parse(path.read_text())):
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "from_toml"
            and isinstance(node.func.value, ast.Name)
            and (node.func.value.id in READERS or node.func.value.id == "cls")
            and (where, function) not in BOUNDARIES
            and not (node.func.value.id == "cls" and function == "from_toml")
        ):
            bad.append(f"line {node.lineno}: {node.func.value.id}.from_toml in {function}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("path", [p for p in SOURCES if p.name != "io.py"], ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_temporary_toml_passes_anything_on(path):
    """No function writes a temporary TOML file (``tempfile`` with ``toml_text``/``write_toml``) to hand a design or a
    machine to the next call: they are built from their contents (``DamperDesign.from_dict``, ``MachineConfig(...)``)."""
    tree = ast.parse(path.read_text())
    bad = []
    for top in ast.walk(tree):
        if not isinstance(top, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        names = {n.id for n in ast.walk(top) if isinstance(n, ast.Name)} | {
            n.attr for n in ast.walk(top) if isinstance(n, ast.Attribute)
        }
        if "tempfile" in names and names & {"toml_text", "write_toml"}:
            bad.append(f"line {top.lineno}: {top.name}")
    assert not bad, "\n".join(bad)


# --- no private name crosses a module boundary ----------------------------------------------------------------------


def _private(name: str) -> bool:
    """A leading underscore and not a dunder (``__version__``, ``__all__`` are public)."""
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def private_imports(source: str) -> list:
    """(line, text) of every import that reaches another module's private name: ``from X import _name`` (also
    aliased, ``from X import _name as name``) and ``import X._module``. Aliasing a public name to a private local
    one (``from X import save_figure as _save``) is fine: the other module's name is public."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            found += [
                (node.lineno, f"from {'.' * node.level}{node.module or ''} import {a.name}")
                for a in node.names
                if _private(a.name)
            ]
        elif isinstance(node, ast.Import):
            found += [
                (node.lineno, f"import {a.name}") for a in node.names if any(_private(p) for p in a.name.split("."))
            ]
    return sorted(found)


def test_the_private_import_rule_finds_private_imports():
    """The rule catches the forms the pipeline used before its shared helpers had a public home (and not the
    public ones, nor a public name given a private local alias)."""
    before = (
        "from .optimize import _client, best_feasible\n"
        "def f():\n    from .run import _design_file, _grid\n"
        "from . import _API\n"
        "from .design import _bulk_modulus as bulk\n"
        "import mrdesign._internal\n"
    )
    assert [line for line, _ in private_imports(before)] == [1, 3, 3, 4, 5, 6]
    after = (
        "from .optimize import optional_client, best_feasible\n"
        "from .inputs import resolve_design_file, grid\n"
        "from . import __all__ as _exported, __version__\n"
        "from ..plotting import save_figure as _save\n"
        "import numpy as np\n"
    )
    assert private_imports(after) == []


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_private_name_imported_across_modules(path):
    """A helper another module needs is public in one module with that job (``pipeline/inputs.py`` for the fields
    the pipeline's input files share), never imported by its private name."""
    found = private_imports(path.read_text())
    assert not found, f"private names imported from another module (make them public where they belong): {found}"


@pytest.mark.parametrize("path", sorted(Path(__file__).parent.glob("*.py")), ids=lambda p: p.name)
def test_no_test_imports_a_private_name(path):
    """Tests check what the package offers: a helper worth testing on its own is public."""
    found = private_imports(path.read_text())
    assert not found, f"private names imported by a test (make them public where they belong): {found}"
