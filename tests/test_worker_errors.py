"""Errors raised in a worker process (a comparison's case, a sweep point) reach the parent whole.

A pool sends a worker's exception back pickled; pickle rebuilds an exception by calling its constructor with the
formatted message alone, which fails for ConvergenceError(message, history) and the integrator's errors — the pool's
result thread then dies and the parent waits forever (``mrdesign machine --compare`` hung on a failed case).
"""

import pickle

import numpy as np

from mrdesign.errors import ConvergenceError, InputError
from mrdesign.machine.failures import ContactPenetrationError, IntegrationError


def test_every_kind_survives_the_trip_with_its_fields():
    errors = [
        InputError("must be > 0", source="m.toml", field="tub.mass"),
        ConvergenceError("Newton did not converge", [1.0, 0.1, 0.05]),
        IntegrationError("step rejected", 12.5, 1e-9, np.zeros(3), ["a", "b", "c"], [0.1, 5.0, 2.0]),
        ContactPenetrationError(3.0, 0.02, 0.01, np.ones(3), ["a", "b", "c"]),
    ]
    for error in errors:
        back = pickle.loads(pickle.dumps(error))
        assert type(back) is type(error) and str(back) == str(error)
        for name, value in vars(error).items():
            assert (
                np.array_equal(getattr(back, name), value)
                if isinstance(value, np.ndarray)
                else getattr(back, name) == value
            ), name
    assert pickle.loads(pickle.dumps(errors[2])).worst == [("b", 5.0), ("c", 2.0), ("a", 0.1)]
