"""The physical damper: ratings, energy, symmetry, compressibility, electrics, caching and bad input."""

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
from conftest import DEFAULT_GEOMETRY, ROOT

from mrdesign.cli import main
from mrdesign import gapfield
from mrdesign.damper.design import ATMOSPHERE_PA, DamperDesign
from mrdesign.damper.electrics import Coil, CurrentDriver, awg_diameter, copper_resistivity
from mrdesign.gapfield import GapField
from mrdesign.damper.hydraulics import MRDamper
from mrdesign.damper.maps import force_velocity_map
from mrdesign.damper.virtual_tests import SineTest, loop_energy, run_sine_test, virtual_test_table
from mrdesign.errors import InputError

# LORD RD-1005-3 nominal ratings (product bulletin values, as in ../shared/data/rd1005-3.toml).
RD1005_PP_1A_5CM_S_MIN = 2224.0  # N peak-to-peak at 5 cm/s, 1 A
RD1005_PP_0A_20CM_S_MAX = 667.0  # N peak-to-peak at 20 cm/s, 0 A
RD1005_RESISTANCE = 5.0  # ohm at ambient temperature


@pytest.fixture(scope="module")
def rd1005(tmp_path_factory):
    design = DamperDesign.from_toml(DEFAULT_GEOMETRY)
    return design, MRDamper.from_design(design, [0.0, 0.5, 1.0, 2.0], cache_dir=tmp_path_factory.mktemp("cache"))


def with_hydraulics(damper, **changes):
    """The same damper and gap field with other hydraulics."""
    design = dataclasses.replace(damper.design, hydraulics=dataclasses.replace(damper.hydraulics, **changes))
    return MRDamper(design, damper.fluid, damper.field)


def test_rd1005_like_meets_the_datasheet_ratings(rd1005):
    design, damper = rd1005
    on = damper.steady_force(0.0, np.array([-0.05, 0.05]), 1.0)
    off = damper.steady_force(0.0, np.array([-0.20, 0.20]), 0.0)
    assert np.ptp(on.force_N) > RD1005_PP_1A_5CM_S_MIN and not on.cavitating.any()
    assert np.ptp(off.force_N) < RD1005_PP_0A_20CM_S_MAX
    assert design.piston.coil_resistance == pytest.approx(RD1005_RESISTANCE, rel=0.15)


def test_force_is_odd_in_velocity_without_preload(rd1005):
    """Equal poles: the gap and friction forces are odd in v; the accumulator only adds its constant force
    (a gauge pressure of zero would cavitate the rebound chamber, so the preload stays and is removed)."""
    design, damper = rd1005
    v = np.linspace(0.01, 0.3, 12)
    f = damper.field
    tau = f.yield_stress(1.0)
    equal = np.array([[0.0, 0.0, 0.0], [tau[:2].mean(), tau[:2].mean(), 0.0]])
    symmetric = MRDamper(
        design, damper.fluid, GapField(np.array([0.0, 1.0]), f.segment_lengths_m, equal, "poles", f.poles)
    )
    table = force_velocity_map(symmetric, [0.0, 1.0], np.r_[-v[::-1], v])
    for _, rows in table.groupby("current_A"):
        rows = rows.sort_values("velocity_m_s")
        f = (rows["force_N"] - rows["gas_force_N"]).to_numpy()
        assert np.allclose(f, -f[::-1], rtol=1e-12, atol=1e-9)
        assert np.allclose(
            rows["gas_force_N"], -damper.rod_area_m2 * (design.hydraulics.gas_pressure_Pa - ATMOSPHERE_PA)
        )


def test_energy_per_cycle_equals_loop_area(rd1005):
    """∮F dx against the dissipation computed inside the model, ∫(Q Δp + F_f ẋ) dt: the gas and the fluid's
    compression store and return energy over a periodic cycle. Exact for the incompressible fluid; with
    compressibility the linear bulk law p = β ΔV/V conserves energy only to first order, so the two differ
    by O(p/β) (2.5 MPa / 1 GPa here)."""
    design, damper = rd1005
    incompressible = with_hydraulics(damper, bulk_modulus_Pa=np.inf)
    for model, current in ((incompressible, 0.0), (incompressible, 1.0), (damper, 0.0), (damper, 1.0)):
        df = run_sine_test(model, SineTest(0.015, 2.5, current, samples_per_cycle=4000))
        area = loop_energy(df.x_m, df.F_N)
        dissipated = np.trapezoid(df.flow_m3_s * (df.p1_Pa - df.p2_Pa) + df.friction_N * df.xdot_m_s, df.t_s)
        tolerance = 1e-4 if model is incompressible else 2 * df.p1_Pa.max() / design.hydraulics.bulk_modulus_Pa
        assert area > 0
        assert area == pytest.approx(dissipated, rel=tolerance)


def test_compressibility_delays_the_force_reversal(rd1005):
    """At the start of extension (x = -X, v = 0) the compliant rebound chamber must first be compressed
    by δx = ΔF/k, k = β A_a²/V1, before the force changes sign: F crosses zero at v_c = ω√(X² − (X − δx)²).
    A quasi-steady (incompressible) damper reverses at v = 0."""
    design, damper = rd1005
    X, f = 0.015, 2.5
    omega = 2 * np.pi * f

    def reversal_velocity(beta):
        d = with_hydraulics(damper, bulk_modulus_Pa=beta)
        df = run_sine_test(d, SineTest(X, f, 1.0, samples_per_cycle=20000))
        after = df[(df.t_s >= 0.75 / f) & (df.t_s < 0.85 / f)]  # from x = -X into extension
        k = np.argmax(after.F_N.to_numpy() > 0)
        return after.xdot_m_s.iloc[k], after.F_N.iloc[0], d

    v_stiff, _, _ = reversal_velocity(np.inf)
    beta = 2e8
    v_soft, f_turn, soft = reversal_velocity(beta)
    k = beta * soft.annulus_area_m2**2 / soft.rebound_volume(-X)
    gas = -soft.rod_area_m2 * (design.hydraulics.gas_pressure_Pa - ATMOSPHERE_PA)
    dx = (gas - f_turn) / k  # the gap force to undo before F = 0 (friction flips at once)
    assert v_stiff < 0.2 * omega * np.sqrt(2 * X * dx)
    assert v_soft == pytest.approx(omega * np.sqrt(X**2 - (X - dx) ** 2), rel=0.15)


def test_cavitation_caps_the_compression_force(rd1005):
    _, damper = rd1005
    weak = with_hydraulics(damper, gas_pressure_Pa=0.5e6, gas_volume_m3=3e-5)
    f = weak.steady_force(0.0, np.array([-0.05, -0.2]), 2.0)
    assert f.cavitating.all()
    # p1 at the vapour pressure (0): the gap force is -A_a p2, whatever the velocity
    assert np.allclose(f.gap_force_N, -weak.annulus_area_m2 * 0.5e6)


def test_flow_law_inverts_the_pressure_drop(rd1005):
    _, damper = rd1005
    q = np.geomspace(1e-7, 1e-4, 15)
    flow = damper.flow_law(1.0, 2e-4)
    assert np.allclose(flow(damper.pressure_drop(q, 1.0)), q, rtol=1e-4)
    assert flow(0.99 * damper.yield_pressure_drop(1.0)) == 0.0
    for model in ("approximate", "herschel-bulkley"):
        other = with_hydraulics(damper, flow_model=model)
        flow = other.flow_law(1.0, 2e-4)
        assert np.allclose(flow(other.pressure_drop(q, 1.0)), q, rtol=1e-4)
        assert flow(0.99 * other.pressure_drop(1e-12, 1.0)) == 0.0


def test_flow_models_agree_where_they_should(rd1005):
    _, damper = rd1005
    q = np.array([1e-6, 1e-5, 5e-5])

    def drop(**kw):
        return with_hydraulics(damper, **kw).pressure_drop(q, 1.0)

    exact = drop()
    assert np.allclose(drop(flow_model="herschel-bulkley", flow_index=1.0), exact, rtol=1e-9)
    assert np.allclose(drop(flow_model="approximate"), exact, rtol=0.05)


def test_coil_electrics():
    assert awg_diameter(28) == pytest.approx(0.321e-3, rel=2e-3)  # ASTM B258 table: 0.3211 mm
    assert awg_diameter(30) == pytest.approx(0.255e-3, rel=2e-3)  # 0.2546 mm
    # copper from 20 to 71 °C (RD-1005-3 maximum): +20 %
    assert copper_resistivity(71.0) / copper_resistivity(20.0) == pytest.approx(1.2004, rel=1e-4)
    coil = Coil(5.0, 0.15)
    assert coil.time_constant_s == pytest.approx(0.03)
    assert coil.at_temperature(71.0).resistance_ohm == pytest.approx(6.002, rel=1e-3)
    driver = CurrentDriver(current_max_A=2.0)
    assert driver.current(2.25) == pytest.approx(2.0) and driver.voltage(1.0) == pytest.approx(1.125)
    # forcing 12 V into 5 ohm, 0.15 H: t90 = -τ ln(1 - 0.9 * 1 A * 5 / 12)
    assert driver.rise_time(coil, 1.0) == pytest.approx(-0.03 * np.log(1 - 4.5 / 12))
    with pytest.raises(InputError, match="command voltage must lie in 0…2.25 V"):
        driver.current(2.5)
    with pytest.raises(InputError, match="coil current"):
        driver.voltage(-0.1)
    with pytest.raises(InputError, match="supply"):
        driver.rise_time(coil, 3.0)
    # the step response reaches 90 % at the rise time and then holds the target
    t90 = driver.rise_time(coil, 1.0)
    assert driver.step_response(coil, 1.0, t90) == pytest.approx(0.9)
    assert driver.step_response(coil, 1.0, 1.0) == 1.0
    # R of a piston from its wire: rho l / a
    design = DamperDesign.from_toml(DEFAULT_GEOMETRY)
    g = design.piston
    hot = Coil.of_piston(g, 0.15, temperature_C=71.0)
    assert hot.resistance_ohm == pytest.approx(
        1.2004 * g.wire_resistivity * g.wire_length / (np.pi / 4 * g.wire_diameter**2), rel=1e-4
    )


def test_field_table_is_cached_per_geometry_and_material(tmp_path, monkeypatch, rd1005):
    design = rd1005[0]
    first = gapfield.gap_field(design.piston, [0.0, 1.0], cache_dir=tmp_path)

    class NoFEM:
        def __init__(self, *a, **k):
            raise AssertionError("the FEM ran although the table was cached")

    monkeypatch.setattr(gapfield, "PistonModel", NoFEM)
    again = gapfield.gap_field(design.piston, [1.0, 0.0], cache_dir=tmp_path, yield_model="profile")
    pd.testing.assert_frame_equal(first.poles, again.poles)
    assert np.array_equal(first.tau_y_Pa, gapfield.gap_field(design.piston, [0, 1], cache_dir=tmp_path).tau_y_Pa)
    assert again.segment_lengths_m.sum() == pytest.approx(design.piston.piston_length, rel=1e-12)
    other = dataclasses.replace(design.piston, materials={**design.piston.materials, "core": "AISI 1010"})
    assert gapfield.field_key(other) != gapfield.field_key(design.piston)
    with pytest.raises(AssertionError, match="FEM ran"):
        gapfield.gap_field(other, [1.0], cache_dir=tmp_path)


def test_virtual_test_table_format(tmp_path):
    table = virtual_test_table(DEFAULT_GEOMETRY, [0.0, 1.0], [0.01], [2.0], cache_dir=tmp_path, samples_per_cycle=100)
    assert list(table.columns) == ["test", "t_s", "x_m", "xdot_m_s", "F_N", "I_A", "V_V", "amplitude_m", "frequency_Hz"]
    assert table["test"].nunique() == 2 and np.all(np.isfinite(table["F_N"]))
    assert np.allclose(table.loc[table.I_A == 1.0, "V_V"], 1.125)
    with pytest.raises(InputError, match="currents"):
        virtual_test_table(DEFAULT_GEOMETRY, [2.5], [0.01], [2.0], cache_dir=tmp_path)


def test_bad_inputs(tmp_path, rd1005):
    _, damper = rd1005
    with pytest.raises(InputError, match="velocities"):
        force_velocity_map(damper, [1.0], [0.1, np.nan])
    with pytest.raises(InputError, match="half the stroke"):
        damper.steady_force(0.03, 0.1, 1.0)
    with pytest.raises(InputError, match="solved range"):
        damper.steady_force(0.0, 0.1, 2.5)
    text = DEFAULT_GEOMETRY.read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("height = 0.0007", "height = 0.0300"))
    with pytest.raises(InputError, match="gap.height"):
        DamperDesign.from_toml(bad)
    bad.write_text(text.replace("friction_N = 15.0", "friction_N = -1.0"))
    with pytest.raises(InputError, match="friction_N"):
        DamperDesign.from_toml(bad)
    bad.write_text(text + "\n[driver.extra]\n")
    with pytest.raises(InputError, match="driver.extra"):
        DamperDesign.from_toml(bad)


def test_map_command(tmp_path, capsys):
    out = tmp_path / "map"
    args = [
        "map",
        "--currents",
        "0,1",
        "--velocities=-0.1:0.1:0.05",
        "--test-currents",
        "1",
        "--out",
        str(out),
        "--cache",
        str(tmp_path / "cache"),
        "--no-response-time",  # the response rating is checked on the washer below (one transient, not two)
    ]
    assert main(args) == 0
    assert "peak-to-peak force at 5 cm/s, 1 A" in capsys.readouterr().out
    table = pd.read_csv(out / "force_velocity.csv")
    assert len(table) == 2 * 5 and {"current_A", "velocity_m_s", "force_N", "cavitating"} <= set(table.columns)
    for name in ("dynamic_range.csv", "virtual_tests.csv", "force_velocity.png", "virtual_tests.png", "map.json"):
        assert (out / name).exists()
    before = (out / "force_velocity.csv").read_bytes()
    assert main(args[:2] + ["0,3"] + args[3:]) == 2  # beyond the driver's 2 A
    assert "--currents" in capsys.readouterr().err
    assert main(args[:3] + ["--velocities=0,nan"] + args[4:]) == 2  # NaN velocity
    assert "--velocities" in capsys.readouterr().err
    assert (out / "force_velocity.csv").read_bytes() == before  # nothing written on bad input
    washer = ROOT / "geometry" / "washer.toml"
    assert (
        main(
            [
                "map",
                "--geometry",
                str(washer),
                "--currents",
                "0,1",
                "--velocities=-0.1,0.1",
                "--test-currents",
                "1",
                "--out",
                str(tmp_path / "w"),
                "--cache",
                str(tmp_path / "cache"),
            ]
        )
        == 0
    )
    assert not (out / "force_step.csv").exists()
    step = pd.read_csv(tmp_path / "w" / "force_step.csv")  # the force rises after the full-current command
    rating = json.loads((tmp_path / "w" / "map.json").read_text())["response_time"]
    assert step["force_N"].iloc[-1] == pytest.approx(rating["final_force_N"]) and rating["eta_per_s"] > 0


def test_profile_yield_model_adds_the_fringing_field(rd1005, tmp_path):
    """τy(z) along the gap: over the pole faces it reproduces the per-pole model (mean of τy(|B|) against τy
    of the mean |B|, within 3 %); the fringing field beyond the pole edges adds to the yield drop."""
    design, damper = rd1005
    profile = MRDamper.from_design(
        dataclasses.replace(design, hydraulics=dataclasses.replace(design.hydraulics, yield_model="profile")),
        [0.0, 1.0],
        cache_dir=tmp_path,
    )
    f = profile.field
    z = (np.cumsum(f.segment_lengths_m) - f.segment_lengths_m / 2) + design.piston.z_levels()[0]
    tau = f.yield_stress(1.0)
    for (za, zb), tau_pole in zip(design.piston.pole_spans(), damper.field.yield_stress(1.0)[:2]):
        over = (z > za) & (z < zb)
        assert tau[over] @ f.segment_lengths_m[over] == pytest.approx(tau_pole * (zb - za), rel=0.03)
    gain = profile.yield_pressure_drop(1.0) / damper.yield_pressure_drop(1.0) - 1
    assert 0.05 < gain < 0.4
    assert np.all(f.yield_stress(0.0) == 0.0)


def test_calibrated_driver_round_trips_and_linearises():
    from mrdesign.damper.electrics import linearising_driver

    # forces 0, 600, 900, 1000 N at 0, 0.5, 1, 2 A: equal force steps get equal voltage steps
    driver = linearising_driver([0.0, 0.5, 1.0, 2.0], [0.0, 600.0, 900.0, 1000.0], CurrentDriver())
    assert driver.calibration_V == pytest.approx((0.0, 1.35, 2.025, 2.25))
    i = np.linspace(0.0, 2.0, 17)
    assert np.allclose(driver.current(driver.voltage(i)), i, atol=1e-12)
    assert driver.current(1.35) == pytest.approx(0.5)
    with pytest.raises(InputError, match="grows"):
        linearising_driver([0.0, 1.0, 2.0], [0.0, 900.0, 800.0], CurrentDriver())
    with pytest.raises(InputError, match="calibration"):
        CurrentDriver(calibration_V=(0.0, 1.0, 2.0), calibration_A=(0.0, 1.5, 2.0))  # ends at 2 V, not 2.25 V


def test_a_test_grid_too_large_is_refused_before_the_fem(tmp_path, capsys, monkeypatch):
    import mrdesign.gapfield as gapfield_module

    def no_fem(*args, **kwargs):
        raise AssertionError("the FEM ran before the options were checked")

    monkeypatch.setattr(gapfield_module, "PistonModel", no_fem)
    argv = ["map", "--amplitudes", "0.001:0.02:0.0001", "--frequencies", "0.5:50:0.01", "--out", str(tmp_path / "m")]
    assert main(argv) == 2  # 5 x 191 x 4951 = 4.7 million tests
    err = capsys.readouterr().err
    assert "--frequencies" in err and "4728205 tests" in err
