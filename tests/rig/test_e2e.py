"""CRC8 SAE J1850 and the alive counter: corruption, repetition and loss are told apart."""

from __future__ import annotations

from hil_ecu.bus.e2e import E2EReceiver, E2EStatus, crc8_j1850, e2e_crc, protect


def test_crc8_j1850_check_value() -> None:
    assert crc8_j1850(b"123456789") == 0x4B
    assert crc8_j1850(b"\x00\x00\x00\x00") == 0x59


def test_crc_covers_data_id_and_payload() -> None:
    payload = protect(0x150, bytes([0, 0x03, 0x12, 0x34, 0x56, 0x78, 0x9A, 0xBC]))
    assert payload[0] == e2e_crc(0x150, payload)
    assert e2e_crc(0x151, payload) != payload[0]  # same bytes on another ID fail
    for index in range(1, 8):
        flipped = bytearray(payload)
        flipped[index] ^= 0x01
        assert e2e_crc(0x150, flipped) != payload[0]


def _frame(counter: int, value: int = 0x42) -> bytes:
    return protect(0x120, bytes([0, counter & 0x0F, value, 0, 0, 0, 0, 0]))


def test_receiver_states() -> None:
    rx = E2EReceiver(0x120)
    assert rx.check(_frame(5), 5) == E2EStatus.INITIAL
    assert rx.check(_frame(6), 6) == E2EStatus.OK
    assert rx.check(_frame(6), 6) == E2EStatus.REPEATED
    assert rx.check(_frame(9), 9) == E2EStatus.OK_LOST
    bad = bytearray(_frame(10))
    bad[0] ^= 0xFF
    assert rx.check(bytes(bad), 10) == E2EStatus.BAD_CRC
    assert rx.check(_frame(10), 10) == E2EStatus.OK  # reference unchanged by the bad frame
    assert rx.check(_frame(11), 11) == E2EStatus.OK
    assert rx.summary() == {"ok": 3, "ok_some_lost": 1, "bad_crc": 1, "repeated_counter": 1, "initial": 1}


def test_counter_wraps() -> None:
    rx = E2EReceiver(0x120)
    rx.check(_frame(15), 15)
    assert rx.check(_frame(0), 0) == E2EStatus.OK


def test_short_frame_is_bad() -> None:
    assert E2EReceiver(0x120).check(b"", 0) == E2EStatus.BAD_CRC
