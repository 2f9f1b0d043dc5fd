"""The machine's state and parameter layout (mrdesign.machine.layout): the named views cover the state exactly once,
round-trip values, agree with the compiled accessors the kernels use, and match the model that build_model packs."""

import numpy as np
import pytest

from mrdesign.machine import layout as L
from mrdesign.machine.config import MachineConfig
from mrdesign.machine.model import build_model


@pytest.fixture(scope="module", params=["revolute", "composite"])
def model(request):
    return build_model(MachineConfig.reference(), request.param)


def covered(lay):
    """Every state index each named view of ``lay`` selects, in view order."""
    index = np.arange(lay.size)
    return np.concatenate([index[view] for view in lay.views().values()])


def test_views_cover_the_state_exactly_once(model):
    lay = model.layout
    hits = np.bincount(covered(lay), minlength=lay.size)
    assert hits.tolist() == [1] * lay.size
    # the size by counting: 13 per body (3 + 4 + 3 + 3), 3 per damper, 2 per foot, 4 work accumulators
    nb = 3 if model.bearing == "composite" else 2
    assert lay.size == 13 * nb + 3 * lay.n_dampers + 2 * lay.n_feet + 4
    assert len(model.state_names) == len(model.scales) == model.n_state == lay.size


def test_views_round_trip(model):
    lay = model.layout
    y = np.full(lay.size, np.nan)
    rng = np.random.default_rng(1)
    written = {name: rng.standard_normal(len(np.arange(lay.size)[view])) for name, view in lay.views().items()}
    for name, view in lay.views().items():
        y[view] = written[name]
    assert np.all(np.isfinite(y))  # nothing left unwritten
    for name, view in lay.views().items():
        assert np.array_equal(y[view], written[name]), name


def test_view_names_match_state_names(model):
    lay, names = model.layout, np.array(model.state_names)
    assert names[lay.position(L.TUB)].tolist() == ["tub_x", "tub_y", "tub_z"]
    assert names[lay.quaternion(L.CASE)].tolist() == ["case_q0", "case_q1", "case_q2", "case_q3"]
    assert names[lay.angular_velocity(L.TUB)].tolist() == ["tub_wx", "tub_wy", "tub_wz"]
    assert names[lay.damper("z")].tolist() == [f"damper{i + 1}_z" for i in range(lay.n_dampers)]
    assert names[lay.bristles()][:2].tolist() == ["foot1_bristle_x", "foot1_bristle_z"]
    assert names[lay.work()].tolist() == list(L.ACCUMULATORS)


def test_compiled_accessors_agree_with_the_views(model):
    lay = model.layout
    nb, nd, nf = lay.n_bodies, lay.n_dampers, lay.n_feet
    y = np.arange(lay.size, dtype=float)
    for b in range(nb):
        assert L.body_position(y, b) == tuple(y[lay.position(b)])
        assert L.body_quaternion(y, b) == tuple(y[lay.quaternion(b)])
        assert L.body_velocity(y, b) == tuple(y[lay.velocity(b)])
        assert L.body_omega(y, b) == tuple(y[lay.angular_velocity(b)])
    for f, k in (("y", L.DAMPER_Y), ("z", L.DAMPER_Z), ("u", L.DAMPER_U)):
        assert [L.damper_start(nb, i) + k for i in range(nd)] == np.arange(lay.size)[lay.damper(f)].tolist()
    assert L.foot_start(nb, nd, 0) == lay.bristles_start and L.work_start(nb, nd, nf) == lay.work_start
    assert model.offsets == {"damper": lay.dampers_start, "bristle": lay.bristles_start, "work": lay.work_start}


def test_generalised_rates_round_trip(model):
    lay = model.layout
    dv = np.arange(1.0, 6 * lay.n_bodies + 1)
    y = np.zeros(lay.size)
    lay.set_generalised_velocities(y, dv)
    assert np.array_equal(lay.generalised_rates(y), dv)  # velocities sit where the rates' accelerations do


def test_scalar_parameters_are_laid_out_once(model):
    offsets = [L.SCALAR_OFFSETS[name] for name, _ in L.SCALAR_FIELDS]
    sizes = [size for _, size in L.SCALAR_FIELDS]
    assert offsets == np.concatenate([[0], np.cumsum(sizes)[:-1]]).tolist()  # consecutive, no gaps or overlaps
    assert model.par.scalars.shape == (L.N_SCALARS,)
    P = model.par.scalars
    cfg = model.config
    assert P[L.I_CASE_M] == cfg.cabinet.mass and P[L.I_KN] == cfg.feet.k_normal
    assert P[L.I_CLEAR_AX] == cfg.contact.tub_cabinet_axial_clearance  # the last field
    assert P[L.I_BEARING] == (1.0 if model.bearing == "composite" else 0.0)
    assert model.par._fields == L.Parameters._fields and model.par.dampers is model.par[7]
