"""Vectorised DBC decoding: cantools' signal layout turned into numpy shifts and masks.

``MessageDecoder`` is built once per ``cantools`` message and decodes whole columns of frames;
results are bit-exact with ``Message.decode(data, decode_choices=False)``: integer signals stay
integers (int64/uint64, or Python ints where a scaled value could overflow), scaled ones follow the
same ``raw * scale + offset`` float arithmetic, and multiplexed signals carry a mask of the frames
whose multiplexer selects them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from cantools.database.conversion import IdentityConversion, LinearIntegerConversion, NamedSignalConversion

_U = np.uint64


@dataclass(frozen=True)
class _Field:
    """Where a signal's raw bits sit: (byte index, shift) pairs whose sum is the raw value."""

    name: str
    length: int
    signed: bool
    float_bits: int
    parts: tuple[tuple[int, int], ...]
    end_byte: int

    @staticmethod
    def of(signal) -> _Field:
        length = signal.length
        if signal.byte_order == "little_endian":
            first, last = signal.start // 8, (signal.start + length - 1) // 8
            lsb_shift = signal.start % 8
            parts = tuple((b, 8 * (b - first) - lsb_shift) for b in range(first, last + 1))
        else:
            msb = 8 * (signal.start // 8) + 7 - signal.start % 8
            lsb = msb + length - 1
            first, last = msb // 8, lsb // 8
            right = 7 - lsb % 8
            parts = tuple((b, 8 * (last - b) - right) for b in range(first, last + 1))
        float_bits = length if signal.is_float else 0
        return _Field(signal.name, length, bool(signal.is_signed), float_bits, parts, last + 1)

    def raw(self, data: np.ndarray) -> np.ndarray:
        """Raw unsigned bits as uint64 from an (n, width) uint8 payload matrix."""
        value = np.zeros(data.shape[0], dtype=_U)
        for byte, shift in self.parts:
            col = data[:, byte].astype(_U)
            if shift >= 0:
                col <<= _U(shift)
            else:
                col >>= _U(-shift)
            value |= col
        if self.length < 64:
            value &= _U((1 << self.length) - 1)
        return value

    def typed(self, raw: np.ndarray) -> np.ndarray:
        """Apply sign or IEEE float interpretation to the raw bits."""
        if self.float_bits:
            kind = {16: np.float16, 32: np.float32, 64: np.float64}[self.float_bits]
            bits = raw.astype({16: np.uint16, 32: np.uint32, 64: np.uint64}[self.float_bits])
            with np.errstate(invalid="ignore"):
                return bits.view(kind).astype(np.float64)
        if not self.signed:
            return raw
        value = raw.view(np.int64) if self.length == 64 else raw.astype(np.int64)
        if self.length < 64:
            sign = np.int64(1 << (self.length - 1))
            value = (value ^ sign) - sign
        return value


def _scaled(signal, value: np.ndarray) -> np.ndarray:
    """``raw * scale + offset`` with cantools' own choice of integer or float arithmetic."""
    conv = signal.conversion
    if isinstance(conv, NamedSignalConversion):
        conv = conv._conversion
    if isinstance(conv, IdentityConversion):
        return value
    scale, offset = conv.scale, conv.offset
    if isinstance(conv, LinearIntegerConversion) or (isinstance(scale, int) and value.dtype.kind in "iu"):
        lo, hi = (int(value.min()), int(value.max())) if value.size else (0, 0)
        fits = max(abs(lo * scale), abs(hi * scale)) + abs(offset) < 2**62
        if fits:
            product = value.astype(np.int64) * np.int64(scale)
        else:
            product = value.astype(object) * scale
        if isinstance(conv, LinearIntegerConversion):
            return product + (np.int64(offset) if fits else offset)
        as_float = product.astype(np.float64) if fits else np.array([float(p) for p in product], dtype=np.float64)
        return as_float + offset
    return value.astype(np.float64) * scale + offset


def _selects(mux: np.ndarray, ids: list[int]) -> np.ndarray:
    """cantools compares ``int(multiplexer value)`` (scaled) with the multiplexer ids."""
    if mux.dtype == object:
        return np.array([int(v) in ids for v in mux], dtype=bool)
    if mux.dtype.kind == "f":
        finite = np.isfinite(mux)
        return finite & np.isin(np.trunc(np.where(finite, mux, 0)), np.asarray(ids, dtype=np.float64))
    return np.isin(mux, np.asarray(ids, dtype=mux.dtype))


@dataclass
class Decoded:
    """One signal over n frames: ``values`` and ``valid`` (False where the multiplexer selects another set)."""

    values: np.ndarray
    valid: np.ndarray

    def as_float(self) -> np.ndarray:
        out = self.values.astype(np.float64)
        out[~self.valid] = np.nan
        return out


class MessageDecoder:
    """Decodes chosen signals (default: all) of one cantools message from payload columns."""

    def __init__(self, message, signals: list[str] | None = None) -> None:
        self.message = message
        self.length = message.length
        by_name = {s.name: s for s in message.signals}
        wanted = list(by_name) if signals is None else list(signals)
        missing = [s for s in wanted if s not in by_name]
        if missing:
            raise KeyError(", ".join(missing))
        needed: list[str] = []

        def need(name: str) -> None:
            sig = by_name[name]
            if sig.multiplexer_signal and sig.multiplexer_signal not in needed:
                need(sig.multiplexer_signal)
            if name not in needed:
                needed.append(name)

        for name in wanted:
            need(name)
        self.signals = [by_name[n] for n in needed]
        self.fields = {s.name: _Field.of(s) for s in self.signals}
        self.wanted = wanted

    def decode(self, data: np.ndarray, dlc: np.ndarray | None = None) -> dict[str, Decoded]:
        """``data``: (n, width) uint8; frames shorter than the message (``dlc``) are marked invalid."""
        n = data.shape[0]
        if data.shape[1] < self.length:
            data = np.pad(data, ((0, 0), (0, self.length - data.shape[1])))
        long_enough = np.ones(n, bool) if dlc is None else dlc >= self.length
        values: dict[str, np.ndarray] = {}
        valid: dict[str, np.ndarray] = {}
        out: dict[str, Decoded] = {}
        for sig in self.signals:
            field = self.fields[sig.name]
            values[sig.name] = _scaled(sig, field.typed(field.raw(data)))
            ok = long_enough.copy()
            if sig.multiplexer_signal:
                parent = sig.multiplexer_signal
                ok &= valid[parent] & _selects(values[parent], sig.multiplexer_ids)
            valid[sig.name] = ok
            if sig.name in self.wanted:
                out[sig.name] = Decoded(values[sig.name], ok)
        return out


def decode_frames(db, arbitration_id: np.ndarray, data: np.ndarray, dlc: np.ndarray | None = None) -> dict:
    """Decode every frame whose identifier is in ``db``: ``{message name: {signal: Decoded}}`` plus row indices."""
    result: dict[str, tuple[np.ndarray, dict[str, Decoded]]] = {}
    for message in db.messages:
        rows = np.flatnonzero(arbitration_id == message.frame_id)
        if rows.size:
            dec = MessageDecoder(message)
            result[message.name] = (rows, dec.decode(data[rows], None if dlc is None else dlc[rows]))
    return result
