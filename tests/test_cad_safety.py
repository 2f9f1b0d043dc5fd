"""A CAD design from someone else is data, never code (issue 21, item 1): a hostile .geo statement is refused, with
the file and line, by every command that loads a design and by the API, before gmsh reads a byte of it; nothing
runs, nothing is written outside, the process goes on. Behind the scan, the isolated reader keeps even a statement
the scan would miss from ending, hanging or retuning the calling process and from writing by a relative path
beside the user's files."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import mrdesign
from mrdesign.cli import main
from mrdesign.errors import InputError
from mrdesign.io import read_toml
from mrdesign.magnetics import cad_import
from mrdesign.magnetics.geometry import DESIGNS
from mrdesign.pipeline.sweep import evaluate_point, point_design

GEO = (DESIGNS / "bridge-cad.geo").read_text()
DESIGN = (DESIGNS / "bridge-cad.toml").read_text().replace('file = "bridge-cad.geo"', 'file = "m.geo"')

# statement kind -> (text put at the top of the model, {d}: the design's folder, {o}: a folder outside it)
HOSTILE = {
    "SystemCall": 'SystemCall "touch {o}/marker";',
    "NonBlockingSystemCall": 'NonBlockingSystemCall "touch {o}/marker";',
    "Printf to a file": 'Printf("owned") > "{o}/marker";',
    "CreateDir": 'CreateDir "{o}/marker";',
    "Include": 'Include "{o}/other.geo";',
    "Exit": "Exit;",
    "For loop": "For i In {{1:1e9}}\n  x = i;\nEndFor",
    "Mesh option": "Mesh.MeshSizeMax = 1e-7;",
    "General option in an expression": "lc = General.NumThreads * 1e-3;",
}


@pytest.fixture
def hostile(tmp_path, request):
    """A design folder with a hostile model m.geo; returns (design file, outside folder)."""
    design_dir, outside = tmp_path / "design", tmp_path / "outside"
    design_dir.mkdir()
    outside.mkdir()
    (outside / "other.geo").write_text(f'SystemCall "touch {outside}/marker";\n')
    line = HOSTILE[request.param].format(d=design_dir, o=outside)
    (design_dir / "m.geo").write_text(line + "\n" + GEO)
    (design_dir / "d.toml").write_text(DESIGN)
    return design_dir / "d.toml", outside


def _unharmed(outside: Path, design_dir: Path):
    assert sorted(p.name for p in outside.iterdir()) == ["other.geo"]  # no marker, no file, no folder
    assert sorted(p.name for p in design_dir.iterdir()) == ["d.toml", "m.geo"]  # nothing written beside it


def _assert_clear(code, err, design_dir):
    assert code == 2, err
    assert "Traceback" not in err
    assert str(design_dir / "m.geo") in err and "line 1" in err  # the file and the line of the statement


@pytest.mark.parametrize("hostile", list(HOSTILE), indirect=True)
def test_api_load_design_refuses_the_statement(hostile):
    design, outside = hostile
    with pytest.raises(InputError) as err:
        mrdesign.load_design(design)
    assert err.value.source == str(design.parent / "m.geo") and err.value.field == "line 1"
    assert "may only draw geometry" in err.value.message
    _unharmed(outside, design.parent)


COMMANDS = {
    "fem": lambda d, o: ["fem", "--geometry", str(d), "--out", str(o)],
    "map": lambda d, o: ["map", "--geometry", str(d), "--out", str(o)],
    "fit --geometry": lambda d, o: ["fit", "--geometry", str(d), "--out", str(o / "d.toml")],
    "run --dry-run": lambda d, o: ["run", str(d.parent / "p.toml"), "--dry-run", "--out", str(o)],
    "sweep": lambda d, o: ["sweep", str(d.parent / "s.toml"), "--scheduler", "in-process", "--out", str(o)],
    "optimize": lambda d, o: ["optimize", str(d.parent / "st.toml"), "--scheduler", "in-process", "--out", str(o)],
}
STUDY = (
    'name = "st"\n[design]\ngeometry = "d.toml"\n[variables]\n"coil.wire_diameter" = [0.0003, 0.0004]\n'
    '[objective]\nmaximise = "dynamic_range"\n[evaluate]\nreference_velocity_m_s = 0.1\n'
)  # without currents_A the study reads its design when it is loaded (with them, only at the first point)


@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.parametrize("hostile", list(HOSTILE), indirect=True)
def test_every_command_refuses_the_statement(hostile, command, tmp_path, capsys, monkeypatch):
    design, outside = hostile
    (design.parent / "p.toml").write_text('name = "p"\n[design]\ngeometry = "d.toml"\n')
    (design.parent / "s.toml").write_text(
        'name = "s"\n[design]\ngeometry = "d.toml"\n[parameters]\n"coil.wire_diameter" = [0.000321]\n'
        "[evaluate]\ncurrents_A = [0.0, 1.0]\nreference_velocity_m_s = 0.1\n"
    )
    (design.parent / "st.toml").write_text(STUDY)
    monkeypatch.chdir(tmp_path)
    code = main(COMMANDS[command](design, tmp_path / "out"))
    _assert_clear(code, capsys.readouterr().err, design.parent)
    assert sorted(p.name for p in outside.iterdir()) == ["other.geo"]
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").rglob("*.json"))


@pytest.mark.parametrize("hostile", ["SystemCall", "Exit", "For loop"], indirect=True)
def test_a_sweep_point_evaluated_on_a_worker_refuses_the_statement(hostile):
    design, outside = hostile
    base = read_toml(design)
    row = evaluate_point(
        point_design(base, {}, design.parent), {"currents_A": [0.0, 1.0], "reference_velocity_m_s": 0.1}
    )
    assert row["status"] == "error"
    assert "m.geo" in row["error"] and "line 1" in row["error"]
    _unharmed(outside, design.parent)


def test_a_sweep_parameter_cannot_point_the_model_outside(tmp_path):
    (tmp_path / "design").mkdir()
    base = {"model": {"file": "m.geo"}}
    for values_dir in (None, tmp_path / "design"):  # a swept value is held to the sweep file's folder
        with pytest.raises(InputError, match="must be a file in the folder of the file that names it") as err:
            point_design(base, {"model.file": "../outside.geo"}, tmp_path / "design", values_dir)
        assert err.value.field == "model.file"


def _design_dir(tmp_path, model_file):
    folder = tmp_path / "design"
    folder.mkdir(exist_ok=True)
    (tmp_path / "outside.geo").write_text(GEO)
    (folder / "d.toml").write_text(DESIGN.replace('file = "m.geo"', f"file = {model_file!r}".replace("'", '"')))
    return folder


@pytest.mark.parametrize("model_file", ["../outside.geo", "{outside}", "link.geo"])
def test_model_file_must_lie_in_the_design_folder(tmp_path, model_file):
    folder = _design_dir(tmp_path, model_file.format(outside=tmp_path / "outside.geo"))
    (folder / "link.geo").symlink_to(tmp_path / "outside.geo")
    with pytest.raises(InputError, match="must be a file in the design's folder") as err:
        mrdesign.load_design(folder / "d.toml")
    assert err.value.field == "model.file" and err.value.source == str(folder / "d.toml")


def test_an_explicit_model_folder_is_the_callers_choice(tmp_path):
    folder = _design_dir(tmp_path, "../outside.geo")
    from mrdesign.damper.design import DamperDesign

    design = DamperDesign.from_toml(folder / "d.toml", model_folder=tmp_path)
    assert design.piston.gap == pytest.approx(0.001, rel=1e-9)  # bridge-cad.geo: g = 0.001


@pytest.mark.parametrize(
    "content, message",
    [
        ("", "is empty"),
        ("// only a comment\n", "is empty"),
        (bytes(range(256)) * 4, "not a text file"),
        ("Point(1) = {0, 0, 0;\n", "not a complete statement"),
        ('Error("boom");\n', "stops reading with a message"),
        ("x = 1;\ny = z + 1;\n", "'z', which is neither a variable"),
        (
            "Point(1) = {0, 0, 0};\nPoint(1) = {1, 0, 0};\n",
            "gmsh could not read the model: GEO point with tag 1 already exists",
        ),
    ],
)
def test_gmsh_read_errors_name_the_file(tmp_path, content, message):
    model = tmp_path / "m.geo"
    model.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(InputError, match=message) as err:
        cad_import.read_model(model)
    assert err.value.source == str(model)


# --- behind the scan: what the isolated reader alone guarantees ------------------------------------------------


@pytest.fixture
def unscanned(monkeypatch):
    """The reader with the scan switched off, to test the isolation on its own."""
    monkeypatch.setattr(cad_import, "scan_geo", lambda *args: None)


def test_isolation_a_model_that_exits_does_not_end_the_caller(tmp_path, unscanned):
    (tmp_path / "m.geo").write_text("Exit;\n" + GEO)
    with pytest.raises(InputError, match="model reader"):
        cad_import.read_model(tmp_path / "m.geo")


def test_isolation_a_model_that_loops_is_stopped(tmp_path, unscanned):
    (tmp_path / "m.geo").write_text("x = 0;\nFor i In {1:1e12}\n  x = x + 1;\nEndFor\n")
    with pytest.raises(InputError, match="longer than 3 s"):
        cad_import.read_model(tmp_path / "m.geo", timeout_s=3)


def test_isolation_relative_writes_land_in_an_empty_folder_that_is_removed(tmp_path, unscanned, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "m.geo").write_text(
        'Printf("owned") > "written.txt";\nCreateDir "made";\nMesh.MeshSizeMax = 1e-7;\n' + GEO
    )
    model = cad_import.read_model(tmp_path / "m.geo")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.geo"]
    assert "winding" in model.surfaces
    import gmsh

    gmsh.initialize()  # the option was set in the child's gmsh, never in this process's
    try:
        assert gmsh.option.getNumber("Mesh.MeshSizeMax") > 1e20
    finally:
        gmsh.finalize()


def test_sigterm_while_gmsh_works_reaches_python(tmp_path):
    """gmsh installs C handlers for SIGTERM that end the process silently (exit -15); inside a gmsh session
    Python's handler must still run (the CLI turns it into its one-line message and exit 130)."""
    script = (
        "import os, signal, sys\n"
        "from mrdesign.magnetics.mesh import gmsh_session\n"
        "def stop(signum, frame):\n"
        "    raise KeyboardInterrupt\n"
        "signal.signal(signal.SIGTERM, stop)\n"
        "try:\n"
        "    with gmsh_session() as gmsh:\n"
        "        os.kill(os.getpid(), signal.SIGTERM)\n"
        "        gmsh.model.occ.addRectangle(0, 0, 0, 1, 1)\n"
        "except KeyboardInterrupt:\n"
        "    sys.exit(130)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(mrdesign.__file__).parents[1])}
    proc = subprocess.run([sys.executable, "-c", script], env=env, timeout=60, capture_output=True)
    assert proc.returncode == 130, (proc.returncode, proc.stderr[-500:])
    assert proc.returncode != -signal.SIGTERM


def test_a_built_in_kernel_model_is_flattened_to_plain_geometry(tmp_path):
    (tmp_path / "m.geo").write_text(
        "lc = 0.01;\nPoint(1) = {0, 0, 0, lc}; Point(2) = {0.02, 0, 0, lc}; Point(3) = {0.02, 0.01, 0, lc};\n"
        "Point(4) = {0, 0.01, 0, lc};\nLine(1) = {1, 2}; Line(2) = {2, 3}; Line(3) = {3, 4}; Line(4) = {4, 1};\n"
        'Curve Loop(1) = {1, 2, 3, 4}; Plane Surface(1) = {1};\nPhysical Surface("steel") = {1};\n'
        "Characteristic Length{1, 2} = lc / 2;\n"  # a point size: accepted, and ignored by mrdesign's mesher
    )
    model = cad_import.read_model(tmp_path / "m.geo")
    assert model.flat_suffix == ".geo_unrolled"
    # a 20 mm x 10 mm rectangle: area 2e-4 m^2, centroid at r = 10 mm
    assert model.surfaces["steel"].area == pytest.approx(2e-4, rel=1e-12)
    assert model.surfaces["steel"].mean_radius == pytest.approx(0.01, rel=1e-12)
    from mrdesign.magnetics.mesh import gmsh_session

    with gmsh_session() as gmsh:
        cad_import.load_flat_model(model)
        gmsh.model.mesh.generate(2)
        assert [gmsh.model.getPhysicalName(*g) for g in gmsh.model.getPhysicalGroups(2)] == ["steel"]


def test_a_reader_that_crashes_is_a_clear_error(tmp_path, monkeypatch):
    """OpenCASCADE can crash on a malformed file; the crash stays in the child (here a stand-in that segfaults)."""
    worker = tmp_path / "worker.py"
    worker.write_text("import os, signal\nos.kill(os.getpid(), signal.SIGSEGV)\n")
    monkeypatch.setattr(cad_import, "_WORKER", worker)
    (tmp_path / "m.step").write_text("ISO-10303-21;\n")
    with pytest.raises(InputError, match=r"the model reader crashed \(signal 11\)") as err:
        cad_import.read_model(tmp_path / "m.step")
    assert err.value.source == str(tmp_path / "m.step")


def test_the_scan_accepts_what_draws_a_model(tmp_path):
    from mrdesign.magnetics.geo_scan import scan_geo

    (tmp_path / "m.geo").write_text(
        'SetFactory("OpenCASCADE");\n'
        "/* dimensions [m] */ R = 0.016; g = R / 16; h = Sqrt(2) * g + Pi * 0 - Fabs(-1e-3) ^ 2;\n"
        "p = newp; Point(p) = {0, 0, 0}; Point(p + 1) = {R, 0, 0}; Point(p + 2) = {R, R, 0};\n"
        "Line(1) = {p, p + 1}; Circle(2) = {p + 1, p, p + 2}; Spline(3) = {p, p + 1, p + 2};\n"
        "Rectangle(10) = {0, 0, 0, R, g}; Disk(11) = {R, R, 0, g};\n"
        "Rectangle(12) = {0, -R, 0, R, g};\n"
        "out() = BooleanFragments{ Surface{10}; Delete; }{ Surface{11}; Delete; };\n"
        "BooleanDifference{ Surface{12}; Delete; }{ Surface{out(0)}; }\n"
        "Translate {0, 2 * R, 0} { Surface{12}; }\n"
        "n = #out(); all() = Surface In BoundingBox{-1, -1, -1, 1, 1, 1};\n"
        'Physical Surface("core", 5) = {out(0)}; Physical Surface("air") = {all()}; Physical Curve("axis") = {1};\n'
    )
    # all 22 statements accepted (a refusal raises): the Boolean and transform commands end at their braces,
    # without a semicolon, as in gmsh's grammar; comments are not statements
    assert scan_geo(tmp_path / "m.geo") == 22
