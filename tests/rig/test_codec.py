"""The generated codec is bit-exact with cantools (encode and decode) and saturates at the DBC limits."""

from __future__ import annotations

import random

import cantools
import pytest

from hil_ecu.bus.codec import FastCodec

from .conftest import DBC

DB = cantools.database.load_file(str(DBC), strict=True)


def _random_values(message, rng: random.Random) -> dict[str, float]:
    values = {}
    for s in message.signals:
        lo, hi = s.minimum, s.maximum
        if rng.random() < 0.1:
            values[s.name] = rng.choice([lo, hi])
        elif s.scale == 1 and s.offset == 0:
            values[s.name] = rng.randint(int(lo), int(hi))
        else:
            values[s.name] = rng.uniform(lo, hi)
    return values


@pytest.mark.parametrize("message", DB.messages, ids=lambda m: m.name)
def test_encode_decode_bit_exact(message) -> None:
    codec = FastCodec(message)
    assert codec.compiled
    rng = random.Random(message.frame_id)
    for _ in range(300):
        values = _random_values(message, rng)
        ours = codec.encode(values)
        theirs = message.encode(values, scaling=True, strict=True)
        assert ours == theirs, values
        data = bytes(rng.getrandbits(8) for _ in range(message.length))
        assert codec.decode(data) == message.decode(data, decode_choices=False)
        assert codec.decode(ours) == message.decode(theirs, decode_choices=False)


def test_encode_saturates_at_dbc_limits() -> None:
    message = DB.get_message_by_name("BMS_Status")
    codec = FastCodec(message)
    decoded = codec.decode(codec.encode({"HvbSoc": 150.0, "HvbCurrent": -1e6}))
    assert decoded["HvbSoc"] == pytest.approx(100.0)
    assert decoded["HvbCurrent"] == pytest.approx(-1638.4)


def test_quantisation_is_unbiased() -> None:
    """Rounding (not truncation): the mean quantisation error of a power signal is ~0."""
    message = DB.get_message_by_name("TEM_Electrical")
    codec = FastCodec(message)
    rng = random.Random(1)
    errors = []
    for _ in range(5000):
        p = rng.uniform(-50, 100)
        errors.append(codec.decode(codec.encode({"TemDcPower": p}))["TemDcPower"] - p)
    assert abs(sum(errors) / len(errors)) < 2e-4
    assert max(abs(e) for e in errors) <= 0.005 + 1e-9
