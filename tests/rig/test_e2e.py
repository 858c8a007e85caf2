"""CRC8 SAE J1850 and the alive counter: corruption, repetition and loss are told apart."""

from __future__ import annotations

import pytest

from hil_ecu.bus.e2e import E2EConfig, E2EReceiver, E2EStatus, crc8_j1850, e2e_crc, protect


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


S = E2EStatus


def _run(rx: E2EReceiver, counters: list[int]) -> list[int]:
    return [rx.check(_frame(c), c & 0x0F) for c in counters]


def test_receiver_states_frame_by_frame() -> None:
    rx = E2EReceiver(0x120)  # MaxDeltaCounter 2, SyncCounter 2
    assert rx.config == E2EConfig(max_delta_counter=2, sync_counter=2)
    assert rx.check(_frame(5), 5) == S.INITIAL and rx.last_counter == 5
    assert rx.check(_frame(6), 6) == S.OK
    assert rx.check(_frame(6), 6) == S.REPEATED and rx.last_counter == 6
    assert rx.check(_frame(8), 8) == S.OK_SOME_LOST and rx.last_counter == 8  # one frame lost: delta 2
    bad = bytearray(_frame(9))
    bad[0] ^= 0xFF
    assert rx.check(bytes(bad), 9) == S.WRONG_CRC and rx.last_counter == 8  # state untouched
    assert rx.check(_frame(9), 9) == S.OK
    assert rx.check(_frame(12), 12) == S.WRONG_SEQUENCE  # delta 3 > MaxDeltaCounter
    assert rx.last_counter == 9 and rx.candidate == 12  # the reference stays; 12 is only a candidate
    assert rx.check(_frame(10), 10) == S.OK and rx.candidate is None  # the genuine sequence goes on
    assert rx.summary() == {"ok": 3, "ok_some_lost": 1, "wrong_crc": 1, "repeated": 1, "initial": 1,
                            "wrong_sequence": 1}


def test_resync_after_sync_counter_frames_in_sequence() -> None:
    """A sender that restarted its counter: wrong sequence, SyncCounter frames of sync, then ok."""
    rx = E2EReceiver(0x120)
    assert _run(rx, [0, 1, 2, 3]) == [S.INITIAL, S.OK, S.OK, S.OK]
    assert _run(rx, [10, 11, 12, 13, 14]) == [S.WRONG_SEQUENCE, S.SYNC, S.SYNC, S.OK, S.OK]
    assert rx.last_counter == 14


def test_resync_tolerates_a_lost_frame_and_restarts_on_a_jump() -> None:
    rx = E2EReceiver(0x120)
    _run(rx, [0, 1])
    assert _run(rx, [9, 11, 3, 4, 5, 6]) == [S.WRONG_SEQUENCE, S.SYNC,  # 11 follows candidate 9 within MaxDelta
                                             S.OK_SOME_LOST,  # 3 is within 2 of reference 1: the candidate dropped
                                             S.OK, S.OK, S.OK]
    assert rx.candidate is None
    rx = E2EReceiver(0x120)
    _run(rx, [0, 1])
    assert _run(rx, [9, 10, 9, 10, 11, 12]) == [S.WRONG_SEQUENCE, S.SYNC, S.WRONG_SEQUENCE, S.SYNC, S.SYNC, S.OK]


def test_one_forged_frame_costs_at_most_two_genuine_frames() -> None:
    """A random frame whose CRC happens to match, at every counter offset from the genuine sequence."""
    for offset in range(16):
        rx = E2EReceiver(0x120)
        genuine = list(range(20))
        statuses = _run(rx, genuine[:5]) + _run(rx, [4 + offset]) + _run(rx, genuine[5:])
        forged = statuses[5]
        lost = [s for s in statuses[6:] if s not in E2EStatus.USABLE]
        if offset in (1, 2):  # in the window: accepted (the 2 in 16 of the module docstring) ...
            assert forged in (S.OK, S.OK_SOME_LOST)
            assert len(lost) == offset  # ... and the genuine frames it overtook are dropped, no more
        elif offset == 0:
            assert forged == S.REPEATED and not lost
        else:
            assert forged == S.WRONG_SEQUENCE and not lost  # the genuine sequence never notices
        assert rx.last_counter == 19 % 16


def test_sync_counter_zero_follows_at_once_and_max_delta_one() -> None:
    rx = E2EReceiver(0x120, config=E2EConfig(max_delta_counter=1, sync_counter=0))
    assert _run(rx, [0, 2, 3, 3, 4]) == [S.INITIAL, S.WRONG_SEQUENCE, S.OK, S.REPEATED, S.OK]


def test_no_data_is_counted() -> None:
    rx = E2EReceiver(0x120)
    assert rx.no_data() == S.NO_DATA and rx.summary() == {"no_data": 1}


@pytest.mark.parametrize("config", [{"max_delta_counter": 0}, {"max_delta_counter": 15}, {"sync_counter": -1}])
def test_bad_parameters_refused(config: dict[str, int]) -> None:
    with pytest.raises(ValueError):
        E2EConfig(**config)


def test_counter_wraps() -> None:
    rx = E2EReceiver(0x120)
    rx.check(_frame(15), 15)
    assert rx.check(_frame(0), 0) == E2EStatus.OK


def test_short_frame_is_bad() -> None:
    assert E2EReceiver(0x120).check(b"", 0) == E2EStatus.WRONG_CRC


def test_crc_check_values_from_the_readme() -> None:
    """README: CRC8 SAE J1850 (poly 0x1D, init/final XOR 0xFF) over the ID's low byte, its high byte, then payload
    bytes 1-7. Worked out bit by bit for BMS_Status 0x150 (bytes 50 01 03 12 34 56 78 9A BC) and 0x100 with zeros."""
    assert e2e_crc(0x150, bytes([0x00, 0x03, 0x12, 0x34, 0x56, 0x78, 0x9A, 0xBC])) == 0x73
    assert protect(0x150, bytes([0x00, 0x03, 0x12, 0x34, 0x56, 0x78, 0x9A, 0xBC]))[0] == 0x73
    assert e2e_crc(0x100, bytes(8)) == 0x23
    assert crc8_j1850(bytes([0x50, 0x01, 0x03, 0x12, 0x34, 0x56, 0x78, 0x9A, 0xBC])) == 0x73
    # the low byte alone (the README's earlier wording) would give 0x18: the high byte is part of the data ID
    assert crc8_j1850(bytes([0x50, 0x03, 0x12, 0x34, 0x56, 0x78, 0x9A, 0xBC])) == 0x18


def test_transmitted_frames_carry_the_crc_of_their_bytes() -> None:
    """Each protected DBC message, random values, every counter: the sender's CRC (computed once per change of
    the values, the counter's share added) is the CRC of the frame's own bytes, and the receiver's memo of
    verified payloads never accepts a frame whose CRC byte is wrong."""
    import random

    from hil_ecu.bus.dbc import load_dbc
    from hil_ecu.nodes.base import TxEntry

    rng = random.Random(7)
    dbc = load_dbc()
    protected = [spec for spec in dbc.messages.values() if spec.protected]
    assert len(protected) >= 10
    for spec in protected:
        entry = TxEntry(spec, 1)
        rx = E2EReceiver(spec.frame_id, spec.crc_byte)
        statuses = []
        for _ in range(3):
            entry.set({name: rng.uniform(-50.0, 500.0) for name in spec.codec.signal_names})
            for _ in range(2 * (entry.counter_mask + 1)):
                data = bytes(entry.next_payload())
                assert data[spec.crc_byte] == e2e_crc(spec.frame_id, data, spec.crc_byte), spec.name
                statuses.append(rx.check(data, (entry.counter - 1) & entry.counter_mask))
                forged = bytearray(data)
                forged[spec.crc_byte] ^= 0x5A
                assert rx.check(forged, 0) == S.WRONG_CRC
        assert statuses == [S.INITIAL] + [S.OK] * (len(statuses) - 1), spec.name
