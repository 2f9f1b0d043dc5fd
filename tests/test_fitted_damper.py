"""The fitted-damper object stages pass on (mrdesign.damper.fitted)."""

import pytest

from mrdesign.damper.boucwen import THESIS_FILE, BoucWenParameters
from mrdesign.damper.fitted import RD1005_COIL_OHM, FittedDamper
from mrdesign.errors import InputError


def test_thesis_damper_has_rd1005_electrics():
    damper = FittedDamper.thesis()
    assert damper.parameters == BoucWenParameters.from_toml(THESIS_FILE)
    assert damper.coil_resistance_ohm == RD1005_COIL_OHM == 5.0  # LORD RD-1005-3 bulletin
    assert damper.driver.current_max_A == 2.0 and damper.driver.v_max == 2.25
    assert FittedDamper.of(THESIS_FILE) == damper.replace(provenance=FittedDamper.of(THESIS_FILE).provenance)


def test_electrics_recorded_in_the_file_are_read(tmp_path):
    text = THESIS_FILE.read_text()
    path = tmp_path / "damper.toml"
    path.write_text(
        text + "\n[metadata]\nmodel = 'spencer1997'\n[metadata.source]\ncoil_resistance_ohm = 3.5\n"
        "[metadata.driver]\ncurrent_max_A = 1.5\nv_min_V = 0.0\nv_max_V = 2.25\n"
    )
    damper = FittedDamper.from_toml(path)
    assert damper.coil_resistance_ohm == 3.5 and damper.driver.current_max_A == 1.5
    assert str(path) in damper.electrics_source


def test_bad_fields_are_named():
    p = BoucWenParameters.thesis()
    with pytest.raises(InputError, match="coil_resistance_ohm"):
        FittedDamper(p, coil_resistance_ohm=-1.0)
    with pytest.raises(InputError, match="model"):
        FittedDamper(p, model="bingham")
    with pytest.raises(InputError, match="damper"):
        FittedDamper.of(3.0)


def test_to_toml_is_read_back_with_its_electrics(tmp_path):
    """The one parameter-file writer: a damper with a calibrated driver and its own coil is read back as written
    (parameters exactly, x0 through the preload f0 = k1 x0 to within rounding; driver, coil, model, provenance)."""
    import pickle

    from mrdesign.damper.electrics import CurrentDriver

    driver = CurrentDriver(current_max_A=1.5, calibration_V=(0.0, 1.0, 2.25), calibration_A=(0.0, 0.4, 1.5))
    damper = FittedDamper(BoucWenParameters.thesis(), driver, 3.5, provenance={"source": {"kind": "hand"}})
    back = FittedDamper.from_toml(damper.to_toml(tmp_path / "d.toml"))
    for name in ("c0a", "c0b", "k0", "c1a", "c1b", "k1", "alpha_a", "alpha_b", "gamma", "beta", "A", "n", "eta"):
        assert getattr(back.parameters, name) == getattr(damper.parameters, name), name
    assert back.parameters.x0 == pytest.approx(damper.parameters.x0, rel=1e-15)
    assert back.coil_resistance_ohm == 3.5 and back.model == damper.model
    assert (back.driver.current_max_A, back.driver.calibration_V, back.driver.calibration_A) == (
        1.5,
        driver.calibration_V,
        driver.calibration_A,
    )
    assert back.provenance["source"]["kind"] == "hand" and back.file == str(tmp_path / "d.toml")
    # a second write of what was read gives the same file: nothing is lost or added on the way
    assert back.toml_text() == (tmp_path / "d.toml").read_text()
    assert pickle.loads(pickle.dumps(back)) == back  # cases carry it into worker processes


def test_published_set_is_written_without_electrics():
    """The shipped Spencer et al. 1997 set keeps the RD-1005-3 defaults: nothing about a driver is invented."""
    text = FittedDamper.thesis().toml_text()
    assert "coil_resistance_ohm" not in text and FittedDamper.from_text(text) == FittedDamper.thesis().replace(
        provenance={"model": "spencer1997"}, electrics_source=FittedDamper.thesis().electrics_source
    )


def test_a_case_reads_files_once_into_objects():
    """Stages after the fit take objects: a case given files holds the FittedDamper and the MachineConfig."""
    from mrdesign.control.compare import Case
    from mrdesign.machine.config import REFERENCE_MACHINE, MachineConfig

    case = Case("off", machine=str(REFERENCE_MACHINE), damper=str(THESIS_FILE))
    assert isinstance(case.machine, MachineConfig) and isinstance(case.damper, FittedDamper)
    assert case.damper.parameters == BoucWenParameters.thesis()
    assert Case("off", damper=BoucWenParameters.thesis()).damper.coil_resistance_ohm == RD1005_COIL_OHM


def test_a_measured_fit_keeps_its_driver_and_invents_no_coil():
    """A fit of measured tests records the lab's driver but no coil: the driver is read back, the coil stays the
    RD-1005-3's and is not written into the file as if it had been measured."""
    meta = {"source": {"kind": "measured tests"}, "driver": {"current_max_A": 1.5, "v_min_V": 0.0, "v_max_V": 5.0}}
    damper = FittedDamper.recorded(BoucWenParameters.thesis().replace(v_max=5.0), meta, "lab fit")
    assert (damper.driver.current_max_A, damper.driver.v_max) == (1.5, 5.0)
    assert damper.coil_resistance_ohm == RD1005_COIL_OHM and "5 ohm coil" in damper.electrics_source
    text = damper.toml_text()
    assert "coil_resistance_ohm" not in text
    assert FittedDamper.from_text(text).driver.current_max_A == 1.5


def test_the_machine_gate_reads_the_objects_fit_record():
    """The quality gate refuses a FittedDamper whose recorded worst NRMSE is above the limit, as it refuses the file."""
    from mrdesign.quality import FIT_NRMSE_REFUSE, check_fit_for_machine

    worse = {"nrmse": {"t1": 0.01, "t2": 2 * FIT_NRMSE_REFUSE}, "source": {"geometry": "g.toml"}}
    damper = FittedDamper(BoucWenParameters.thesis(), provenance=worse)
    with pytest.raises(InputError, match="t2") as err:
        check_fit_for_machine(damper, field="--geometry")
    assert err.value.field == "--geometry" and err.value.source == "g.toml"
    check_fit_for_machine(damper, accept=True)
    check_fit_for_machine(damper.replace(provenance={"nrmse": {"t1": FIT_NRMSE_REFUSE / 2}}))
