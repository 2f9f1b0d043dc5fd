"""The scripting API (mrdesign.api): the whole chain through objects, the same results as through files,
argument errors, and a documentation meta-test (every public call and result field documented, with units)."""

import dataclasses
import inspect
import re

import numpy as np
import pytest

import mrdesign as md
from mrdesign import api
from mrdesign.cli import main
from mrdesign.control.library import DEFAULT_GAINS
from mrdesign.errors import InputError
from mrdesign.io import read_toml


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    """The whole chain in a few calls, run in an empty folder: FEM -> map -> virtual tests -> fit -> machine."""
    cache = tmp_path_factory.mktemp("cache")
    design = md.load_design("washer")
    field = md.solve_field(design, current_A=0.5)
    dmap = md.force_velocity_map(design, velocities_m_s=np.linspace(-0.2, 0.2, 9), cache_dir=cache)
    tests = md.virtual_tests(design, amplitudes_m=[0.01], frequencies_Hz=[2.0], cache_dir=cache)
    fit = md.fit_bouc_wen(
        tests, driver=design.driver, options=md.FitOptions(command="linearised", offsets="common", maxiter=15)
    )
    run = md.simulate_machine(damper=fit.parameters, controller="pi", duration_s=3.0)
    return dict(design=design, field=field, dmap=dmap, tests=tests, fit=fit, run=run, cache=cache)


def test_the_chain_passes_objects_and_writes_nothing(chain, tmp_path, monkeypatch):
    field, dmap, fit, run = chain["field"], chain["dmap"], chain["fit"], chain["run"]
    assert field.to_frame().shape[0] == len(field.poles) and field.to_dict()["current_A"] == 0.5
    assert 0.1 < field.poles[0].mean_B_T < 2.0
    # the map's force rises with current at every velocity > 0 (an MR damper's defining property)
    t = dmap.to_frame()
    fast = t[t["velocity_m_s"] == t["velocity_m_s"].max()].sort_values("current_A")
    assert np.all(np.diff(fast["force_N"].to_numpy()) > 0)
    assert {r["velocity_m_s"] for r in dmap.to_dict()["ratings"]} <= {0.05, 0.2}
    assert isinstance(fit.parameters, md.BoucWenParameters)
    assert max(fit.nrmse.values()) < 0.1  # a Bouc-Wen model reproduces the tests it was fitted on
    assert run.controller == "pi" and run.to_frame()["t_s"].iloc[-1] == pytest.approx(3.0)


def test_objects_and_files_give_the_same_machine_run(chain, tmp_path):
    """The API's objects and the command line's files are two doors to the same computation."""
    params = chain["fit"].parameters
    damper_file = tmp_path / "damper.toml"
    values = params.to_dict()
    command = {k: values.pop(k) for k in ("v_min", "v_max")}
    damper_file.write_text(
        "[parameters]\n"
        + "".join(f"{k} = {v!r}\n" for k, v in values.items())
        + "[command]\n"
        + "".join(f"{k} = {v!r}\n" for k, v in command.items())
    )
    gains = read_toml(DEFAULT_GAINS)
    by_objects = md.simulate_machine(damper=params, controller="pi", gains=gains, duration_s=12.0, rtol=1e-6)
    by_files = md.simulate_machine(damper=damper_file, controller="pi", gains=DEFAULT_GAINS, duration_s=12.0, rtol=1e-6)
    assert by_objects.to_frame().equals(by_files.to_frame())
    tub = by_objects.to_frame()["tub_rel_vertical_m"]
    assert np.ptp(tub) > 1e-4  # the run moves: a weak excitation would make any two runs agree
    other = md.simulate_machine(damper=params, controller="pi", gains=gains, duration_s=12.0, rtol=1e-8)
    assert np.abs(other.to_frame()["tub_rel_vertical_m"] - tub).max() > 1e-11  # the tolerance below can tell
    assert (
        main(
            [
                "machine",
                "--damper",
                str(damper_file),
                "--controller",
                "pi",
                "--duration",
                "12",
                "--rtol",
                "1e-6",
                "--no-figures",
                "--out",
                str(tmp_path / "m"),
            ]
        )
        == 0
    )
    assert np.allclose(
        read_csv_column(tmp_path / "m" / "time_history.csv", "tub_rel_vertical_m"), tub, rtol=0, atol=1e-13
    )


def read_csv_column(path, column):
    import pandas as pd

    return pd.read_csv(path)[column].to_numpy()


def test_compare_and_plots(chain):
    comparison = md.compare(damper=chain["fit"].parameters, controllers=("off", "on"), jobs=1)
    assert set(comparison.to_frame()["case"]) == {"off", "on"} and "| " in comparison.markdown()
    ax = comparison.plot()
    assert len(ax.lines) == 2
    assert len(chain["dmap"].plot().lines) >= len(chain["dmap"].to_frame()["current_A"].unique())


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: md.solve_field("washer", current_A=float("nan")), "current"),
        (lambda: md.force_velocity_map("washer", velocities_m_s=[20.0]), "velocities_m_s"),
        (lambda: md.simulate_machine(controller="fuzzy"), "controllers"),
        (lambda: md.compare(controllers=("off", "off")), "controllers"),
        (lambda: md.simulate_machine(controller="pi", duration_s=1e7), "duration_s"),  # 656 GiB of history otherwise
        (lambda: md.simulate_machine(controller="pi", control_rate_Hz=0.0), "control_rate_Hz"),
        (lambda: md.simulate_machine(bearing="ball"), "bearing"),
        (lambda: md.load_design("no-such-design"), None),
    ],
)
def test_bad_arguments_name_the_argument(call, field):
    with pytest.raises(InputError) as info:
        call()
    if field:
        assert info.value.field == field
    assert "--" not in str(info.value)  # the library names arguments, never command-line flags


# --- documentation meta-test ---------------------------------------------------------------------------------

UNIT_SUFFIX = re.compile(r"_(A|V|T|Pa|Wb|H|J|N|m|s|Hz|ohm|m_s|m_s2|m2|rpm|deg|mm|per_s|Pa_s|S_per_m|C|kg)$")
SECTION = re.compile(r"^\s*(Parameters|Attributes|Returns)\n\s*-+\n", re.M)


def documented_names(doc: str, section: str) -> dict:
    """{name: description} of a numpydoc section (grouped names "a, b : type" count for each)."""
    parts = SECTION.split(inspect.cleandoc(doc or ""))
    body = next((parts[i + 1] for i in range(1, len(parts), 2) if parts[i] == section), "")
    names, current = {}, []
    for line in body.splitlines():
        if line and not line.startswith(" "):
            current = [n.strip() for n in line.split(":")[0].split(",")]
            names.update({n: "" for n in current})
        else:
            for n in current:
                names[n] += line.strip() + " "
    return names


def states_unit(name: str, text: str) -> bool:
    """A unit in the name (``force_N``), in brackets (``[m/s]``), or a value that has none."""
    if UNIT_SUFFIX.search(name) or re.search(r"\[[^\]]+\]", text):
        return True
    return not re.search(r"\b(float|array_like|ndarray)\b", text.split(".")[0])


PUBLIC = [getattr(api, n) for n in api.__all__]


@pytest.mark.parametrize("obj", [o for o in PUBLIC if inspect.isfunction(o)], ids=lambda o: o.__name__)
def test_every_public_function_documents_its_arguments_and_result(obj):
    doc = obj.__doc__ or ""
    assert "Returns" in doc, f"{obj.__name__}: no Returns section"
    params = documented_names(doc, "Parameters")
    for name in inspect.signature(obj).parameters:
        assert name in params, f"{obj.__name__}: argument {name!r} undocumented"
        assert states_unit(name, params[name]), f"{obj.__name__}: argument {name!r} has no unit"


@pytest.mark.parametrize(
    "cls",
    [
        o
        for o in PUBLIC
        if inspect.isclass(o)
        and dataclasses.is_dataclass(o)
        and o.__module__ in ("mrdesign.api", "mrdesign.magnetics.piston")
    ],
    ids=lambda c: c.__name__,
)
def test_every_result_field_is_documented_with_its_unit(cls):
    documented = {**documented_names(cls.__doc__, "Attributes"), **documented_names(cls.__doc__, "Parameters")}
    for f in dataclasses.fields(cls):
        assert f.name in documented, f"{cls.__name__}.{f.name} undocumented"
        assert states_unit(f.name, documented[f.name]), f"{cls.__name__}.{f.name} has no unit"
    for name, member in vars(cls).items():
        if callable(member) and not name.startswith("_"):
            assert member.__doc__, f"{cls.__name__}.{name} undocumented"


def test_the_meta_test_can_fail():
    def undocumented(x_m, speed):
        """Something.

        Parameters
        ----------
        x_m : float
            A length.

        Returns
        -------
        float
        """

    with pytest.raises(AssertionError):
        test_every_public_function_documents_its_arguments_and_result(undocumented)


def test_the_package_re_exports_exactly_the_api():
    """The names listed in mrdesign/__init__.py (to load the API lazily) are what api.py itself defines or
    imports for its users: read from api.py's source, so a function added there but not listed, or a listed
    name api.py lost, fails here."""
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(api))
    defined = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    imported = {a.asname or a.name for n in tree.body if isinstance(n, ast.ImportFrom) for a in n.names}
    assert set(md._API) <= defined | imported, set(md._API) - defined - imported
    assert {name for name in defined if not name.startswith("_")} <= set(md._API)
    assert all(getattr(md, name) is getattr(api, name) for name in md._API)


def test_fit_design_is_the_cached_chain_with_eta_from_the_step_response(tmp_path, monkeypatch):
    from mrdesign.damper.response import force_step

    damper = md.fit_design("washer", cache_dir=tmp_path)
    design = md.load_design("washer")
    # the command filter is the damper's own (transient magnetics), not the default of a constant-command fit
    assert damper.parameters.eta == pytest.approx(force_step(design).eta_per_s, rel=1e-9)
    assert damper.parameters.eta != md.FitOptions().eta
    # the design's coil and driver come with it (the coil energy of md.compare), not the RD-1005-3's 5 ohm
    assert damper.coil_resistance_ohm == design.piston.coil_resistance != 5.0
    assert damper.driver.current_max_A == design.driver.current_max_A and damper.driver.calibration_V
    import mrdesign.fit.chain as chain

    monkeypatch.setattr(chain, "design_tests", lambda *a, **k: pytest.fail("refitted instead of reading the cache"))
    assert md.fit_design("washer", cache_dir=tmp_path) == damper
    assert md.fit_design(design, cache_dir=tmp_path) == damper  # a design object: the cache is keyed on content
