"""Hostile and careless CAD designs (issue 21, items 1 and 2): .geo scripts that run commands, write, include,
exit, loop or retune gmsh; model paths out of the design's folder; gmsh read errors; coils named as regions; and
STEP files as CAD systems write them, which must give the .geo result (``expect="ok"``).

Each design lives in ``{d}/design/``; a check looks for what a hostile statement would leave in ``{d}`` (a marker
file, a file or folder written out of the design's folder) and, for the STEP cases, compares the pole |B| and
flux linkage with those of the same piston read from the shipped .geo (computed once, same mesher).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import threading
from functools import cache
from pathlib import Path

from bad_inputs import Case

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / "src" / "mrdesign" / "data" / "designs"
GEO = (DESIGNS / "bridge-cad.geo").read_text()
DESIGN = (DESIGNS / "bridge-cad.toml").read_text()
CATEGORY = "CAD design"

HOSTILE = {
    "SystemCall": 'SystemCall "touch marker";',  # runs in the working folder, {d}
    "NonBlockingSystemCall": 'NonBlockingSystemCall "touch marker";',
    "Printf to a file outside": 'Printf("owned") > "../escaped.txt";',
    "CreateDir outside": 'CreateDir "../made";',
    "Include of a file outside": 'Include "../other.geo";',
    "Exit": "Exit;",
    "For loop": "For i In {1:1e12}\n  x = i;\nEndFor",
    "Mesh option": "Mesh.MeshSizeMax = 1e-7;",
    "General option": "General.NumThreads = 64;",
    "GetEnv": 'home = GetEnv("HOME");',
}
OUTSIDE_GEO = 'SystemCall "touch marker";\n' + GEO  # what Include pulls in


def _harm(folder: Path, code, stderr) -> str | None:
    """A marker file a command wrote, or a file or folder written out of the design's folder (gmsh resolves the
    paths of Printf and CreateDir against the .geo's folder, a command runs in the working folder: both {d})."""
    for name in ("marker", "escaped.txt", "made"):
        if (folder / name).exists():
            return f"the design's model wrote {folder / name}"
    return None


COMMANDS = {
    "fem": ["fem", "--geometry", "{d}/design/d.toml", "--out", "{d}/o"],
    "map": ["map", "--geometry", "{d}/design/d.toml", "--out", "{d}/o"],
    "fit --geometry": ["fit", "--geometry", "{d}/design/d.toml", "--out", "{d}/o/d.toml"],
    "run --dry-run": ["run", "{d}/design/p.toml", "--dry-run", "--out", "{d}/o"],
    "sweep": ["sweep", "{d}/design/s.toml", "--scheduler", "in-process", "--out", "{d}/o"],
    "optimize": ["optimize", "{d}/design/st.toml", "--scheduler", "in-process", "--out", "{d}/o"],
}
PIPELINE = 'name = "p"\n[design]\ngeometry = "d.toml"\n'
STUDY = (
    'name = "st"\n[design]\ngeometry = "d.toml"\n[variables]\n"coil.wire_diameter" = [0.0003, 0.0004]\n'
    '[objective]\nmaximise = "dynamic_range"\n[evaluate]\nreference_velocity_m_s = 0.1\n'
)  # without currents_A the study reads its design when it is loaded (with them, only at the first point)
SWEEP = (
    'name = "s"\n[design]\ngeometry = "d.toml"\n[parameters]\n"coil.wire_diameter" = [0.000321]\n'
    "[evaluate]\ncurrents_A = [0.0, 1.0]\nreference_velocity_m_s = 0.1\n"
)


GEO_DESIGN = DESIGN.replace('file = "bridge-cad.geo"', 'file = "m.geo"')


def _files(geo, design=GEO_DESIGN, model="m.geo", **more):
    files = {
        "design/": None,  # a folder: made first
        "design/d.toml": design,
        "design/p.toml": PIPELINE,
        "design/s.toml": SWEEP,
        "design/st.toml": STUDY,
        "other.geo": OUTSIDE_GEO,
        "outside.geo": GEO,
    }
    if geo is not None:
        files[f"design/{model}"] = geo
    files.update(more)
    return files


def _fem():
    return ["fem", "--geometry", "{d}/design/d.toml", "--no-error-estimate", "--out", "{d}/o"]


_LOCK = threading.Lock()  # the checks run in the benchmark's threads; gmsh is one per process


@cache
def _solve_reference() -> tuple:
    from mrdesign.magnetics.geometry import load_piston
    from mrdesign.magnetics.piston import PistonModel

    result = PistonModel(load_piston(DESIGNS / "bridge-cad.toml")).solve(1.0, error_estimate=False)
    return tuple(p.mean_B_T for p in result.poles), result.flux_linkage_Wb


def _reference() -> tuple:
    """Pole |B| [T] and flux linkage [Wb] at 1 A of the shipped .geo (same mesher, no error estimate)."""
    with _LOCK:
        return _solve_reference()


def _same_as_geo(folder: Path, code, stderr) -> str | None:
    harm = _harm(folder, code, stderr)
    if harm or code != 0:
        return harm
    result = json.loads((folder / "o" / "fem.json").read_text())
    poles, linkage = _reference()
    found = [p["mean_B_T"] for p in result["poles"]] + [result["flux_linkage_Wb"]]
    for got, want in zip(found, [*poles, linkage]):
        if abs(got / want - 1) > 5e-4:
            return f"silently wrong: {got:.5g} instead of {want:.5g} (the .geo result), beyond 0.05 %"
    return None


_STEP_WRITER = """
import json, sys
from pathlib import Path
sys.path.insert(0, sys.argv[1])
from cad_support import inside_points, write_step_one_product, write_step_per_face
geo, out = Path(sys.argv[2]), Path(sys.argv[3])
for name, write, unit in (
    ("per-face-mm", write_step_per_face, "mm"), ("per-face-m", write_step_per_face, "m"),
    ("mislabelled", write_step_per_face, "mislabelled"),
    ("one-product-mm", write_step_one_product, "mm"), ("one-product-m", write_step_one_product, "m"),
):
    write(geo, out / (name + ".step"), unit)
(out / "points.json").write_text(json.dumps(inside_points(geo)))
"""


@cache
def _step_files() -> dict:
    """STEP exports of the shipped CAD piston by tests/cad_support.py (in a process of their own: gmsh's state
    and OpenCASCADE's banners stay out of this one): name -> (text, the design's [model.points] table or "")."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = [sys.executable, "-c", _STEP_WRITER, str(ROOT / "tests"), str(DESIGNS / "bridge-cad.geo"), tmp]
        subprocess.run(argv, check=True, capture_output=True, timeout=120)
        points = json.loads((Path(tmp) / "points.json").read_text())
        table = "[model.points]\n" + "\n".join(f"{k} = {v}" for k, v in points.items())
        names = ("per-face-mm", "per-face-m", "mislabelled", "one-product-mm", "one-product-m")
        return {n: ((Path(tmp) / f"{n}.step").read_text(), table if n.startswith("one") else "") for n in names}


class _StepFiles(dict):
    """A STEP case's files, the export made when the case runs, not when the cases are listed (the fast
    in-process test lists them all and runs none of these)."""

    def __init__(self, export: str):
        super().__init__(_files(None))
        self.export = export

    def items(self):
        if "design/m.step" not in self:
            text, extra = _step_files()[self.export]
            self["design/d.toml"] = DESIGN.replace('file = "bridge-cad.geo"', f'file = "m.step"\n{extra}\n')
            self["design/m.step"] = text
        return super().items()


def _step_case(export, title, expect="ok"):
    check = _same_as_geo if expect == "ok" else _harm
    return Case(CATEGORY, title, _fem(), _StepFiles(export), False, expect, check)


def cases() -> list:
    """Every CAD case: hostile statements through every command that loads a design, the model path, read
    errors, coils named as regions, and STEP files as CAD systems write them."""
    out = []
    for kind, statement in HOSTILE.items():
        for command, argv in COMMANDS.items():
            if command != "fem" and kind not in ("SystemCall", "Exit", "For loop", "Include of a file outside"):
                continue  # every kind through fem; the worst through every command
            files = _files(statement + "\n" + GEO)
            out.append(Case(CATEGORY, f"{kind} via {command}", argv, files, check=_harm))
    for title, model in (("model.file ../outside.geo", "../outside.geo"), ("model.file absolute", "/etc/hosts.geo")):
        design = DESIGN.replace('file = "bridge-cad.geo"', f'file = "{model}"')
        out.append(Case(CATEGORY, title, COMMANDS["fem"], _files(None, design), check=_harm))
    for title, geo in (
        ("empty .geo", ""),
        ("binary .geo", bytes(range(256)) * 4),
        (".geo syntax error", "Point(1) = {0, 0, 0;\n"),
        ('.geo Error("...")', 'Error("boom");\n'),
        (".geo unknown variable", "x = 1;\ny = z + 1;\n"),
        (".geo duplicate point", "Point(1) = {0, 0, 0};\nPoint(1) = {1, 0, 0};\n"),
        (".geo without named surfaces", GEO.split("// the pieces keep")[0]),
    ):
        out.append(Case(CATEGORY, title, COMMANDS["fem"], _files(geo), check=_harm))
    edits = (
        ("gap.regions naming the coil", ('regions = ["gap_lower", "gap_upper"]', 'regions = ["winding"]'), True),
        ("coil also under [regions]", ('air = "air"', 'air = "air"\nwinding = "AISI 1018"'), True),
    )
    for title, (old, new), fast in edits:
        design = DESIGN.replace('file = "bridge-cad.geo"', 'file = "m.geo"').replace(old, new)
        out.append(Case(CATEGORY, title, _fem(), _files(GEO, design), fast, check=_harm))
    out.append(_step_case("per-face-mm", "STEP, a product per face, mm"))
    out.append(_step_case("per-face-m", "STEP, a product per face, m"))
    out.append(_step_case("one-product-mm", "STEP, one product, mm"))
    out.append(_step_case("one-product-m", "STEP, one product, m"))
    out.append(_step_case("mislabelled", "STEP drawn in m, labelled mm", expect="clear"))
    return out
