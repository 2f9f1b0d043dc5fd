"""Options checked before any work: a scheduler address Dask can use, no option whose other half would be ignored.
The refusals themselves are cases of ``benchmarks/bad_inputs_cli.py`` (run by ``tests/test_bad_inputs.py``)."""

import pytest

from mrdesign.cli.sweep import check_scheduler_address
from mrdesign.errors import InputError


@pytest.mark.parametrize(
    "address", ["tcp://127.0.0.1:8786", "tcp://[::1]:8786", "tls://scheduler.lab:443", "tcp://h:1/"]
)
def test_a_usable_scheduler_address_is_accepted(address):
    assert check_scheduler_address(address) == address


@pytest.mark.parametrize(
    ("address", "why"),
    [
        ("tcp://", "host is missing"),
        ("tcp://host", "port must be"),
        ("inproc://x", "scheme must be"),
        ("tcp://[::1:8786", "not a valid address"),
        ("tcp://user@host:8786", "without path, query or user"),
    ],
)
def test_an_unusable_scheduler_address_says_why(address, why):
    with pytest.raises(InputError, match=why) as err:
        check_scheduler_address(address)
    assert err.value.field == "--scheduler"
