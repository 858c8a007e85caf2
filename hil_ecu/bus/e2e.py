"""End-to-end protection: CRC8 SAE J1850 plus a 4-bit alive counter (layout from the DBC).

CRC8 SAE J1850 as AUTOSAR ``Crc_CalculateCRC8``: polynomial 0x1D, initial value 0xFF, final XOR 0xFF
(check value 0x4B for ASCII ``123456789``). It covers the data ID (11-bit frame ID as two bytes, low byte
first) followed by every payload byte except the CRC byte itself, so a frame copied to another ID fails too.
"""

from __future__ import annotations

from dataclasses import dataclass, field

CRC8_POLY = 0x1D
CRC8_INIT = 0xFF
CRC8_XOR_OUT = 0xFF
COUNTER_MODULO = 16


def _table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ CRC8_POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_TABLE = _table()


def crc8_j1850(data: bytes | bytearray, crc: int = CRC8_INIT, xor_out: int = CRC8_XOR_OUT) -> int:
    """CRC8 SAE J1850 of ``data`` (table driven)."""
    table = _TABLE
    for byte in data:
        crc = table[crc ^ byte]
    return crc ^ xor_out


_SEEDS: dict[int, int] = {}


def _seed(frame_id: int) -> int:
    """CRC register after the two data-ID bytes (cached per frame ID)."""
    seed = _SEEDS.get(frame_id)
    if seed is None:
        seed = _TABLE[_TABLE[CRC8_INIT ^ (frame_id & 0xFF)] ^ ((frame_id >> 8) & 0xFF)]
        _SEEDS[frame_id] = seed
    return seed


def e2e_crc(frame_id: int, payload: bytes | bytearray, crc_byte: int = 0) -> int:
    """The CRC of a frame: data ID (low, high byte) then the payload without byte ``crc_byte``."""
    table = _TABLE
    crc = _SEEDS.get(frame_id)
    if crc is None:
        crc = _seed(frame_id)
    data = payload[1:] if crc_byte == 0 else payload[:crc_byte] + payload[crc_byte + 1:]
    for byte in data:
        crc = table[crc ^ byte]
    return crc ^ CRC8_XOR_OUT


def protect(frame_id: int, payload: bytes, crc_byte: int = 0) -> bytes:
    """Return ``payload`` with its CRC byte filled in (the counter is already encoded as a DBC signal)."""
    out = bytearray(payload)
    out[crc_byte] = e2e_crc(frame_id, out, crc_byte)
    return bytes(out)


class E2EStatus:
    """Outcome of checking one received frame (plain ints: checked a million times per WLTC run)."""

    OK = 0
    OK_LOST = 1  # counter jumped: frames lost in between, data itself valid
    BAD_CRC = 2
    REPEATED = 3  # counter did not advance: stale (frozen) data
    INITIAL = 4  # first frame seen, counter accepted as reference
    NAMES = ("ok", "ok_some_lost", "bad_crc", "repeated_counter", "initial")


_OK, _OK_LOST, _BAD_CRC, _REPEATED, _INITIAL = range(5)


@dataclass
class E2EReceiver:
    """Receiver-side state machine of one protected message (AUTOSAR profile 1 in spirit)."""

    frame_id: int
    crc_byte: int = 0
    last_counter: int | None = None
    counts: list[int] = field(default_factory=lambda: [0] * 5)

    def check(self, payload: bytes | bytearray, counter: int) -> int:
        """One of the ``E2EStatus`` values; updates the counter reference unless the CRC is bad."""
        if len(payload) <= self.crc_byte or payload[self.crc_byte] != e2e_crc(self.frame_id, payload, self.crc_byte):
            status = _BAD_CRC
        elif self.last_counter is None:
            status = _INITIAL
        else:
            delta = (counter - self.last_counter) % COUNTER_MODULO
            status = _REPEATED if delta == 0 else (_OK if delta == 1 else _OK_LOST)
        if status != _BAD_CRC:
            self.last_counter = counter
        self.counts[status] += 1
        return status

    def summary(self) -> dict[str, int]:
        return {name: n for name, n in zip(E2EStatus.NAMES, self.counts, strict=True) if n}
