"""B-H curves, reluctivity, MR-fluid yield stress: interpolation properties and published values."""

import os
from pathlib import Path

import numpy as np
import pytest

from mrdesign.errors import InputError
from mrdesign.materials import MU0, BHCurve, material

STEELS = ["AISI 1018", "AISI 1010"]


@pytest.mark.parametrize("name", STEELS + ["MRF-132DG"])
def test_curve_passes_through_its_points_and_is_strictly_monotone(name):
    curve = material(name)
    curve = getattr(curve, "magnetic", curve)
    np.testing.assert_allclose(curve.h_of_b(curve.b), curve.h, rtol=1e-12, atol=1e-9)
    b = np.linspace(0, 1.5 * curve.b_max, 20001)
    assert np.all(curve.dh_db(b) > 0)
    assert np.all(np.diff(curve.h_of_b(b)) > 0)
    # beyond the last point the slope is 1/mu0 (vacuum), the extension the FEMM library also assumes
    assert curve.dh_db(1.2 * curve.b_max) == pytest.approx(1 / MU0, rel=1e-12)
    np.testing.assert_allclose(curve.b_of_h(curve.h_of_b(b)), b, atol=1e-10)


@pytest.mark.parametrize("name", STEELS)
def test_reluctivity_derivative_is_consistent(name):
    curve = material(name)
    b2 = np.array([1e-4, 0.01, 0.25, 1.0, 1.96, 2.89, 4.0, 6.25, 9.0])
    eps = 1e-7 * np.maximum(b2, 1e-2)
    fd = (curve.nu(b2 + eps) - curve.nu(b2 - eps)) / (2 * eps)
    np.testing.assert_allclose(curve.dnu_db2(b2), fd, rtol=1e-5)
    # the Newton tangent dH/dB = nu + 2 b^2 nu' equals the slope of the curve
    np.testing.assert_allclose(curve.nu(b2) + 2 * b2 * curve.dnu_db2(b2), curve.dh_db(np.sqrt(b2)), rtol=1e-10)
    # the tangent's pair (one curve pass) gives nu() to the last bit, at b = 0 and below 1e-9 T too
    both = np.concatenate([[0.0, 1e-20], b2])
    nu, dnu = curve.nu_dnu_db2(both)
    np.testing.assert_array_equal(nu, curve.nu(both))
    np.testing.assert_array_equal(dnu[2:], curve.dnu_db2(b2))


@pytest.mark.parametrize("name", STEELS)
def test_energy_density_is_the_integral_of_h(name):
    curve = material(name)
    b = np.linspace(0, 1.2 * curve.b_max, 200001)
    h = curve.h_of_b(b)
    trapezoid = np.concatenate([[0], np.cumsum(0.5 * (h[1:] + h[:-1]) * np.diff(b))])
    np.testing.assert_allclose(curve.energy_density(b**2)[1::1000], trapezoid[1::1000], rtol=1e-6, atol=1e-9)


def test_fluid_yield_stress_matches_carlson_fit_between_table_points():
    # Carlson, Int. J. Mod. Phys. B 19 (2005) 1463: B = 1.91 phi^1.133 (1 - exp(-10.97 mu0 H)) + mu0 H,
    # tau_y = 271700 phi^1.5239 tanh(6.33e-6 H) with phi = 0.32 -- evaluated here independently of the table.
    fluid = material("MRF-132DG")
    phi = 0.32
    h = np.array([12345.0, 67890.0, 155000.0, 333000.0])
    b = 1.91 * phi**1.133 * (1 - np.exp(-10.97 * MU0 * h)) + MU0 * h
    tau = 271700 * phi**1.5239 * np.tanh(6.33e-6 * h)
    np.testing.assert_allclose(fluid.yield_stress(b), tau, rtol=2e-3)
    np.testing.assert_allclose(fluid.field_strength(b), h, rtol=2e-3)
    assert fluid.plastic_viscosity == pytest.approx(0.112)  # LORD MRF-132DG bulletin, 40 C
    assert fluid.yield_stress(3.0) == pytest.approx(fluid.tau_points[-1])  # saturated above the table


def test_femm_1018_point():
    # FEMM 4.2 library, AISI 1018: H = 3978.9 A/m at B = 1.525 T (tabulated point)
    assert material("AISI 1018").h_of_b(1.525) == pytest.approx(3978.9, rel=1e-9)


def _write(tmp_path, text, name="curve.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_non_monotone_curve_names_file_and_row(tmp_path):
    path = _write(tmp_path, "# comment\nH_A_per_m,B_T\n0,0\n100,0.5\n200,0.4\n400,1.0\n")
    with pytest.raises(InputError) as err:
        BHCurve.from_csv(path)
    assert str(path) in str(err.value) and "data row 3" in str(err.value) and "B_T" in str(err.value)


def test_curve_must_start_at_origin(tmp_path):
    path = _write(tmp_path, "H_A_per_m,B_T\n10,0.01\n100,0.5\n200,0.9\n")
    with pytest.raises(InputError, match="must start at H = 0"):
        BHCurve.from_csv(path)


def test_missing_column_and_bad_number(tmp_path):
    with pytest.raises(InputError, match="missing column 'B_T'"):
        BHCurve.from_csv(_write(tmp_path, "H_A_per_m,B\n0,0\n1,1\n2,2\n"))
    with pytest.raises(InputError, match="data row 2"):
        BHCurve.from_csv(_write(tmp_path, "H_A_per_m,B_T\n0,0\nabc,0.5\n200,0.9\n", "b.csv"))


def test_missing_material_file():
    with pytest.raises(InputError, match="material file not found"):
        material("no/such/steel.csv")
    with pytest.raises(InputError, match="unknown material"):
        material("unobtainium")


def test_unsaturated_table_is_extended_with_the_vacuum_slope(tmp_path):
    # a table ending at 1 T with mu_r ~ 1000: beyond it H rises with slope 1/mu0 as documented
    curve = BHCurve.from_csv(_write(tmp_path, "H_A_per_m,B_T\n0,0\n400,0.5\n800,1.0\n"))
    assert curve.h_of_b(1.5) == pytest.approx(800 + 0.5 / MU0)
    b = np.linspace(0, 2, 4001)
    assert np.all(np.diff(curve.h_of_b(b)) > 0) and np.all(curve.dh_db(b) > 0)


def test_an_edited_curve_file_is_read_again(tmp_path):
    # a notebook session: a user's B-H curve loaded, edited on disk, loaded again by the same path
    path = _write(tmp_path, "H_A_per_m,B_T\n0,0\n400,0.5\n800,1.0\n")
    first = material("curve.csv", base=tmp_path)
    assert material("curve.csv", base=tmp_path) is first  # unchanged: the loaded curve itself
    path.write_text("H_A_per_m,B_T\n0,0\n400,0.6\n800,1.1\n")
    stat = path.stat()
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))  # a later modification time on any filesystem
    again = material("curve.csv", base=tmp_path)
    assert again.b_of_h(400.0) == pytest.approx(0.6, rel=1e-12) and first.b_of_h(400.0) == pytest.approx(0.5, rel=1e-12)


def test_an_edited_curves_file_of_a_fluid_is_read_again(tmp_path):
    data = Path(__file__).resolve().parents[1] / "src/mrdesign/materials/data"
    (tmp_path / "fluid.toml").write_text((data / "mrf132dg.toml").read_text())
    curves = tmp_path / "mrf132dg.csv"
    curves.write_text((data / "mrf132dg.csv").read_text())
    first = material("fluid.toml", base=tmp_path)
    assert material("fluid.toml", base=tmp_path) is first
    curves.write_text(curves.read_text() + "\n")  # same curves, one byte more: a changed file
    assert material("fluid.toml", base=tmp_path) is not first
