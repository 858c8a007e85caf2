"""End-to-end protection: CRC8 SAE J1850 plus a 4-bit alive counter (layout from the DBC), and its receiver.

CRC8 SAE J1850 as AUTOSAR ``Crc_CalculateCRC8`` (AUTOSAR_SWS_CRCLibrary): polynomial 0x1D, initial value 0xFF,
final XOR 0xFF (check value 0x4B for ASCII ``123456789``). It covers the data ID, the 11-bit frame ID as two
bytes, low byte then high byte (AUTOSAR E2E Profile 1, ``E2E_P01_DATAID_BOTH``), followed by every payload byte
except the CRC byte itself (bytes 1-7 with the CRC in byte 0), so a frame copied to another ID fails too.

The receiver (:class:`E2EReceiver`) is the check of AUTOSAR_SWS_E2ELibrary's Profiles 1 and 2
(``E2E_P01Check``/``E2E_P02Check``) with a 4-bit counter 0..15 as in Profile 2, checked as each frame arrives.
Statuses (``E2EStatus``), for a frame whose CRC is right, with ``delta = (counter - LastValidCounter) mod 16``:

* ``wrong_crc``: the CRC does not match; the frame is dropped, the state untouched.
* ``initial``: the first frame since start (``WaitForFirstData``); its counter becomes the reference, data used.
* ``ok``: ``delta == 1``; ``ok_some_lost``: ``2 <= delta <= MaxDeltaCounter`` (frames lost in between). Data used,
  the reference advances.
* ``repeated``: ``delta == 0``, the sender's counter did not advance (frozen or replayed data); dropped.
* ``wrong_sequence``: ``delta > MaxDeltaCounter``; dropped. Unlike ``E2E_P01Check``, which takes any such
  counter as its new ``LastValidCounter``, the reference stays where it is, so one forged or corrupted frame
  whose CRC happens to match (one in 256) cannot break the genuine sender's sequence; the frame's counter
  becomes a re-synchronisation candidate instead.
* ``sync``: the frame continues the candidate's sequence (``1 <= delta <= MaxDeltaCounter`` from the candidate)
  but not the reference's; dropped while re-synchronising. After ``SyncCounter`` such frames in a row the
  candidate becomes the reference (a sender that restarted its counter is followed again), and the next frame
  in sequence is ``ok``: as ``E2E_P01Check`` returns ``E2E_P01STATUS_SYNC`` ``SyncCounterInit`` times after a
  wrong sequence before ``OK``. Any frame in the reference's sequence drops the candidate.
* ``no_data``: no new data within the deadline (``E2E_P01STATUS_NONEWDATA``), reported by the node's timeout
  monitor (3 cycle times) through :meth:`E2EReceiver.no_data`.

Parameters (``E2EConfig``): ``MaxDeltaCounter`` 2 (one lost frame tolerated; a random frame with a matching CRC
then passes the counter check with probability 2/16, so about one random frame in 2 048 is accepted), and
``SyncCounter`` 2.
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


#: The last payload per frame ID and CRC position whose CRC byte is known to be right (``memo_key``). Every frame
#: is checked by each node that subscribes to it, right after its sender computed the CRC: comparing eight bytes
#: costs a fifth of recomputing the CRC in Python (0.1 against 0.47 us per frame on the 2-core benchmark machine),
#: and the memo is pure (content, not identity: a payload mutated after its CRC was computed is not in it).
_VERIFIED: dict[int, bytes] = {}


def memo_key(frame_id: int, crc_byte: int) -> int:
    """The ``_VERIFIED`` key of a frame ID with its CRC in byte ``crc_byte`` (frame IDs are below 2**29)."""
    return frame_id | (crc_byte << 32)


def note_verified(key: int, payload: bytes) -> None:
    """Record ``payload`` (complete, its CRC byte set by :func:`e2e_crc`) as carrying a right CRC."""
    _VERIFIED[key] = payload


def crc_matches(key: int, frame_id: int, payload: bytes | bytearray, crc_byte: int) -> bool:
    """Whether byte ``crc_byte`` of ``payload`` is the frame's CRC (from the memo when the payload was seen)."""
    if payload == _VERIFIED.get(key):
        return True
    if len(payload) <= crc_byte or payload[crc_byte] != e2e_crc(frame_id, payload, crc_byte):
        return False
    _VERIFIED[key] = bytes(payload)
    return True


def protect(frame_id: int, payload: bytes, crc_byte: int = 0) -> bytes:
    """Return ``payload`` with its CRC byte filled in (the counter is already encoded as a DBC signal)."""
    out = bytearray(payload)
    out[crc_byte] = e2e_crc(frame_id, out, crc_byte)
    return bytes(out)


@dataclass(frozen=True)
class E2EConfig:
    """The receiver's parameters (AUTOSAR ``E2E_P01ConfigType``/``E2E_P02ConfigType`` names)."""

    max_delta_counter: int = 2  # MaxDeltaCounterInit: largest counter step still accepted
    sync_counter: int = 2  # SyncCounterInit: frames in sequence after a wrong sequence before data is trusted

    def __post_init__(self) -> None:
        if not 1 <= self.max_delta_counter < COUNTER_MODULO - 1:
            raise ValueError(f"MaxDeltaCounter must be 1..{COUNTER_MODULO - 2}, got {self.max_delta_counter}")
        if self.sync_counter < 0:
            raise ValueError(f"SyncCounter must be >= 0, got {self.sync_counter}")


DEFAULT_CONFIG = E2EConfig()


class E2EStatus:
    """Outcome of checking one received frame (plain ints: checked a million times per WLTC run)."""

    OK = 0
    OK_SOME_LOST = 1  # counter advanced by 2..MaxDeltaCounter: frames lost in between, data itself valid
    WRONG_CRC = 2
    REPEATED = 3  # counter did not advance: stale (frozen) data
    INITIAL = 4  # first frame seen, counter accepted as reference
    WRONG_SEQUENCE = 5  # counter jumped by more than MaxDeltaCounter
    SYNC = 6  # in sequence with a re-synchronisation candidate, not yet trusted
    NO_DATA = 7  # no new data before the deadline (reported by the timeout monitor)
    NAMES = ("ok", "ok_some_lost", "wrong_crc", "repeated", "initial", "wrong_sequence", "sync", "no_data")
    #: statuses whose data the receiver uses
    USABLE = frozenset({OK, OK_SOME_LOST, INITIAL})


_OK, _OK_SOME_LOST, _WRONG_CRC, _REPEATED, _INITIAL, _WRONG_SEQUENCE, _SYNC, _NO_DATA = range(8)


@dataclass(slots=True)
class E2EReceiver:
    """Receiver-side check of one protected message (module docstring: the states and their transitions)."""

    frame_id: int
    crc_byte: int = 0
    config: E2EConfig = DEFAULT_CONFIG
    last_counter: int | None = None  # LastValidCounter; None while WaitForFirstData
    candidate: int | None = None  # counter of the sequence being re-synchronised to
    sync_run: int = 0  # frames of the candidate's sequence seen in a row
    counts: list[int] = field(default_factory=lambda: [0] * len(E2EStatus.NAMES))
    key: int = field(init=False)  # memo_key of frame_id and crc_byte

    def __post_init__(self) -> None:
        self.key = memo_key(self.frame_id, self.crc_byte)

    def check(self, payload: bytes | bytearray, counter: int) -> int:
        """One of the ``E2EStatus`` values for a received frame; updates the state as the module docstring says."""
        if payload != _VERIFIED.get(self.key) and not crc_matches(self.key, self.frame_id, payload, self.crc_byte):
            status = _WRONG_CRC
        elif self.last_counter is None:
            self.last_counter = counter
            status = _INITIAL
        else:
            max_delta = self.config.max_delta_counter
            delta = (counter - self.last_counter) % COUNTER_MODULO
            if delta == 0:
                status = _REPEATED
            elif delta <= max_delta:
                self.last_counter, self.candidate, self.sync_run = counter, None, 0
                status = _OK if delta == 1 else _OK_SOME_LOST
            else:
                status = self._resync(counter, max_delta)
        self.counts[status] += 1
        return status

    def _resync(self, counter: int, max_delta: int) -> int:
        """A counter outside the reference's window: start or continue following a candidate sequence."""
        candidate = self.candidate
        if candidate is not None and 1 <= (counter - candidate) % COUNTER_MODULO <= max_delta:
            self.candidate, self.sync_run = counter, self.sync_run + 1
            if self.sync_run >= self.config.sync_counter:  # SyncCounter frames in a row: the new reference
                self.last_counter, self.candidate, self.sync_run = counter, None, 0
            return _SYNC
        self.candidate, self.sync_run = counter, 0
        if self.config.sync_counter == 0:  # no re-synchronisation asked for: follow at once
            self.last_counter, self.candidate = counter, None
        return _WRONG_SEQUENCE

    def no_data(self) -> int:
        """The deadline passed without new data (the node's timeout monitor): counted as ``no_data``."""
        self.counts[_NO_DATA] += 1
        return _NO_DATA

    def summary(self) -> dict[str, int]:
        return {name: n for name, n in zip(E2EStatus.NAMES, self.counts, strict=True) if n}
