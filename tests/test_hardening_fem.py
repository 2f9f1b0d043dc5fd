"""Hostile input to the FEM stage: unsafe names, non-text and misplaced files, implausible materials, and
corrupt or edited FEM cache entries (issue 13, the FEM side)."""

import warnings

import numpy as np
import pandas as pd
import pytest

from mrdesign.cli import main
from mrdesign.gapfield import gap_field
from mrdesign.errors import InputError
from mrdesign.magnetics.geometry import load_piston
from mrdesign.magnetics.piston import piston_materials

from conftest import DEFAULT_GEOMETRY


def _design(tmp_path, old, new, name="g.toml"):
    text = DEFAULT_GEOMETRY.read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize("name", ["x/../../../../elsewhere/x", "../up", "a b", ".hidden", "", "x" * 81])
def test_unsafe_design_names_are_refused(tmp_path, name):
    path = _design(tmp_path, 'name = "rd1005-like"', f'name = "{name}"')
    with pytest.raises(InputError, match="letters, digits") as err:
        load_piston(path)
    assert err.value.field == "name" and err.value.source == str(path)


def test_a_file_name_becomes_a_safe_default_name(tmp_path):
    text = DEFAULT_GEOMETRY.read_text().replace('name = "rd1005-like"\n', "")
    path = tmp_path / "my design (v2).toml"
    path.write_text(text)
    assert load_piston(path).name == "my-design-v2"


@pytest.mark.parametrize(
    "content, message",
    [
        (b'name = "caf\xe9"\n', "not UTF-8 text"),  # Latin-1
        ("name = 'x'\n".encode("utf-16"), "not UTF-8 text"),  # UTF-16 with its byte-order mark
        (bytes(range(256)), "not UTF-8 text"),  # binary
    ],
)
def test_non_text_design_files_are_clear_errors(tmp_path, capsys, content, message):
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    assert main(["fem", "--geometry", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and str(path) in err and "Traceback" not in err


def test_a_folder_as_design_is_a_clear_error(tmp_path, capsys):
    assert main(["fem", "--geometry", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "is a folder" in capsys.readouterr().err


def test_a_material_path_never_echoes_the_file(tmp_path, capsys):
    secret = tmp_path / "secret.csv"
    secret.write_text("root:TOPSECRET:0:0\nsecond line\n")
    path = _design(tmp_path, 'core = "AISI 1018"', f'core = "{secret}"')
    assert main(["fem", "--geometry", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "materials.core" in err and "TOPSECRET" not in err and "missing column" in err


@pytest.mark.parametrize(
    "rows, message",
    [
        ("0,0\n1000,0.0001\n2000,1.0\n", "relative permeability"),  # B < mu0 H: mu_r < 1
        ("0,0\n1000,1.0\n2000,1000\n", "check the units"),  # 1000 T
        ("0,0\n1000,1.0\n2000,nan\n", "not a finite number"),
        ("0,0\n1000,1.0\n2000,abc\n", "not a finite number"),
    ],
)
def test_implausible_steel_curves_are_refused(tmp_path, capsys, rows, message):
    (tmp_path / "steel.csv").write_text("H_A_per_m,B_T\n" + rows)
    path = _design(tmp_path, 'core = "AISI 1018"', 'core = "steel.csv"')
    assert main(["fem", "--geometry", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and "materials.core" in err


@pytest.mark.parametrize("tau, message", [("-5", "finite and >= 0"), ("nan", "finite and >= 0")])
def test_implausible_fluid_yield_stress_is_refused(tmp_path, tau, message):
    (tmp_path / "curves.csv").write_text(f"H_A_per_m,B_T,tau_y_Pa\n0,0,0\n1000,0.01,{tau}\n100000,0.5,30000\n")
    (tmp_path / "fluid.toml").write_text(
        'name = "MyFluid"\ncurves = "curves.csv"\nplastic_viscosity = 0.1\ndensity = 3000\n'
    )
    path = _design(tmp_path, 'fluid = "MRF-132DG"', 'fluid = "fluid.toml"')
    with pytest.raises(InputError, match=message):
        piston_materials(load_piston(path))


@pytest.fixture(scope="module")
def cached(tmp_path_factory):
    """A cache folder with the gap field of a coarse P1 model at two currents, and the fresh field."""
    folder = tmp_path_factory.mktemp("cache")
    geometry = load_piston(DEFAULT_GEOMETRY)
    fresh = gap_field(geometry, [0.5, 1.0], cache_dir=folder, order=1, mesh_scale=2.0)
    return geometry, folder, fresh


@pytest.mark.parametrize("corrupt", ["edit", "truncate", "garbage-sums", "empty"])
def test_a_corrupt_or_edited_cache_entry_is_recomputed(cached, corrupt):
    geometry, folder, fresh = cached
    poles = next(folder.glob("*.poles.csv"))
    if corrupt == "edit":  # tau_y x 10 edited into the table: must not be trusted
        table = pd.read_csv(poles)
        table["tau_y_Pa"] *= 10
        table.to_csv(poles, index=False)
    elif corrupt == "truncate":
        poles.write_text(poles.read_text()[:40])
    elif corrupt == "garbage-sums":
        next(folder.glob("*.sha256")).write_bytes(b"\x00\xff garbage")
    else:
        poles.write_text("")
    with pytest.warns(UserWarning, match="corrupt or was edited"):
        again = gap_field(geometry, [0.5, 1.0], cache_dir=folder, order=1, mesh_scale=2.0)
    np.testing.assert_allclose(again.tau_y_Pa, fresh.tau_y_Pa, rtol=1e-9)
    with warnings.catch_warnings():  # rewritten: trusted again without a warning
        warnings.simplefilter("error")
        gap_field(geometry, [0.5, 1.0], cache_dir=folder, order=1, mesh_scale=2.0)


def test_an_existing_file_as_output_folder_is_refused_before_any_work(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("keep me")
    assert main(["fem", "--geometry", str(DEFAULT_GEOMETRY), "--out", str(target)]) == 2
    assert main(["map", "--geometry", str(DEFAULT_GEOMETRY), "--out", str(tmp_path / "m"), "--cache", str(target)]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "--cache" in err and "existing file" in err
    assert target.read_text() == "keep me"


def test_sigterm_becomes_a_clean_interrupt(tmp_path):
    # SIGTERM during a run: one line, exit 130, no hidden temporary file left in --out
    import signal
    import subprocess
    import sys

    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mrdesign",
            "fem",
            "--sweep",
            "0:2:0.01",
            "--order",
            "1",
            "--geometry",
            str(DEFAULT_GEOMETRY),
            "--out",
            str(tmp_path),
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    lines = []  # up to the first solved current (after the mesh line): the command runs, its handlers are in place
    while len(lines) < 20 and not (lines and "I =" in lines[-1]):
        lines.append(proc.stderr.readline())
    assert "I =" in lines[-1], lines
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
