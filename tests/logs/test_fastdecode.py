"""The vectorised decoder against cantools on random signal layouts and random payloads."""

from __future__ import annotations

import math

import cantools
import numpy as np
import pytest
from cantools.database.can import Message, Signal
from cantools.database.conversion import BaseConversion
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil_ecu.logs.fastdecode import MessageDecoder


def _bits(byte_order: str, start: int, length: int) -> set[int] | None:
    """Occupied bit positions in sequential (network) numbering, or None if out of the frame."""
    if byte_order == "little_endian":
        bits = set(range(start, start + length))
        return bits if start + length <= 64 else None
    msb = 8 * (start // 8) + 7 - start % 8
    if msb + length > 64:
        return None
    # network numbering: bit k of the frame as a big-endian 64-bit string
    return {8 * ((msb + i) // 8) + 7 - (msb + i) % 8 for i in range(length)}


SCALES = st.sampled_from([1, 1.0, 2, 3, 0.1, 0.25, -0.5, 1e-3, 7, 0.0625])
OFFSETS = st.sampled_from([0, 0.0, 1, -40, 0.5, -1000.25, 3])


@st.composite
def layouts(draw) -> Message:
    length = draw(st.integers(1, 8))
    used: set[int] = set()
    signals: list[Signal] = []
    multiplexed = draw(st.booleans())
    if multiplexed:
        order = draw(st.sampled_from(["little_endian", "big_endian"]))
        start = draw(st.integers(0, 8 * length - 1))
        bits = _bits(order, start, 3)
        if bits is not None and max(bits) < 8 * length:
            used |= bits
            signals.append(Signal("MUX", start, 3, order, is_multiplexer=True))
        else:
            multiplexed = False
    for i in range(draw(st.integers(1, 6))):
        order = draw(st.sampled_from(["little_endian", "big_endian"]))
        is_float = draw(st.integers(0, 5)) == 0
        bits_len = draw(st.sampled_from([32, 64])) if is_float else draw(st.integers(1, 64))
        start = draw(st.integers(0, 8 * length - 1))
        bits = _bits(order, start, bits_len)
        if bits is None or max(bits) >= 8 * length or bits & used:
            continue
        used |= bits
        mux_ids = None
        if multiplexed and draw(st.booleans()):
            mux_ids = sorted(draw(st.sets(st.integers(0, 7), min_size=1, max_size=3)))
        conversion = BaseConversion.factory(scale=draw(SCALES), offset=draw(OFFSETS), is_float=is_float)
        signals.append(
            Signal(
                f"S{i}", start, bits_len, order, is_signed=draw(st.booleans()) and not is_float,
                conversion=conversion, multiplexer_ids=mux_ids, multiplexer_signal="MUX" if mux_ids else None,
            )
        )
    if not signals:
        signals.append(Signal("ONLY", 0, 8))
    return Message(0x123, "M", length, signals, strict=True)


def _same(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        a, b = float(a), float(b)
        return (math.isnan(a) and math.isnan(b)) or a == b
    return a == b


def _check(message: Message, payloads: np.ndarray) -> None:
    decoder = MessageDecoder(message)
    decoded = decoder.decode(payloads)
    for row, payload in enumerate(payloads):
        try:
            expected = message.decode(payload.tobytes(), decode_choices=False)
        except cantools.database.DecodeError:
            continue
        for sig in message.signals:
            got = decoded[sig.name]
            if sig.name not in expected:
                assert not got.valid[row], sig.name
                continue
            assert got.valid[row], sig.name
            value = got.values[row]
            value = value.item() if hasattr(value, "item") else value
            assert _same(value, expected[sig.name]), (sig.name, sig, payload.tobytes().hex(), value, expected[sig.name])
            assert isinstance(value, float) == isinstance(expected[sig.name], float), (sig.name, value)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(message=layouts(), seed=st.integers(0, 2**32 - 1))
def test_random_layouts_match_cantools(message: Message, seed: int) -> None:
    rng = np.random.default_rng(seed)
    payloads = rng.integers(0, 256, size=(64, message.length), dtype=np.uint8)
    payloads[:4] = np.array([[v] * message.length for v in (0x00, 0xFF, 0x80, 0x7F)], dtype=np.uint8)
    _check(message, payloads)


def test_frames_shorter_than_the_message_are_invalid() -> None:
    message = Message(0x10, "M", 8, [Signal("A", 0, 16), Signal("B", 56, 8)])
    got = MessageDecoder(message).decode(np.zeros((2, 8), np.uint8), dlc=np.array([8, 4], np.uint8))
    assert got["A"].valid.tolist() == [True, False]


@pytest.mark.parametrize("name", ["test_powertrain.dbc"])
def test_fixture_dbc_every_message(datadir, name: str) -> None:
    db = cantools.database.load_file(datadir / name)
    rng = np.random.default_rng(1)
    for message in db.messages:
        _check(message, rng.integers(0, 256, size=(200, message.length), dtype=np.uint8))
