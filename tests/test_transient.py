"""Transient magnetics: eddy-current diffusion against the Bessel series, the σ → 0 limit, the energy
balance of a piston's step response, and rise times."""

import numpy as np
import pytest
import skfem
from scipy.optimize import brentq
from scipy.special import jn_zeros

from mrdesign.errors import InputError, NewtonDivergenceError
from mrdesign.magnetics.piston import PistonModel
from mrdesign.magnetics.solver import Solver
from mrdesign.magnetics.transient import Drive, TransientSolver, rise_time, step_response, time_grid
from mrdesign.materials import LinearMaterial


A_CYL, MU_R, SIGMA, R1, R2, OUTER = 0.01, 100.0, 5e6, 0.012, 0.014, 0.03
SHEET = 1000.0  # surface current of the winding per ampere [A/m]
TAU = 4e-7 * np.pi * MU_R * SIGMA * A_CYL**2


@pytest.fixture(scope="module")
def cylinder():
    """A long solid cylinder (radius a, mu_r, sigma) inside a long solenoid: natural boundaries at the z ends
    and outside the winding (H_t = 0) make the problem the infinite one. Returns (solver, turns, sigma, mean_b)
    with mean_b(A) the mean flux density over the cylinder's cross-section [T]."""
    a, r1, r2, outer = A_CYL, R1, R2, OUTER
    rn = np.unique(
        np.concatenate(
            [
                a * (1 - np.geomspace(1, 1e-3, 25)),
                np.linspace(0, a, 6),
                np.linspace(a, r1, 4),
                np.linspace(r1, r2, 4),
                np.linspace(r2, outer, 6),
            ]
        )
    )
    mesh = skfem.MeshTri.init_tensor(rn, np.linspace(0, 0.002, 3))
    r_mid = mesh.p[0, mesh.t].mean(axis=0)
    mesh = mesh.with_subdomains(
        {
            "cylinder": np.flatnonzero(r_mid < a),
            "gap": np.flatnonzero((r_mid > a) & (r_mid < r1)),
            "winding": np.flatnonzero((r_mid > r1) & (r_mid < r2)),
            "outside": np.flatnonzero(r_mid > r2),
        }
    )
    mesh = mesh.with_boundaries({"axis": lambda x: x[0] < 1e-12})
    air = LinearMaterial(1.0)
    solver = Solver(
        mesh,
        {"cylinder": LinearMaterial(MU_R), "gap": air, "winding": air, "outside": air},
        dirichlet=("axis",),
        order=2,
    )
    density = np.zeros(mesh.t.shape[1])
    density[mesh.subdomains["winding"]] = SHEET / (r2 - r1)
    sig = np.zeros(mesh.t.shape[1])
    sig[mesh.subdomains["cylinder"]] = SIGMA
    probe = solver.basis.probes(np.array([[a], [0.001]]))

    def mean_b(A):
        return 2 * np.pi * a * (probe @ A)[0] / (np.pi * a**2)

    return solver, density, sig, mean_b


def bessel_mean_b(t):
    """B/B_inf = 1 - sum 4/alpha_n^2 exp(-alpha_n^2 t/tau), alpha_n the zeros of J0 (Carslaw & Jaeger,
    Conduction of Heat in Solids, 2nd ed., §7.4)."""
    alpha = jn_zeros(0, 2000)[:, None]
    return 1 - np.sum(4 / alpha**2 * np.exp(-(alpha**2) * np.atleast_1d(t)[None, :] / TAU), axis=0)


def test_diffusion_into_a_conducting_cylinder_follows_the_bessel_series(cylinder):
    solver, density, sig, mean_b = cylinder
    t = time_grid(TAU, 200, 1e-5 * TAU)
    history = TransientSolver(solver, density, sig).run(Drive("current", current_A=1.0), t)
    b_inf = 4e-7 * np.pi * MU_R * SHEET
    b = np.array([mean_b(A) for A in history.potentials])
    exact = bessel_mean_b(t)
    assert np.max(np.abs(b / b_inf - exact)) < 5e-3  # measured 8e-4 (at the first step)
    # the ideal source's energy i dψ goes into eddy currents and the field: the balance closes to its
    # time discretisation (measured 1.3e-4; the trapezoid of P from P(0) = 0 left 2.8e-3 of the eddy energy out)
    balance = history.energy_balance()
    assert abs(balance["relative_residual"]) < 1e-3
    assert balance["supplied_J"] == pytest.approx(balance["eddy_J"] + balance["stored_J"] + balance["residual_J"])


def test_rise_times_of_the_cylinder_are_the_bessel_series_ones_to_settling(cylinder):
    # adaptive steps from a window of 0.2 tau (the field then at 61 % of its final value): the run goes on
    # until settled, and the rise times measured against the static end state are the series' ones
    solver, density, sig, mean_b = cylinder
    transient = TransientSolver(solver, density, sig)
    history = transient.run(Drive("current", current_A=1.0), duration_s=0.2 * TAU)
    stats = history.statistics
    assert stats.settled and stats.extended_from_s == pytest.approx(0.2 * TAU) and history.t_s[-1] > TAU
    b = np.array([mean_b(A) for A in history.potentials])
    b_end = mean_b(history.end_potential)
    assert b_end == pytest.approx(4e-7 * np.pi * MU_R * SHEET, rel=1e-3)  # the solenoid's field (measured 5e-4)
    assert abs(b[-1] / b_end - 1) <= 1e-3
    # measured -1.4e-3, -1.5e-3, -4.9e-3 (the fixed grid of the test above: -7e-4, -9e-4, mostly the mesh's;
    # the 99 % time moves with the 0.1 % to which the run settled)
    for fraction, tol in ((0.63, 3e-3), (0.9, 3e-3), (0.99, 1e-2)):
        exact = brentq(lambda x, f=fraction: bessel_mean_b(x)[0] - f, 1e-6 * TAU, 5 * TAU)
        assert rise_time(history.t_s, b, fraction, final=b_end) == pytest.approx(exact, rel=tol)
    assert abs(history.energy_balance()["relative_residual"]) < 1e-3
    # not extended: the window ends unsettled and says so
    short = transient.run(Drive("current", current_A=1.0), duration_s=0.2 * TAU, max_duration_s=0.2 * TAU)
    assert short.t_s[-1] == pytest.approx(0.2 * TAU) and short.statistics.settled is False
    assert short.statistics.extended_from_s is None
    reached = mean_b(short.potentials[-1]) / b_end
    assert reached == pytest.approx(bessel_mean_b(0.2 * TAU)[0], abs=2e-3)
    assert np.isnan(rise_time(short.t_s, [mean_b(A) for A in short.potentials], 0.9, final=b_end))


@pytest.fixture(scope="module")
def coarse_model(default_geometry):
    return PistonModel(default_geometry, order=1, mesh_scale=2.0)


def test_without_conductivity_the_field_is_the_magnetostatic_one_at_each_current(coarse_model, default_geometry):
    # sigma -> 0: the voltage step charges a nonlinear inductance; at every instant the field must be the
    # magnetostatic field of the instantaneous current
    R = default_geometry.coil_resistance
    response = step_response(
        coarse_model,
        Drive("voltage", voltage_V=1.5 * R, resistance_ohm=R),
        0.1,
        steps=80,
        conductivity={"core": 0.0, "housing": 0.0, "rod": 0.0, "flange": 0.0},
    )
    h = response.history
    assert h.eddy_loss_W.max() == 0.0
    for k in (10, 40, 80):
        static = coarse_model.solve(float(h.current_A[k]))
        assert response.pole_mean_B_T[k, 0] == pytest.approx(static.poles[0].mean_B_T, rel=1e-6)
    # the current rises monotonically towards V/R (BDF2 on 30 steps overshot by 0.8 %: the time grid
    # must resolve L/R) and the supplied energy is the ohmic loss plus the field's
    assert np.all(np.diff(h.current_A) > 0) and h.current_A[-1] < 1.5
    balance = h.energy_balance()
    assert balance["supplied_J"] == pytest.approx(balance["ohmic_J"] + balance["stored_J"], rel=0.01)


def test_eddy_currents_slow_a_forced_step_and_balance_the_energy(coarse_model, default_geometry):
    R = default_geometry.coil_resistance
    drive = Drive("regulator", current_A=1.0, supply_voltage_V=24.0, resistance_ohm=R)
    solid = step_response(coarse_model, drive, 0.06, steps=60)
    ideal = step_response(
        coarse_model, drive, 0.06, steps=60, conductivity={"core": 0.0, "housing": 0.0, "rod": 0.0, "flange": 0.0}
    )
    t_solid, t_ideal = solid.rise_times(), ideal.rise_times()
    # eddy currents in the solid steel delay the gap field behind the coil current (the regulator holds
    # the current; the flux diffuses in), and more than without them
    assert t_solid["pole1_mean_B_t90_s"] > t_solid["current_t90_s"]
    assert t_solid["pole1_mean_B_t90_s"] > 1.2 * t_ideal["pole1_mean_B_t90_s"]
    balance = solid.history.energy_balance()
    parts = balance["ohmic_J"] + balance["eddy_J"] + balance["stored_J"]
    assert balance["eddy_J"] > 0 and balance["supplied_J"] == pytest.approx(parts, rel=0.01)
    # the regulator never exceeds its supply
    assert np.all(np.abs(solid.history.voltage_V) <= 24.0 + 1e-9)


def test_rise_time_of_a_first_order_lag():
    t = np.linspace(0, 1, 20001)
    # the change is measured to the last sample (here 1 - e^-10 of the final value)
    assert rise_time(t, 1 - np.exp(-t / 0.1), 0.63) == pytest.approx(-0.1 * np.log(0.37), rel=1e-4)
    assert np.isnan(rise_time(t, np.zeros_like(t), 0.9))


def test_bad_transient_inputs():
    with pytest.raises(InputError, match="drive"):
        Drive("pulse")
    with pytest.raises(InputError, match="resistance_ohm"):
        Drive("voltage", voltage_V=1.0, resistance_ohm=0.0)
    with pytest.raises(InputError, match="duration"):
        time_grid(-1.0)


def test_fem_step_command_writes_histories_and_figures(tmp_path, capsys):
    from mrdesign.cli import main
    from conftest import DEFAULT_GEOMETRY

    assert (
        main(
            [
                "fem",
                "--geometry",
                str(DEFAULT_GEOMETRY),
                "--step",
                "1.0",
                "--order",
                "1",
                "--mesh-scale",
                "2",
                "--duration",
                "0.04",
                "--steps",
                "30",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "pole1_mean_B" in text and "L_over_R" in text
    import json

    import pandas as pd

    table = pd.read_csv(tmp_path / "step_response.csv")
    assert len(table) == 31 and table["current_A"].iloc[-1] == pytest.approx(1.0, rel=1e-9)
    summary = json.loads((tmp_path / "step_response.json").read_text())
    assert summary["drive"]["kind"] == "regulator" and summary["drive"]["supply_voltage_V"] == 12.0  # [driver]
    assert (tmp_path / "eddy_currents.png").stat().st_size > 10_000
    assert (
        main(
            [
                "fem",
                "--geometry",
                str(DEFAULT_GEOMETRY),
                "--step",
                "1.0",
                "--conductivity",
                "core=abc",
                "--out",
                str(tmp_path / "bad"),
            ]
        )
        == 2
    )
    assert "--conductivity" in capsys.readouterr().err and not (tmp_path / "bad").exists()


def test_command_filter_fit_recovers_a_first_order_lag():
    from mrdesign.damper.response import fit_command_filter

    t = np.linspace(0, 0.1, 201)
    eta, misfit = fit_command_filter(t, 50.0 + 800.0 * -np.expm1(-190.0 * t))  # Spencer et al. 1997: 190 1/s
    assert eta == pytest.approx(190.0, rel=1e-6) and misfit < 1e-8


def test_force_step_of_the_washer_damper_is_slower_than_its_current():
    # the washer design's coil reaches its current within ~1 ms (3.4 ohm, 12 V on 1 A), but the force
    # follows the flux, which eddy currents in the solid core delay
    from mrdesign.damper.design import DamperDesign
    from mrdesign.damper.response import force_step

    design = DamperDesign.from_toml("washer")
    step = force_step(design, PistonModel(design.piston, order=1, mesh_scale=2.0), steps=40)
    rt = step.rise_times_s
    assert rt["force_t90_s"] > 3 * rt["current_t90_s"]
    # rises monotonically up to the time-discretisation error of BDF2 on 40 steps (measured 3e-5)
    assert step.force_N[-1] > 0 and np.all(np.diff(step.force_N) >= -1e-4 * step.force_N[-1])
    # the fitted filter reproduces the 63 % time it is fitted to within the S-shape's misfit
    assert rt["filter_t63_s"] == pytest.approx(rt["force_t63_s"], rel=0.3) and step.eta_residual < 0.1


def test_a_steel_from_a_file_needs_its_conductivity(tmp_path, default_geometry):
    from conftest import DEFAULT_GEOMETRY
    from mrdesign.magnetics.geometry import load_piston
    from mrdesign.magnetics.transient import element_conductivity
    from mrdesign.materials.library import DATA

    (tmp_path / "steel.csv").write_text((DATA / "steel_1018.csv").read_text())
    text = DEFAULT_GEOMETRY.read_text().replace('core = "AISI 1018"', 'core = "steel.csv"')
    (tmp_path / "a.toml").write_text(text)
    model = PistonModel(load_piston(tmp_path / "a.toml"), order=1, mesh_scale=3.0)
    with pytest.raises(InputError, match=r"\[conductivity\] core") as err:
        element_conductivity(model)
    assert err.value.field == "conductivity.core"
    (tmp_path / "b.toml").write_text(text + "\n[conductivity]\ncore = 5.0e6\n")
    model = PistonModel(load_piston(tmp_path / "b.toml"), order=1, mesh_scale=3.0)
    sigma = element_conductivity(model)
    assert set(np.unique(sigma[model.solver.basis.mesh.subdomains["core"]])) == {5.0e6}
    (tmp_path / "c.toml").write_text(text + "\n[conductivity]\ncore = -1\n")
    with pytest.raises(InputError, match="conductivity.core"):
        load_piston(tmp_path / "c.toml")


@pytest.mark.parametrize(
    "variant, current",
    [("default", 1.0), ("bridge", 0.25), ("bridge", 2.0)],
)
def test_an_ideal_current_step_converges_and_settles_to_the_static_field(default_geometry, variant, current):
    # Plain Newton oscillated on these steps and gave up at the second one (residuals 1e2 ... 1e4): an ideal
    # step puts the whole current into the coil at once, and the first tangents of saturating steel overshoot.
    geometry = default_geometry
    if variant == "bridge":
        geometry = geometry.replace(gap=0.001, bridge_thickness=0.0005, name="rd1005-like_bridge-0.5mm")
    model = PistonModel(geometry, order=2, mesh_scale=3.0)
    drive = Drive("current", current_A=current)
    fixed = step_response(model, drive, 0.1, steps=10)  # the grid on which it failed
    assert fixed.history.statistics.settled is not None
    response = step_response(model, drive, 0.05)
    summary = response.summary()
    assert summary["settled"] and summary["window_s"] >= 0.05
    # settled: the last field is the magnetostatic one of the same current, from the magnetostatic solver
    static = model.solve(current, error_estimate=False)
    for k, pole in enumerate(static.poles):
        assert response.pole_mean_B_T[-1, k] == pytest.approx(pole.mean_B_T, rel=2e-3)
        assert response.end_pole_mean_B_T[k] == pytest.approx(pole.mean_B_T, rel=1e-6)
    assert response.end_flux_linkage_Wb == pytest.approx(static.flux_linkage_Wb, rel=1e-6)
    balance = summary["energy_balance_J"]
    assert balance["eddy_J"] > 0 and abs(balance["relative_residual"]) < 1e-3


def test_steps_whose_newton_fails_are_retried_shorter_and_reported(coarse_model):
    transient = TransientSolver(coarse_model.solver, coarse_model.turns_density, element_conductivity_of(coarse_model))
    drive = Drive("current", current_A=1.0)
    reference = transient.run(drive, duration_s=0.005, max_duration_s=0.005, time_tolerance=1e-3)
    # two Newton steps allowed: the long steps fail, and are quartered until they converge
    tight = transient.run(drive, duration_s=0.005, max_duration_s=0.005, time_tolerance=1e-3, max_iter=2)
    assert tight.statistics.rejected_newton > 0 and reference.statistics.rejected_newton == 0
    assert tight.flux_linkage_Wb[-1] == pytest.approx(reference.flux_linkage_Wb[-1], rel=2e-3)
    # none allowed: the step shrinks to nothing and the run fails with its residual history
    with pytest.raises(NewtonDivergenceError, match="fell below") as err:
        transient.run(drive, duration_s=0.005, max_iter=0)
    assert len(err.value.history) >= 1 and err.value.history[0] > 1e-6
    # on a given grid, a step that does not converge fails at once
    with pytest.raises(NewtonDivergenceError, match="did not converge in 1 Newton steps"):
        transient.run(drive, time_grid(0.005, 10), max_iter=1)


def element_conductivity_of(model):
    from mrdesign.magnetics.transient import element_conductivity

    return element_conductivity(model)
